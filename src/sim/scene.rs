//! Scenes as data: the Ant Maze, Ant Gather and Ant Flagrun layouts and the
//! open floor of the bare Ant, read from TOML.
//!
//! Wherever the command line takes `--scene`, it takes a built-in name
//! (`crate::env::scenes`, the registry, lists them with their files under
//! `scenes/`, embedded in the binary) or the path of a scene file. The
//! files document every field; [`Scene::validate`] checks them and names the
//! file and field of anything wrong. A scene is pure data; `env` turns it
//! into an episode.

use serde::Deserialize;

use crate::sim::physics::StaticBox;

pub const MAZE_TOML: &str = include_str!("../../scenes/ant_maze.toml");
pub const GATHER_TOML: &str = include_str!("../../scenes/ant_gather.toml");
pub const FLAGRUN_TOML: &str = include_str!("../../scenes/ant_flagrun.toml");
pub const OPEN_TOML: &str = include_str!("../../scenes/ant_open.toml");

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{file}: cannot read: {cause}")]
    Io { file: String, cause: std::io::Error },
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    #[error("{file}: {field}: {message}")]
    Invalid {
        file: String,
        field: String,
        message: String,
    },
}

/// A validated scene.
#[derive(Clone, Debug, PartialEq)]
pub enum Scene {
    Maze(MazeScene),
    Gather(GatherScene),
    Flagrun(FlagrunScene),
    Open(OpenScene),
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Start {
    pub position: [f64; 3],
    pub reset_noise: bool,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MazeLayout {
    pub grid: Vec<String>,
    pub block_size: f64,
    pub block_height: f64,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MazeTraining {
    pub target_x: [f64; 2],
    pub target_y: [f64; 2],
    pub target_clearance: f64,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MazeEvaluation {
    pub target: [f64; 2],
    pub success_radius: f64,
}

/// The maze scene (file layout of `scenes/ant_maze.toml`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MazeScene {
    /// "maze".
    pub kind: String,
    pub episode_steps: u64,
    pub maze: MazeLayout,
    pub training: MazeTraining,
    pub evaluation: MazeEvaluation,
    pub start: Start,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Arena {
    pub half_size: f64,
    pub wall_thickness: f64,
    pub wall_height: f64,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Objects {
    pub apples: usize,
    pub bombs: usize,
    pub spawn_half_size: f64,
    pub min_start_distance: f64,
    pub catch_radius: f64,
}

/// How a sensor reading falls off with distance d in range R.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Falloff {
    /// 1 − d²/R² (the authors').
    Quadratic,
    /// 1 − d/R (rllab's).
    Linear,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    pub bins: usize,
    pub span: f64,
    pub range: f64,
    pub falloff: Falloff,
    pub occlusion: bool,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Termination {
    pub min_z: f64,
    pub max_z: f64,
    pub dying_penalty: f64,
}

/// Where Flagrun's flags go.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlagRule {
    /// Half-width (m) of the square around the torso a flag is drawn from.
    pub spread: f64,
    /// Flags closer than this (m) are redrawn.
    pub min_distance: f64,
    /// Env steps between flag moves.
    pub interval: u64,
    /// A fixed list instead: flag k at the torso (when placed) + offsets[k]
    /// (cycled), for episodes two engines can both run (`shes eval
    /// --flags`). Not in the scene files.
    #[serde(default, skip)]
    pub offsets: Option<Vec<[f64; 2]>>,
}

/// The flagrun scene (file layout of `scenes/ant_flagrun.toml`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlagrunScene {
    /// "flagrun".
    pub kind: String,
    pub episode_steps: u64,
    pub arena: Arena,
    pub flags: FlagRule,
    pub termination: Termination,
    pub start: Start,
}

/// The bare robot on an open floor (file layout of `scenes/ant_open.toml`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpenScene {
    /// "open".
    pub kind: String,
    pub episode_steps: u64,
    pub reward: WalkReward,
    pub termination: Termination,
    pub start: Start,
}

/// The open floor's reward weights.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WalkReward {
    pub forward_weight: f64,
    pub healthy_reward: f64,
    pub ctrl_cost_weight: f64,
}

/// The gather scene (file layout of `scenes/ant_gather.toml`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GatherScene {
    /// "gather".
    pub kind: String,
    pub episode_steps: u64,
    pub arena: Arena,
    pub objects: Objects,
    pub sensors: SensorConfig,
    pub termination: Termination,
    pub start: Start,
}

