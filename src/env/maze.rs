//! Ant Maze: reach a target in the U-shaped corridor.
//!
//! **Scene** (`scenes/ant_maze.toml`): wall blocks of 8 × 8 × 4 m from the
//! grid, the ant's cell at the origin; free cells (0,0) (8,0) (16,0) (16,8)
//! (0,16) (8,16) (16,16).
//!
//! **Action** (8): torques in actuator order hip_4, ankle_4, hip_1,
//! ankle_1, hip_2, ankle_2, hip_3, ankle_3, each clamped to ±30 N m.
//!
//! **Observation** (32 for the Ant: the robot's qpos and qvel, then 3):
//!
//! | index  | meaning                                                  |
//! |--------|----------------------------------------------------------|
//! | 0..3   | torso x, y, z (m)                                        |
//! | 3..7   | torso quaternion w, x, y, z                              |
//! | 7..15  | hip_1, ankle_1, hip_2, ankle_2, hip_3, ankle_3, hip_4, ankle_4 (rad) |
//! | 15..18 | torso linear velocity, world frame, clamped ±10          |
//! | 18..21 | torso angular velocity, torso frame, clamped ±10         |
//! | 21..29 | joint rates in the order of 7..15, clamped ±10           |
//! | 29     | t · 0.001 (t = env steps since reset)                    |
//! | 30..32 | target x, y · 0.01                                        |
//!
//! **Reward** each step: −‖torso_xy − target‖ after the step.
//!
//! **Start**: torso at (0, 0, 0.75), joints 0 (HIRO's noise optional). In
//! [`Mode::Training`] the target is drawn uniformly from [−4, 20]², rejected
//! inside or within `target_clearance` of a wall (so every target is
//! reachable); in [`Mode::Evaluation`] it is (0, 16).
//!
//! **Termination**: none, but a physics failure (`info.failed`). Episodes
//! are truncated at 500 steps by [`super::TimeLimit`]. `info.success` is
//! distance < 5 (the evaluation score reads it at the last step).

use rand::{RngExt, SeedableRng, rngs::Xoshiro256PlusPlus};

use super::TimeLimit;
use super::body::{AntBody, Embodied, body_queries};
use super::scene_entry::SceneEntry;
use super::{Env, Info, Mode, Step, distance_2d};
use crate::sim::physics::PhysicsConfig;
use crate::sim::robot::RobotModel;
use crate::sim::scene::{MazeScene, Scene};

/// Inputs after the robot's: time, target x, target y.
const TASK_INPUTS: usize = 3;

pub struct AntMaze {
    scene: MazeScene,
    body: AntBody,
    mode: Mode,
    target: [f64; 2],
    t: u64,
    obs: Vec<f32>,
}

/// The scene's entry in the registry ([`super::scenes`]).
pub const SCENE: SceneEntry = SceneEntry {
    name: "maze",
    kind: "maze",
    file: "scenes/ant_maze.toml",
    text: crate::sim::scene::MAZE_TOML,
    title: "Ant Maze",
    gym_id: "shes/AntMaze-v0",
    score_meaning: "success rate at the evaluation target",
    parse: |text| toml::from_str(text).map(Scene::Maze),
    env: |scene, robot, physics, randomize, mode| {
        let Scene::Maze(m) = scene else {
            unreachable!("the registry hands each entry its own kind")
        };
        let env = AntMaze::new(m.clone(), robot, physics, mode).with_randomization(randomize);
        Box::new(TimeLimit::new(env, m.episode_steps))
    },
    score: |last| f64::from(u8::from(last.success)),
    score_best: |_| None,
    directions: |_| 8,
    target_radius: |scene| match scene {
        Scene::Maze(m) => Some(m.evaluation.success_radius),
        _ => None,
    },
    describe: |s| {
        let d = s.targets.first().map_or(0.0, |t| distance_2d(s.last, *t));
        format!("final distance to target {d:.2} m")
    },
};

impl AntMaze {
    pub fn new(scene: MazeScene, robot: RobotModel, physics: PhysicsConfig, mode: Mode) -> AntMaze {
        let body = AntBody::new(robot, physics, scene.walls());
        let obs = vec![0.0; body.obs_size() + TASK_INPUTS];
        let mut env = AntMaze {
            target: scene.evaluation.target,
            scene,
            body,
            mode,
            t: 0,
            obs,
        };
        env.observe();
        env
    }

    /// A training target: uniform on the target box, rejecting walls.
    pub fn sample_target(scene: &MazeScene, rng: &mut Xoshiro256PlusPlus) -> [f64; 2] {
        let t = &scene.training;
        loop {
            let x = rng.random_range(t.target_x[0]..t.target_x[1]);
            let y = rng.random_range(t.target_y[0]..t.target_y[1]);
            if scene.is_valid_target(x, y) {
                return [x, y];
            }
        }
    }

    pub fn target(&self) -> [f64; 2] {
        self.target
    }

    /// Writes the observation from the current state.
    pub fn observe(&mut self) {
        let n = self.body.obs_size();
        self.body.write_obs(&mut self.obs[..n]);
        self.obs[n] = self.t as f32 * 0.001;
        self.obs[n + 1] = (self.target[0] * 0.01) as f32;
        self.obs[n + 2] = (self.target[1] * 0.01) as f32;
    }

    fn info(&self) -> Info {
        let (torso, yaw) = self.body.torso();
        let distance = distance_2d([torso[0], torso[1]], self.target);
        Info {
            t: self.t,
            torso,
            yaw,
            distance,
            success: distance < self.scene.evaluation.success_radius,
            ..Info::default()
        }
    }
}

impl Embodied for AntMaze {
    fn body_mut(&mut self) -> &mut AntBody {
        &mut self.body
    }
}

impl Env for AntMaze {
    body_queries!();

    /// The robot's, then the time (≥ 0) and the target (unbounded).
    fn obs_bounds(&self) -> Vec<(f32, f32)> {
        let mut bounds = self.body.obs_bounds();
        bounds.push((0.0, f32::INFINITY));
        bounds.resize(self.obs.len(), super::UNBOUNDED);
        bounds
    }

    fn robot_obs(&self) -> std::ops::Range<usize> {
        0..self.body.obs_size()
    }

    fn reset(&mut self, seed: u64) -> &[f32] {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        self.target = match self.mode {
            Mode::Training => Self::sample_target(&self.scene, &mut rng),
            Mode::Evaluation => self.scene.evaluation.target,
        };
        self.body.reset(&self.scene.start, &mut rng);
        self.t = 0;
        self.observe();
        &self.obs
    }

    fn step(&mut self, action: &[f64]) -> Step<'_> {
        let failed = self.body.step(action).is_err() || !self.body.is_finite();
        self.t += 1;
        self.observe();
        let mut info = self.info();
        info.failed = failed;
        Step {
            obs: &self.obs,
            reward: if failed { 0.0 } else { -info.distance },
            terminated: failed,
            truncated: false,
            info,
        }
    }

    fn targets(&self) -> Vec<[f64; 2]> {
        vec![self.target]
    }
}
