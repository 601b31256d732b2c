//! Environments in the Gymnasium shape: `reset(seed) -> obs`,
//! `step(action) -> Step { obs, reward, terminated, truncated, info }`.
//!
//! - [`maze::AntMaze`]: reach a target in the U-maze.
//! - [`gather::AntGather`]: eat apples, avoid bombs.
//! - [`flagrun::AntFlagrun`]: walk to a flag that keeps moving (the
//!   primitives' pre-training task).
//! - [`TimeLimit`]: the episode limit (truncation, not termination), a
//!   wrapper as lifecycle concerns are; [`make`] builds a scene's env with
//!   its limit.
//!
//! Each env's module doc is its specification. Envs are `Send`, own their
//! buffers and reuse them: a step allocates nothing of ours (Rapier's step
//! allocates some scratch internally). Reset rebuilds the physics world, so
//! an episode depends only on its seed and actions.

pub mod body;
pub mod flagrun;
pub mod gather;
pub mod goal;
pub mod maze;

use std::ops::Range;

use crate::physics::PhysicsConfig;
use crate::robot::RobotModel;
use crate::scene::Scene;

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
    /// Starts an episode; everything random in it derives from `seed`.
    fn reset(&mut self, seed: u64) -> &[f32];
    /// Applies `action` (clamped to the actuators' ranges) for one env step.
    fn step(&mut self, action: &[f64]) -> Step<'_>;
    /// The torso's position (m) and yaw (rad) now (as `info` reports after
    /// a step; also valid right after reset).
    fn torso_pose(&self) -> ([f64; 3], f64);
    /// The targets an episode shows in pictures (the maze's goal).
    fn targets(&self) -> Vec<[f64; 2]> {
        Vec::new()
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

impl<E: Env> Env for TimeLimit<E> {
    fn obs_size(&self) -> usize {
        self.env.obs_size()
    }
    fn action_size(&self) -> usize {
        self.env.action_size()
    }
    fn robot_obs(&self) -> Range<usize> {
        self.env.robot_obs()
    }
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
    fn torso_pose(&self) -> ([f64; 3], f64) {
        self.env.torso_pose()
    }
    fn targets(&self) -> Vec<[f64; 2]> {
        self.env.targets()
    }
}

/// Training (random targets) or the evaluation protocol (the maze's fixed
/// target; Gather and Flagrun are the same in both).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    Training,
    Evaluation,
}

/// The env of `scene`, wrapped in its episode limit.
pub fn make(
    scene: &Scene,
    robot: &RobotModel,
    physics: &PhysicsConfig,
    mode: Mode,
) -> Box<dyn Env> {
    match scene {
        Scene::Maze(m) => Box::new(TimeLimit::new(
            maze::AntMaze::new(m.clone(), robot.clone(), physics.clone(), mode),
            m.episode_steps,
        )),
        Scene::Gather(g) => Box::new(TimeLimit::new(
            gather::AntGather::new(g.clone(), robot.clone(), physics.clone()),
            g.episode_steps,
        )),
        Scene::Flagrun(f) => Box::new(TimeLimit::new(
            flagrun::AntFlagrun::new(f.clone(), robot.clone(), physics.clone()),
            f.episode_steps,
        )),
    }
}

/// Euclidean distance in the floor plane (a plain square root: the same bits
/// on every machine, unlike a platform `hypot`).
pub fn distance_2d(a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
    (dx * dx + dy * dy).sqrt()
}