/// Only the `kind` key ([`Scene::declared_kind`]).
#[derive(Deserialize)]
struct Kind {
    kind: String,
}

impl Scene {
    /// The `kind` a scene file's text declares (read first, so that the
    /// scene's own struct then deserialises straight from the text: serde's
    /// tagged enums would lose the field names and lines in errors).
    pub fn declared_kind(text: &str, file: &str) -> Result<String, SceneError> {
        let kind: Kind = toml::from_str(text).map_err(|e| SceneError::Parse {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        Ok(kind.kind)
    }

    /// The kind's own data, as every kind answers it: the one place that
    /// matches on the kind (with [`Scene::layout_mut`]).
    fn layout(&self) -> &dyn Layout {
        match self {
            Scene::Maze(m) => m,
            Scene::Gather(g) => g,
            Scene::Flagrun(f) => f,
            Scene::Open(o) => o,
        }
    }

    fn layout_mut(&mut self) -> &mut dyn Layout {
        match self {
            Scene::Maze(m) => m,
            Scene::Gather(g) => g,
            Scene::Flagrun(f) => f,
            Scene::Open(o) => o,
        }
    }

    /// The kind of scene, as its files declare it.
    pub fn kind(&self) -> &'static str {
        self.layout().kind()
    }

    pub fn episode_steps(&self) -> u64 {
        *self.layout().episode_steps()
    }

    /// The same scene with episodes of `steps` env steps.
    pub fn with_episode_steps(mut self, steps: u64) -> Scene {
        *self.layout_mut().episode_steps_mut() = steps;
        self
    }

    pub fn start(&self) -> &Start {
        self.layout().start()
    }

    /// The scene's fixed boxes.
    pub fn walls(&self) -> Vec<StaticBox> {
        self.layout().walls()
    }

    /// Checks the values; the error names the file and the field.
    pub fn validate(&self, file: &str) -> Result<(), SceneError> {
        let common = || -> Check {
            if self.episode_steps() == 0 {
                return bad("episode_steps", "must be at least 1".into());
            }
            if !self.start().position.iter().all(|v| v.is_finite()) {
                return bad("start.position", "must be finite".into());
            }
            Ok(())
        };
        let checked = common().and_then(|()| self.layout().check());
        checked.map_err(|(field, message)| SceneError::Invalid {
            file: file.to_string(),
            field,
            message,
        })
    }
}

/// A check's verdict: the field at fault and what is wrong with it.
type Check = Result<(), (String, String)>;

/// What a kind of scene's data answers. A new kind is its struct with
/// this trait, its [`Scene`] variant and its arm in [`Scene::layout`] and
/// [`Scene::layout_mut`].
trait Layout {
    /// The `kind` its files declare.
    fn kind(&self) -> &'static str;
    fn episode_steps(&self) -> &u64;
    fn episode_steps_mut(&mut self) -> &mut u64;
    fn start(&self) -> &Start;
    /// Its fixed boxes.
    fn walls(&self) -> Vec<StaticBox>;
    /// The values' checks (the kind's own; [`Scene::validate`] adds the
    /// file and those every scene shares).
    fn check(&self) -> Check;
}

/// The [`Layout`] fields every kind's struct has by the same name.
macro_rules! common_layout {
    ($kind:literal) => {
        fn kind(&self) -> &'static str {
            $kind
        }
        fn episode_steps(&self) -> &u64 {
            &self.episode_steps
        }
        fn episode_steps_mut(&mut self) -> &mut u64 {
            &mut self.episode_steps
        }
        fn start(&self) -> &Start {
            &self.start
        }
    };
}

fn bad(field: &str, message: String) -> Check {
    Err((field.to_string(), message))
}

fn positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

