//! A 3D replay of an episode as one self-contained HTML file: the recorded
//! link poses, the robot's collision shapes and the scene's objects as
//! JSON, played by a small hand-written WebGL viewer (`replay.html`).
//!
//! Why hand-written WebGL and not a library from npm: the viewer draws
//! spheres, cylinders and boxes with one light and a planar shadow, in
//! about 500 lines. three.js 0.187 from npm ships its WebGL build as
//! `three.module.js` + `three.core.js`, 2.1 MB unminified, which every file
//! would carry and we would have to keep up to date. The file works
//! offline and holds no network reference.
//!
//! [`Filmed`] is the env wrapper that records the poses, so any driver of
//! an env (a trained policy, open-loop controls) can be filmed.

use serde_json::{Value, json};

use super::render::EpisodeRecord;
use crate::env::{Env, Step};
use crate::sim::physics::{LinkPose, PhysicsConfig};
use crate::sim::robot::{RobotModel, Shape};

/// The viewer, with `/*EPISODE*/` where the episode's JSON goes and
/// `<!--TITLE-->` for the page title.
const VIEWER: &str = include_str!("replay.html");

/// What a 3D replay shows of an episode besides the top-down record.
#[derive(Clone, Debug, Default)]
pub struct Film {
    /// The robot's collision shapes, each with its link's index.
    pub shapes: Vec<(usize, Shape)>,
    pub links: usize,
    /// Seconds of simulated time per env step.
    pub step_seconds: f64,
    /// Every link's pose at reset and after every step, frame by frame.
    pub poses: Vec<LinkPose>,
    /// Each step's reward.
    pub rewards: Vec<f64>,
    /// The env's targets from the frame they first hold: a row each time
    /// they change (Flagrun's flags appear one by one).
    pub targets: Vec<(usize, Vec<[f64; 2]>)>,
}

impl Film {
    /// An empty film of `robot` stepped with `physics`.
    pub fn new(robot: &RobotModel, physics: &PhysicsConfig) -> Film {
        let shapes = robot
            .links
            .iter()
            .enumerate()
            .flat_map(|(i, link)| link.shapes.iter().map(move |s| (i, s.clone())))
            .collect();
        Film {
            shapes,
            links: robot.links.len(),
            step_seconds: physics.timestep * physics.frame_skip as f64,
            ..Film::default()
        }
    }

    /// Frames recorded: one at reset and one after every step.
    pub fn frames(&self) -> usize {
        self.poses.len() / self.links.max(1)
    }

    fn clear(&mut self) {
        self.poses.clear();
        self.rewards.clear();
        self.targets.clear();
    }

    /// Records `env` as it is now: one frame.
    fn capture(&mut self, env: &dyn Env) {
        let frame = self.frames();
        env.push_link_poses(&mut self.poses);
        let targets = env.targets();
        if self.targets.last().is_none_or(|(_, last)| *last != targets) {
            self.targets.push((frame, targets));
        }
    }
}

/// An env that films itself: a frame after reset and after every step.
///
/// A frame is taken lazily, when the next step begins or when the film is
/// taken, because `reset` and `step` hand out the env's borrowed
/// observation and the state cannot be read while it is held.
pub struct Filmed {
    pub env: Box<dyn Env>,
    film: Film,
    pending: bool,
}

impl Filmed {
    pub fn new(env: Box<dyn Env>, film: Film) -> Filmed {
        Filmed {
            env,
            film,
            pending: false,
        }
    }

    /// The film of the episode so far.
    pub fn take(&mut self) -> Film {
        self.flush();
        std::mem::take(&mut self.film)
    }

    fn flush(&mut self) {
        if self.pending {
            self.film.capture(self.env.as_ref());
            self.pending = false;
        }
    }
}

impl Env for Filmed {
    crate::env::forward_env_queries!();

    fn reset(&mut self, seed: u64) -> &[f32] {
        self.film.clear();
        self.pending = true;
        self.env.reset(seed)
    }
    fn step(&mut self, action: &[f64]) -> Step<'_> {
        self.flush();
        let step = self.env.step(action);
        self.film.rewards.push(step.reward);
        self.pending = true;
        step
    }
}

/// The replay page of `record`.
pub fn html(record: &EpisodeRecord) -> String {
    // Inside <script>, "</" could close the element: JSON allows "<\/".
    let data = episode_json(record).to_string().replace("</", "<\\/");
    VIEWER
        .replacen(
            "<!--TITLE-->",
            &crate::train::chart::escape(&record.title),
            1,
        )
        .replacen("/*EPISODE*/", &data, 1)
}

/// Rounds to 4 decimals (0.1 mm) so the JSON stays short.
fn r4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

fn xy(p: [f64; 2]) -> Value {
    json!([r4(p[0]), r4(p[1])])
}

