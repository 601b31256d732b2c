//! Ant Flagrun: walk to a flag that moves every few seconds; the authors'
//! pre-training task for SHES primitives.
//!
//! **Scene** (`scenes/ant_flagrun.toml`): the open square [−12, 12]² of the
//! authors' 5 × 5 block world (8 m blocks, the robot in the centre cell),
//! closed by walls.
//!
//! **Action** (8): torques in actuator order hip_4, ankle_4, hip_1,
//! ankle_1, hip_2, ankle_2, hip_3, ankle_3, each clamped to ±30 N m.
//!
//! **Observation** (32), laid out like a SHES primitive's input with
//! `primitive_obs = robot`, so a walker trained here can seed one:
//!
//! | index  | meaning                                                  |
//! |--------|----------------------------------------------------------|
//! | 0..3   | sin θ, cos θ, d / 1000 ([`super::goal::bearing_inputs`]): θ the flag's bearing minus the torso's yaw, d the distance to it after the previous step (where it was placed, right after it moved) |
//! | 3..18  | qpos: torso x, y, z, quaternion w, x, y, z, the 8 hinges  |
//! | 18..32 | qvel, clamped ±10 (as Ant Maze's 15..29)                 |
//!
//! **Flags**: at torso + `spread` · (u₁, u₂), u uniform in [−1, 1], redrawn
//! while closer than `min_distance`; at reset from the start, then again
//! from wherever the torso is every `interval` steps. With a fixed list of
//! offsets (`shes eval --flags`), flag k is at the torso + offset k.
//!
//! **Reward** each step: 1 − d_t/d_c + (1 if d_t < 1), d_c the distance at
//! which the flag was placed ([`super::goal::walk_reward`]).
//!
//! **Termination**: the state is not finite, the physics blows up
//! (`info.failed`), or the torso height leaves [min_z, max_z] (plus
//! `dying_penalty` on that step). Truncated at `episode_steps` by
//! [`super::TimeLimit`].
//!
//! **Info**: `goals_set` counts the flags walked towards for at least one
//! step, `goals_reached` those the torso came within 1 m of, and
//! `goal_progress` sums 1 − d/d_c over them (the current flag's up to now);
//! the evaluation reports their rates per flag.

use rand::{RngExt, SeedableRng, rngs::Xoshiro256PlusPlus};

use super::TimeLimit;
use super::body::{AntBody, Embodied, body_queries};
use super::goal::{REACH_RADIUS, bearing_inputs, progress, walk_reward};
use super::scene_entry::{SceneEntry, plural};
use super::{Env, Info, Step, distance_2d};
use crate::sim::physics::PhysicsConfig;
use crate::sim::robot::RobotModel;
use crate::sim::scene::{FlagRule, FlagrunScene, Scene};

/// Goal inputs in front of the robot's state.
const GOAL_INPUTS: usize = 3;

/// The flag the ant walks to now.
#[derive(Clone, Copy, Debug, Default)]
struct Flag {
    position: [f64; 2],
    /// Distance when placed, and after the last step.
    d_c: f64,
    d: f64,
    steps: u64,
    reached: bool,
}

pub struct AntFlagrun {
    scene: FlagrunScene,
    body: AntBody,
    rng: Xoshiro256PlusPlus,
    flag: Flag,
    /// Every flag of the episode, for pictures.
    placed: Vec<[f64; 2]>,
    t: u64,
    goals_set: u32,
    goals_reached: u32,
    /// Sum of the distances the counted flags were placed at.
    goal_distance: f64,
    /// Progress of the flags already replaced.
    finished_progress: f64,
    obs: Vec<f32>,
}

/// The scene's entry in the registry ([`super::scenes`]).
pub const SCENE: SceneEntry = SceneEntry {
    name: "flagrun",
    kind: "flagrun",
    file: "scenes/ant_flagrun.toml",
    text: crate::sim::scene::FLAGRUN_TOML,
    title: "Ant Flagrun",
    gym_id: "shes/AntFlagrun-v0",
    score_meaning: "share of flags reached",
    parse: |text| toml::from_str(text).map(Scene::Flagrun),
    env: |scene, robot, physics, randomize, _| {
        let Scene::Flagrun(f) = scene else {
            unreachable!("the registry hands each entry its own kind")
        };
        let env = AntFlagrun::new(f.clone(), robot, physics).with_randomization(randomize);
        Box::new(TimeLimit::new(env, f.episode_steps))
    },
    score: |last| f64::from(last.goals_reached) / f64::from(last.goals_set.max(1)),
    score_best: |_| None,
    directions: |_| 8,
    target_radius: |_| Some(REACH_RADIUS),
    describe: |s| plural(s.targets.len(), "flag"),
};