/// The checks an open walled square and a height band share.
fn check_arena(a: &Arena, t: &Termination) -> Check {
    for (field, v) in [
        ("arena.half_size", a.half_size),
        ("arena.wall_thickness", a.wall_thickness),
        ("arena.wall_height", a.wall_height),
    ] {
        if !positive(v) {
            return bad(field, "must be > 0".into());
        }
    }
    if !(t.min_z.is_finite() && t.max_z.is_finite() && t.min_z < t.max_z) {
        return bad("termination", "need finite min_z < max_z".into());
    }
    if !t.dying_penalty.is_finite() {
        return bad("termination.dying_penalty", "must be finite".into());
    }
    Ok(())
}

impl Layout for MazeScene {
    common_layout!("maze");

    fn walls(&self) -> Vec<StaticBox> {
        MazeScene::walls(self)
    }

    fn check(&self) -> Check {
        if !positive(self.maze.block_size) {
            return bad("maze.block_size", "must be > 0".into());
        }
        if !positive(self.maze.block_height) {
            return bad("maze.block_height", "must be > 0".into());
        }
        let rows = &self.maze.grid;
        if rows.is_empty() {
            return bad("maze.grid", "has no rows".into());
        }
        let width = rows[0].chars().count();
        let mut robots = 0;
        for (i, row) in rows.iter().enumerate() {
            if row.chars().count() != width {
                return bad(
                    &format!("maze.grid[{i}]"),
                    format!("has {} cells, row 0 has {width}", row.chars().count()),
                );
            }
            for c in row.chars() {
                match c {
                    'R' => robots += 1,
                    'B' | 'E' => {}
                    other => {
                        return bad(
                            &format!("maze.grid[{i}]"),
                            format!("unknown cell '{other}' (B, R or E)"),
                        );
                    }
                }
            }
        }
        if robots != 1 {
            return bad(
                "maze.grid",
                format!("needs exactly one 'R' cell, found {robots}"),
            );
        }
        let t = &self.training;
        for (field, r) in [
            ("training.target_x", t.target_x),
            ("training.target_y", t.target_y),
        ] {
            if !(r[0].is_finite() && r[1].is_finite() && r[0] < r[1]) {
                return bad(field, "must be [low, high] with low < high".into());
            }
        }
        if !(t.target_clearance.is_finite() && t.target_clearance >= 0.0) {
            return bad("training.target_clearance", "must be >= 0".into());
        }
        if self.free_fraction_of_target_box() < 0.01 {
            return bad(
                "training",
                "almost no free space to draw targets from".into(),
            );
        }
        if !self.evaluation.target.iter().all(|v| v.is_finite())
            || !positive(self.evaluation.success_radius)
        {
            return bad(
                "evaluation",
                "target must be finite and success_radius > 0".into(),
            );
        }
        Ok(())
    }
}

impl Layout for GatherScene {
    common_layout!("gather");

    fn walls(&self) -> Vec<StaticBox> {
        self.arena.walls()
    }

    fn check(&self) -> Check {
        let a = &self.arena;
        check_arena(a, &self.termination)?;
        let o = &self.objects;
        if !positive(o.spawn_half_size) || o.spawn_half_size > a.half_size {
            return bad(
                "objects.spawn_half_size",
                "must be > 0 and inside the arena".into(),
            );
        }
        if !(o.min_start_distance.is_finite() && o.min_start_distance >= 0.0) {
            return bad("objects.min_start_distance", "must be >= 0".into());
        }
        if o.min_start_distance >= o.spawn_half_size {
            return bad(
                "objects.min_start_distance",
                "leaves no room to spawn objects".into(),
            );
        }
        if !positive(o.catch_radius) {
            return bad("objects.catch_radius", "must be > 0".into());
        }
        if o.apples + o.bombs > 10_000 {
            return bad("objects", "at most 10000 apples and bombs".into());
        }
        let s = &self.sensors;
        if s.bins == 0 || s.bins > 1000 {
            return bad("sensors.bins", "must be in 1..=1000".into());
        }
        if !(positive(s.span) && s.span <= std::f64::consts::TAU + 1e-9) {
            return bad("sensors.span", "must be in (0, 2π]".into());
        }
        if !positive(s.range) {
            return bad("sensors.range", "must be > 0".into());
        }
        Ok(())
    }
}

impl Layout for FlagrunScene {
    common_layout!("flagrun");

    fn walls(&self) -> Vec<StaticBox> {
        self.arena.walls()
    }