/// The episode as the viewer reads it (documented in `replay.html`).
fn episode_json(record: &EpisodeRecord) -> Value {
    let film = &record.film;
    let shapes: Vec<Value> = film.shapes.iter().map(shape_json).collect();
    let mut bytes = Vec::with_capacity(film.poses.len() * 28);
    for pose in &film.poses {
        for v in pose.position.iter().chain(&pose.rotation) {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    let mut total = 0.0;
    let returns: Vec<Value> = std::iter::once(0.0)
        .chain(film.rewards.iter().map(|r| {
            total += r;
            total
        }))
        .map(|x| json!((x * 1e3).round() / 1e3))
        .collect();
    json!({
        "format": "shes-replay",
        "version": 1,
        "title": record.title,
        "steps": record.steps,
        "frames": film.frames(),
        "step_seconds": film.step_seconds,
        "links": film.links,
        "shapes": shapes,
        "poses": base64(&bytes),
        "returns": returns,
        "walls": record.walls.iter().map(|w| {
            let (c, h) = (w.center, w.half_extents);
            json!([r4(c[0]), r4(c[1]), r4(c[2]), r4(h[0]), r4(h[1]), r4(h[2])])
        }).collect::<Vec<_>>(),
        "objects": record.objects.iter().map(|o| json!({
            "at": xy(o.position),
            "apple": o.apple,
            "eaten_at": o.eaten_at,
        })).collect::<Vec<_>>(),
        "goals": record.goals.iter().map(|g| json!({
            "step": g.step,
            "from": xy(g.from),
            "target": xy(g.target),
        })).collect::<Vec<_>>(),
        "targets": film.targets.iter().map(|(frame, t)| json!({
            "frame": frame,
            "at": t.iter().map(|&p| xy(p)).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "target_radius": record.target_radius,
    })
}

fn shape_json((link, shape): &(usize, Shape)) -> Value {
    let v = |v: &nalgebra::Vector3<f64>| json!([r4(v.x), r4(v.y), r4(v.z)]);
    match shape {
        Shape::Sphere { center, radius } => {
            json!({"link": link, "sphere": {"center": v(center), "radius": r4(*radius)}})
        }
        Shape::Capsule { a, b, radius } => {
            json!({"link": link, "capsule": {"a": v(a), "b": v(b), "radius": r4(*radius)}})
        }
        Shape::Box { pose, half_extents } => {
            let q = pose.rotation;
            json!({"link": link, "box": {
                "center": v(&pose.translation.vector),
                "rotation": [q.i, q.j, q.k, q.w],
                "half_extents": v(half_extents),
            }})
        }
    }
}

/// Standard base64 with padding (RFC 4648), for the binary poses.
fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ALPHABET[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::render;
    use crate::env::{Mode, Scenario};
    use crate::sim::scene::Scene;

    #[test]
    fn base64_matches_rfc_4648_vectors() {
        for (raw, coded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(raw.as_bytes()), coded);
        }
    }

    #[test]
    fn a_filmed_episode_has_a_frame_per_step_and_one_at_reset() {
        let robot = RobotModel::ant().unwrap();
        let scenario = Scenario::new(Scene::load("flagrun").unwrap(), robot.clone());
        let mut env = Filmed::new(
            scenario.env(Mode::Evaluation),
            Film::new(&robot, &scenario.physics),
        );
        env.reset(3);
        let (torso, _) = env.torso_pose();
        for _ in 0..4 {
            env.step(&[0.5; 8]);
        }
        let film = env.take();
        assert_eq!(film.frames(), 5);
        assert_eq!(film.rewards.len(), 4);
        assert_eq!(film.poses.len(), 5 * robot.links.len());
        assert_eq!(
            film.poses[0].position.map(f64::from),
            torso.map(|x| x as f32 as f64)
        );
        let (torso, _) = env.torso_pose();
        let last = film.poses[4 * robot.links.len()];
        assert_eq!(last.position.map(f64::from), torso.map(|x| x as f32 as f64));
        assert_eq!(film.targets[0].0, 0, "the first flag shows from reset");
        assert!((film.step_seconds - 0.1).abs() < 1e-12);
        let capsules = robot.links.iter().flat_map(|l| &l.shapes).count();
        assert_eq!(film.shapes.len(), capsules);
    }

    #[test]
    fn the_page_embeds_the_episode_and_references_nothing_online() {
        let robot = RobotModel::ant().unwrap();
        let scenario = Scenario::new(Scene::load("gather").unwrap(), robot);
        let controls = vec![vec![0.3; 8]; 10];
        let record =
            render::record_episode(&scenario, 1, Mode::Evaluation, render::open_loop(&controls));
        let page = html(&record);
        assert!(page.starts_with("<!doctype html>"));
        assert!(!page.contains("/*EPISODE*/") && !page.contains("<!--TITLE-->"));
        assert!(!page.contains("http://") && !page.contains("https://"));
        let start = page.find("application/json\">").unwrap() + 18;
        let end = start + page[start..].find("</script>").unwrap();
        let data: Value = serde_json::from_str(&page[start..end]).unwrap();
        let frames = record.steps as usize + 1;
        assert_eq!(data["frames"], frames);
        assert_eq!(data["returns"].as_array().unwrap().len(), frames);
        let poses = data["poses"].as_str().unwrap().len();
        assert_eq!(poses, (frames * record.film.links * 28).div_ceil(3) * 4);
        assert_eq!(
            data["objects"].as_array().unwrap().len(),
            record.objects.len()
        );
    }
}
