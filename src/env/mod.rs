//! Environments in the Gymnasium shape: `reset(seed) -> obs`,
//! `step(action) -> Step { obs, reward, terminated, truncated, info }`.
//!
//! - [`maze::AntMaze`]: reach a target in the U-maze.
//! - [`gather::AntGather`]: eat apples, avoid bombs.
//! - [`flagrun::AntFlagrun`]: walk to a flag that keeps moving (the
//!   primitives' pre-training task).
//! - [`walk::AntWalk`]: the bare Ant walking forward on an open floor.
//! - [`TimeLimit`]: the episode limit (truncation, not termination), a
//!   wrapper as lifecycle concerns are; [`Scenario::env`] builds a scene's
//!   env with its limit.
//! - [`episode`]: the one episode loop, an [`episode::Agent`] acting.
//!
//! Each env's module doc is its specification. Envs are `Send`, own their
//! buffers and reuse them: a step allocates nothing of ours (Rapier's step
//! allocates some scratch internally). Reset rebuilds the physics world, so
//! an episode depends only on its seed and actions.

pub mod body;
pub mod episode;
pub mod flagrun;
pub mod gather;
pub mod goal;
pub mod maze;
pub mod scene_entry;
pub mod scenes;
pub mod walk;

use std::ops::Range;

use crate::sim::physics::{LinkPose, PhysicsConfig, State};
use crate::sim::randomize::Randomization;
use crate::sim::robot::RobotModel;
use crate::sim::scene::Scene;
pub use body::StateError;

/// What a step reports besides observation and reward; fields a scene does
/// not use stay 0.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Info {
    /// Env steps since reset.
    pub t: u64,
    /// Torso position (m) and yaw (rad).
    pub torso: [f64; 3],
    pub yaw: f64,
    /// The physics blew up or went non-finite: the episode is over and the
    /// rollout failed.
    pub failed: bool,
    /// Maze: distance from the torso to the target, and whether it is within
    /// the success radius.
    pub distance: f64,
    pub success: bool,
    /// Gather: apples and bombs eaten so far.
    pub apples: u32,
    pub bombs: u32,
    /// Gather: the best running total of apples − bombs so far in the
    /// episode (0 at reset), as the authors score an evaluation episode: a
    /// bomb eaten after the peak does not lower it.
    pub best_total: i64,
    /// Flagrun: flags walked towards, those reached (within 1 m), the sum
    /// of the distances d_c they were placed at, and the sum of their
    /// progress 1 − d/d_c (the current flag's up to now).
    pub goals_set: u32,
    pub goals_reached: u32,
    pub goal_distance: f64,
    pub goal_progress: f64,
}

/// One step's outcome; `obs` borrows the env's buffer.
#[derive(Debug)]
pub struct Step<'a> {
    pub obs: &'a [f32],
    pub reward: f64,
    /// The episode ended inside the task (a fall, a blow-up).
    pub terminated: bool,
    /// The episode was cut by its time limit.
    pub truncated: bool,
    pub info: Info,
}

/// A reinforcement-learning environment.
pub trait Env: Send {
    fn obs_size(&self) -> usize;
    fn action_size(&self) -> usize;
    /// Where the robot's qpos and qvel lie in the observation (what a
    /// primitive with `primitive_obs = robot` reads).
    fn robot_obs(&self) -> Range<usize>;
    /// Each observation value's (low, high): clamped velocities ±10,
    /// quaternions, sines and sensors in their ranges, the rest unbounded.
    fn obs_bounds(&self) -> Vec<(f32, f32)>;
    /// Starts an episode; everything random in it derives from `seed`.
    fn reset(&mut self, seed: u64) -> &[f32];
    /// Applies `action` (clamped to the actuators' ranges) for one env step.
    fn step(&mut self, action: &[f64]) -> Step<'_>;
    /// The torso's position (m) and yaw (rad) now (as `info` reports after
    /// a step; also valid right after reset).
    fn torso_pose(&self) -> ([f64; 3], f64);
    /// Appends every robot link's pose now, in the model's link order (a
    /// 3D replay records them after reset and every step).
    fn push_link_poses(&self, out: &mut Vec<LinkPose>);
    /// The robot's state now, MuJoCo's layout ([`crate::sim::physics`]).
    fn state(&self) -> State;
    /// Puts the robot in `qpos`, `qvel` (MuJoCo's layout), as Gymnasium's
    /// MuJoCo envs' `set_state`: the episode's clock, objects and goals
    /// stay, the next step starts from there. An error names what is wrong
    /// (a length, a non-finite value, a quaternion that is not unit).
    fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<(), StateError>;
    /// The targets an episode shows in pictures (the maze's goal).
    fn targets(&self) -> Vec<[f64; 2]> {
        Vec::new()
    }
    /// Gather's apples and bombs (eaten ones marked), for pictures.
    fn objects(&self) -> &[gather::Object] {
        &[]
    }
}