    fn check(&self) -> Check {
        check_arena(&self.arena, &self.termination)?;
        let r = &self.flags;
        if !positive(r.spread) {
            return bad("flags.spread", "must be > 0".into());
        }
        // The draw square must hold points at least min_distance away.
        if !(r.min_distance.is_finite() && r.min_distance >= 0.0 && r.min_distance < 0.9 * r.spread)
        {
            return bad(
                "flags.min_distance",
                "must be >= 0 and below 0.9 x flags.spread".into(),
            );
        }
        if r.interval == 0 {
            return bad("flags.interval", "must be at least 1".into());
        }
        Ok(())
    }
}

impl Layout for OpenScene {
    common_layout!("open");

    fn walls(&self) -> Vec<StaticBox> {
        Vec::new()
    }

    fn check(&self) -> Check {
        let t = &self.termination;
        if !(t.min_z.is_finite() && t.max_z.is_finite() && t.min_z < t.max_z) {
            return bad("termination", "need finite min_z < max_z".into());
        }
        let w = &self.reward;
        for (field, v) in [
            ("reward.forward_weight", w.forward_weight),
            ("reward.healthy_reward", w.healthy_reward),
            ("reward.ctrl_cost_weight", w.ctrl_cost_weight),
            ("termination.dying_penalty", t.dying_penalty),
        ] {
            if !v.is_finite() {
                return bad(field, "must be finite".into());
            }
        }
        Ok(())
    }
}

impl MazeScene {
    /// (row, column) of the robot's cell.
    fn robot_cell(&self) -> (usize, usize) {
        for (i, row) in self.maze.grid.iter().enumerate() {
            if let Some(j) = row.chars().position(|c| c == 'R') {
                return (i, j);
            }
        }
        unreachable!("validated: one R cell")
    }

    /// Centres (x, y) of the wall blocks.
    pub fn block_centres(&self) -> Vec<[f64; 2]> {
        let (ir, jr) = self.robot_cell();
        let s = self.maze.block_size;
        let mut out = Vec::new();
        for (i, row) in self.maze.grid.iter().enumerate() {
            for (j, c) in row.chars().enumerate() {
                if c == 'B' {
                    out.push([s * (j as f64 - jr as f64), s * (i as f64 - ir as f64)]);
                }
            }
        }
        out
    }

    pub fn walls(&self) -> Vec<StaticBox> {
        let h = self.maze.block_size / 2.0;
        let z = self.maze.block_height / 2.0;
        self.block_centres()
            .into_iter()
            .map(|[x, y]| StaticBox {
                center: [x, y, z],
                half_extents: [h, h, z],
            })
            .collect()
    }