impl AntFlagrun {
    pub fn new(scene: FlagrunScene, robot: RobotModel, physics: PhysicsConfig) -> AntFlagrun {
        let body = AntBody::new(robot, physics, scene.arena.walls());
        let obs = vec![0.0; GOAL_INPUTS + body.obs_size()];
        let mut env = AntFlagrun {
            scene,
            body,
            rng: Xoshiro256PlusPlus::seed_from_u64(0),
            flag: Flag::default(),
            placed: Vec::new(),
            t: 0,
            goals_set: 0,
            goals_reached: 0,
            goal_distance: 0.0,
            finished_progress: 0.0,
            obs,
        };
        env.reset(0);
        env
    }

    /// A flag position drawn around `from`.
    pub fn draw_flag(rule: &FlagRule, from: [f64; 2], rng: &mut Xoshiro256PlusPlus) -> [f64; 2] {
        loop {
            let p = [
                from[0] + rule.spread * rng.random_range(-1.0..=1.0),
                from[1] + rule.spread * rng.random_range(-1.0..=1.0),
            ];
            if distance_2d(p, from) >= rule.min_distance {
                return p;
            }
        }
    }

    fn place_flag(&mut self, from: [f64; 2]) {
        let position = match self.scene.flags.offsets.as_deref() {
            Some(list) if !list.is_empty() => {
                let o = list[self.placed.len() % list.len()];
                [from[0] + o[0], from[1] + o[1]]
            }
            _ => Self::draw_flag(&self.scene.flags, from, &mut self.rng),
        };
        let d_c = distance_2d(position, from);
        self.flag = Flag {
            position,
            d_c,
            d: d_c,
            steps: 0,
            reached: false,
        };
        self.placed.push(position);
    }

    fn observe(&mut self) {
        let (torso, yaw) = self.body.torso();
        let goal = bearing_inputs([torso[0], torso[1]], yaw, self.flag.position, self.flag.d);
        self.obs[..GOAL_INPUTS].copy_from_slice(&goal);
        self.body.write_obs(&mut self.obs[GOAL_INPUTS..]);
    }

    fn info(&self) -> Info {
        let (torso, yaw) = self.body.torso();
        let current = if self.flag.steps > 0 {
            progress(self.flag.d, self.flag.d_c)
        } else {
            0.0
        };
        Info {
            t: self.t,
            torso,
            yaw,
            distance: self.flag.d,
            success: self.flag.reached,
            goals_set: self.goals_set,
            goals_reached: self.goals_reached,
            goal_distance: self.goal_distance,
            goal_progress: self.finished_progress + current,
            ..Info::default()
        }
    }
}

impl Embodied for AntFlagrun {
    fn body_mut(&mut self) -> &mut AntBody {
        &mut self.body
    }
}

impl Env for AntFlagrun {
    body_queries!();

    /// sin θ, cos θ in [−1, 1], d / 1000 ≥ 0, then the robot's.
    fn obs_bounds(&self) -> Vec<(f32, f32)> {
        let mut bounds = vec![(-1.0, 1.0), (-1.0, 1.0), (0.0, f32::INFINITY)];
        bounds.extend(self.body.obs_bounds());
        bounds
    }

    fn robot_obs(&self) -> std::ops::Range<usize> {
        GOAL_INPUTS..self.obs.len()
    }

    fn reset(&mut self, seed: u64) -> &[f32] {
        self.rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        self.body.reset(&self.scene.start, &mut self.rng);
        self.t = 0;
        self.goals_set = 0;
        self.goals_reached = 0;
        self.goal_distance = 0.0;
        self.finished_progress = 0.0;
        self.placed.clear();
        let start = self.scene.start.position;
        self.place_flag([start[0], start[1]]);
        self.observe();
        &self.obs
    }

    fn step(&mut self, action: &[f64]) -> Step<'_> {
        let failed = self.body.step(action).is_err() || !self.body.is_finite();
        self.t += 1;
        let (torso, _) = self.body.torso();
        let flag = &mut self.flag;
        if flag.steps == 0 {
            self.goals_set += 1;
            self.goal_distance += flag.d_c;
        }
        flag.steps += 1;
        flag.d = distance_2d([torso[0], torso[1]], flag.position);
        let mut reward = if failed {
            0.0
        } else {
            walk_reward(flag.d, flag.d_c)
        };
        if flag.d < REACH_RADIUS && !flag.reached && !failed {
            flag.reached = true;
            self.goals_reached += 1;
        }
        let term = &self.scene.termination;
        let fell = !(term.min_z..=term.max_z).contains(&torso[2]);
        let terminated = failed || fell;
        if fell && !failed {
            reward += term.dying_penalty;
        }
        if !terminated && self.t.is_multiple_of(self.scene.flags.interval) {
            self.finished_progress += progress(self.flag.d, self.flag.d_c);
            self.place_flag([torso[0], torso[1]]);
        }
        self.observe();
        let mut info = self.info();
        info.failed = failed;
        Step {
            obs: &self.obs,
            reward,
            terminated,
            truncated: false,
            info,
        }
    }

    fn targets(&self) -> Vec<[f64; 2]> {
        self.placed.clone()
    }
}