/// Ends episodes after `limit` steps with `truncated = true`.
pub struct TimeLimit<E> {
    pub env: E,
    pub limit: u64,
    t: u64,
}

impl<E: Env> TimeLimit<E> {
    pub fn new(env: E, limit: u64) -> Self {
        TimeLimit { env, limit, t: 0 }
    }
}

/// The [`Env`] methods a wrapper (with its inner env in `self.env`) passes
/// on unchanged: all but `reset` and `step`.
macro_rules! forward_env_queries {
    () => {
        fn obs_size(&self) -> usize {
            self.env.obs_size()
        }
        fn action_size(&self) -> usize {
            self.env.action_size()
        }
        fn robot_obs(&self) -> std::ops::Range<usize> {
            self.env.robot_obs()
        }
        fn obs_bounds(&self) -> Vec<(f32, f32)> {
            self.env.obs_bounds()
        }
        fn torso_pose(&self) -> ([f64; 3], f64) {
            self.env.torso_pose()
        }
        fn push_link_poses(&self, out: &mut Vec<$crate::sim::physics::LinkPose>) {
            self.env.push_link_poses(out);
        }
        fn state(&self) -> $crate::sim::physics::State {
            self.env.state()
        }
        fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<(), $crate::env::StateError> {
            self.env.set_state(qpos, qvel)
        }
        fn targets(&self) -> Vec<[f64; 2]> {
            self.env.targets()
        }
        fn objects(&self) -> &[$crate::env::gather::Object] {
            self.env.objects()
        }
    };
}
pub(crate) use forward_env_queries;

impl<E: Env> Env for TimeLimit<E> {
    forward_env_queries!();

    fn reset(&mut self, seed: u64) -> &[f32] {
        self.t = 0;
        self.env.reset(seed)
    }
    fn step(&mut self, action: &[f64]) -> Step<'_> {
        self.t += 1;
        let limit_reached = self.t >= self.limit;
        let mut step = self.env.step(action);
        step.truncated = limit_reached && !step.terminated;
        step
    }
}

/// An unbounded observation value.
pub const UNBOUNDED: (f32, f32) = (f32::NEG_INFINITY, f32::INFINITY);

/// Training (random targets) or the evaluation protocol (the maze's fixed
/// target; Gather and Flagrun are the same in both).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    Training,
    Evaluation,
}

/// What every env is built from: a scene, a robot, the physics settings
/// and the domain randomisation of training episodes. The one place envs
/// are made ([`Scenario::env`]).
#[derive(Clone, Debug)]
pub struct Scenario {
    pub scene: Scene,
    pub robot: RobotModel,
    pub physics: PhysicsConfig,
    pub randomize: Randomization,
}

impl Scenario {
    /// `scene` with `robot` on the default physics.
    pub fn new(scene: Scene, robot: RobotModel) -> Scenario {
        Scenario {
            scene,
            robot,
            physics: PhysicsConfig::default(),
            randomize: Randomization::default(),
        }
    }

    /// The scene's env, wrapped in its episode limit. Evaluation runs on
    /// the nominal physics: domain randomisation is for training.
    pub fn env(&self, mode: Mode) -> Box<dyn Env> {
        let randomize = match mode {
            Mode::Training => self.randomize,
            Mode::Evaluation => Randomization::default(),
        };
        let entry = scenes::of(&self.scene);
        (entry.env)(
            &self.scene,
            self.robot.clone(),
            self.physics.clone(),
            randomize,
            mode,
        )
    }

    /// An episode's evaluation score: Gather apples − bombs, Maze success,
    /// Flagrun the share of its flags reached.
    pub fn score(&self, last: &Info) -> f64 {
        (scenes::of(&self.scene).score)(last)
    }

    /// What [`Scenario::score`] measures, in words.
    pub fn score_meaning(&self) -> &'static str {
        scenes::of(&self.scene).score_meaning
    }

    /// Gather: an episode's score as the authors' code reports it (Table 1),
    /// the best running total of apples − bombs. `None` for the others,
    /// whose score is the same either way.
    pub fn score_best(&self, last: &Info) -> Option<f64> {
        (scenes::of(&self.scene).score_best)(last)
    }
}

/// Euclidean distance in the floor plane (a plain square root: the same bits
/// on every machine, unlike a platform `hypot`).
pub fn distance_2d(a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
    (dx * dx + dy * dy).sqrt()
}