    /// Distance from (x, y) to the nearest wall block (0 inside one).
    pub fn distance_to_walls(&self, x: f64, y: f64) -> f64 {
        let h = self.maze.block_size / 2.0;
        self.block_centres()
            .iter()
            .map(|[cx, cy]| {
                let dx = ((x - cx).abs() - h).max(0.0);
                let dy = ((y - cy).abs() - h).max(0.0);
                (dx * dx + dy * dy).sqrt()
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Whether a training target may lie at (x, y).
    pub fn is_valid_target(&self, x: f64, y: f64) -> bool {
        let t = &self.training;
        let inside = (t.target_x[0]..=t.target_x[1]).contains(&x)
            && (t.target_y[0]..=t.target_y[1]).contains(&y);
        inside && self.distance_to_walls(x, y) > t.target_clearance
    }

    fn free_fraction_of_target_box(&self) -> f64 {
        let t = &self.training;
        let n = 40;
        let mut free = 0;
        for a in 0..n {
            for b in 0..n {
                let x =
                    t.target_x[0] + (t.target_x[1] - t.target_x[0]) * (a as f64 + 0.5) / n as f64;
                let y =
                    t.target_y[0] + (t.target_y[1] - t.target_y[0]) * (b as f64 + 0.5) / n as f64;
                free += usize::from(self.is_valid_target(x, y));
            }
        }
        free as f64 / (n * n) as f64
    }
}

impl Arena {
    /// Four walls ringing the open interior.
    pub fn walls(&self) -> Vec<StaticBox> {
        let a = self;
        let (h, t, z) = (a.half_size, a.wall_thickness / 2.0, a.wall_height / 2.0);
        let long = h + 2.0 * t;
        vec![
            StaticBox {
                center: [h + t, 0.0, z],
                half_extents: [t, long, z],
            },
            StaticBox {
                center: [-h - t, 0.0, z],
                half_extents: [t, long, z],
            },
            StaticBox {
                center: [0.0, h + t, z],
                half_extents: [long, t, z],
            },
            StaticBox {
                center: [0.0, -h - t, z],
                half_extents: [long, t, z],
            },
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn built_in_scenes_load() {
        let Scene::Maze(m) = crate::env::scenes::load("maze").unwrap() else {
            panic!("maze")
        };
        assert_eq!(m.block_centres().len(), 25 - 7);
        assert!(m.block_centres().contains(&[0.0, 8.0]) && m.block_centres().contains(&[8.0, 8.0]));
        assert!(!m.is_valid_target(4.0, 8.0), "inside the inner wall");
        assert!(m.is_valid_target(0.0, 16.0) && m.is_valid_target(16.0, 8.0));
        assert_eq!(m.walls()[0].half_extents, [4.0, 4.0, 2.0]);
        let Scene::Gather(g) = crate::env::scenes::load("gather").unwrap() else {
            panic!("gather")
        };
        assert_eq!(
            (g.objects.apples, g.objects.bombs, g.sensors.bins),
            (8, 8, 10)
        );
        assert_eq!(g.arena.walls().len(), 4);
        let Scene::Flagrun(f) = crate::env::scenes::load("flagrun").unwrap() else {
            panic!("flagrun")
        };
        assert_eq!((f.flags.spread, f.flags.interval), (4.0, 25));
        // The walls' inner faces are at ±12 m, as the authors' block world.
        let east = &f.arena.walls()[0];
        assert_eq!(east.center[0] - east.half_extents[0], 12.0);
    }

    fn err(text: &str) -> String {
        crate::env::scenes::parse(text, "my.toml")
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn malformed_scenes_name_the_file_and_field() {
        let e = err(&MAZE_TOML.replace("\"BREEB\"", "\"BREE\""));
        assert!(e.contains("my.toml") && e.contains("maze.grid[1]"), "{e}");
        let e = err(&MAZE_TOML.replace("\"BREEB\"", "\"BEEEB\""));
        assert!(e.contains("exactly one 'R'"), "{e}");
        let e = err(&MAZE_TOML.replace("\"BREEB\"", "\"BRXEB\""));
        assert!(e.contains("unknown cell 'X'"), "{e}");
        let e = err(&MAZE_TOML.replace("block_size = 8.0", "block_size = -8.0"));
        assert!(e.contains("maze.block_size"), "{e}");
        let e = err(&MAZE_TOML.replace("block_size = 8.0", "block_size = \"big\""));
        assert!(e.contains("my.toml") && e.contains("block_size"), "{e}");
        let e = err(&MAZE_TOML.replace("[evaluation]", "[evaluation]\nradius = 2.0"));
        assert!(e.contains("radius"), "{e}");
        let e = err(&GATHER_TOML.replace("bins = 10", "bins = 0"));
        assert!(e.contains("sensors.bins"), "{e}");
        let e = err(&GATHER_TOML.replace("falloff = \"quadratic\"", "falloff = \"cubic\""));
        // The input holds both words: the error must say what is allowed.
        assert!(
            e.contains("my.toml") && e.contains("quadratic") && e.contains("linear"),
            "{e}"
        );
        let e = err(&FLAGRUN_TOML.replace("interval = 25", "interval = 0"));
        assert!(e.contains("flags.interval"), "{e}");
        let e = err(&FLAGRUN_TOML.replace("min_distance = 1.0", "min_distance = 9.0"));
        assert!(e.contains("flags.min_distance"), "{e}");
        let e = err(&FLAGRUN_TOML.replace("half_size = 12.0", "half_size = 0.0"));
        assert!(e.contains("arena.half_size"), "{e}");
        let e = err(&GATHER_TOML.replace("kind = \"gather\"", "kind = \"forest\""));
        assert!(e.contains("forest"), "{e}");
        let e = crate::env::scenes::load("/no/such/scene.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("/no/such/scene.toml"), "{e}");
    }
}
