//! The bare Ant on an open floor: walk forward. The robot alone, as
//! Gymnasium's Ant-v5 poses it, for users who want a plain locomotion task.
//!
//! **Scene** (`scenes/ant_open.toml`): a floor, no walls.
//!
//! **Action** (8): torques in actuator order hip_4, ankle_4, hip_1,
//! ankle_1, hip_2, ankle_2, hip_3, ankle_3, each clamped to ±30 N m.
//!
//! **Observation** (29): qpos (torso x, y, z, quaternion w, x, y, z, the 8
//! hinges) then qvel clamped ±10, the robot part of every shes env.
//! Gymnasium's Ant-v5 leaves out x and y (27 values); here they stay, so
//! that a policy's robot inputs are laid out as in the other scenes.
//!
//! **Reward** each step: `forward_weight` · (x after − x before) / Δt +
//! `healthy_reward` − `ctrl_cost_weight` · Σ (torque / its limit)², Δt the
//! env step (0.1 s), the torques as applied (clamped). With the default
//! weights (1, 1, 0.5) this is Ant-v5's reward without its contact cost.
//!
//! **Termination**: the state is not finite, the physics blows up
//! (`info.failed`), or the torso height leaves [min_z, max_z] (then
//! `dying_penalty` and no healthy reward on that step). Truncated at
//! `episode_steps` (1000) by [`super::TimeLimit`].
//!
//! **Info**: `distance` holds the torso's x, how far it walked.

use rand::{SeedableRng, rngs::Xoshiro256PlusPlus};

use super::TimeLimit;
use super::body::{AntBody, Embodied, body_queries};
use super::scene_entry::SceneEntry;
use super::{Env, Info, Step};
use crate::sim::physics::PhysicsConfig;
use crate::sim::robot::RobotModel;
use crate::sim::scene::{OpenScene, Scene};

pub struct AntWalk {
    scene: OpenScene,
    body: AntBody,
    /// Each actuator's torque limit (for the control cost).
    limits: Vec<f64>,
    /// The env step's duration (s).
    dt: f64,
    t: u64,
    obs: Vec<f32>,
}

/// The scene's entry in the registry ([`super::scenes`]).
pub const SCENE: SceneEntry = SceneEntry {
    name: "ant",
    kind: "open",
    file: "scenes/ant_open.toml",
    text: crate::sim::scene::OPEN_TOML,
    title: "Ant on an open floor",
    gym_id: "shes/Ant-v0",
    score_meaning: "distance walked along +x (m)",
    parse: |text| toml::from_str(text).map(Scene::Open),
    env: |scene, robot, physics, randomize, _| {
        let Scene::Open(o) = scene else {
            unreachable!("the registry hands each entry its own kind")
        };
        let env = AntWalk::new(o.clone(), robot, physics).with_randomization(randomize);
        Box::new(TimeLimit::new(env, o.episode_steps))
    },
    score: |last| last.distance,
    score_best: |_| None,
    directions: |_| 8,
    target_radius: |_| None,
    describe: |s| format!("{:.2} m along +x", s.last[0]),
};

impl AntWalk {
    pub fn new(scene: OpenScene, robot: RobotModel, physics: PhysicsConfig) -> AntWalk {
        let limits = robot
            .actuators
            .iter()
            .map(|a| {
                a.ctrl_range[0]
                    .abs()
                    .max(a.ctrl_range[1].abs())
                    .max(f64::MIN_POSITIVE)
            })
            .collect();
        let dt = physics.timestep * physics.frame_skip as f64;
        let body = AntBody::new(robot, physics, Vec::new());
        let obs = vec![0.0; body.obs_size()];
        AntWalk {
            scene,
            body,
            limits,
            dt,
            t: 0,
            obs,
        }
    }

    fn info(&self) -> Info {
        let (torso, yaw) = self.body.torso();
        Info {
            t: self.t,
            torso,
            yaw,
            distance: torso[0],
            ..Info::default()
        }
    }
}

impl Embodied for AntWalk {
    fn body_mut(&mut self) -> &mut AntBody {
        &mut self.body
    }
}

impl Env for AntWalk {
    body_queries!();

    fn obs_bounds(&self) -> Vec<(f32, f32)> {
        self.body.obs_bounds()
    }

    fn robot_obs(&self) -> std::ops::Range<usize> {
        0..self.obs.len()
    }

    fn reset(&mut self, seed: u64) -> &[f32] {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        self.body.reset(&self.scene.start, &mut rng);
        self.t = 0;
        self.body.write_obs(&mut self.obs);
        &self.obs
    }

    fn step(&mut self, action: &[f64]) -> Step<'_> {
        let (before, _) = self.body.torso();
        let failed = self.body.step(action).is_err() || !self.body.is_finite();
        self.t += 1;
        let (after, _) = self.body.torso();
        let w = &self.scene.reward;
        let term = &self.scene.termination;
        let fell = !(term.min_z..=term.max_z).contains(&after[2]);
        let ctrl_cost: f64 = action
            .iter()
            .zip(&self.limits)
            .map(|(a, limit)| {
                let a = a.clamp(-limit, *limit) / limit;
                a * a
            })
            .sum();
        let mut reward = if failed {
            0.0
        } else {
            w.forward_weight * (after[0] - before[0]) / self.dt - w.ctrl_cost_weight * ctrl_cost
        };
        if fell && !failed {
            reward += term.dying_penalty;
        } else if !failed {
            reward += w.healthy_reward;
        }
        self.body.write_obs(&mut self.obs);
        let mut info = self.info();
        info.failed = failed;
        Step {
            obs: &self.obs,
            reward,
            terminated: failed || fell,
            truncated: false,
            info,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::{Mode, Scenario};
    use crate::sim::robot::RobotFiles;

    fn env() -> Box<dyn Env> {
        let scene = crate::env::scenes::load("ant").unwrap();
        Scenario::new(scene, RobotFiles::ant().model().unwrap()).env(Mode::Training)
    }

    #[test]
    fn standing_still_earns_the_healthy_reward_and_torques_cost() {
        let mut env = env();
        assert_eq!(env.reset(0).len(), 29);
        let mut still = 0.0;
        for _ in 0..20 {
            let s = env.step(&[0.0; 8]);
            assert!(!s.terminated && !s.truncated);
            still += s.reward;
        }
        // Settling on its legs moves the torso a little: about 1 per step.
        assert!((still / 20.0 - 1.0).abs() < 0.2, "{still}");
        // The reward is the forward term + 1 − 0.5 Σ (torque / limit)²:
        // full torque on every joint costs 0.5 × 8, and torques past the
        // limit cost no more than the limit.
        let mut env = env;
        env.reset(0);
        let before = env.torso_pose().0[0];
        let step = env.step(&[1e6; 8]);
        let forward = (step.info.torso[0] - before) / 0.1;
        assert!(!step.terminated);
        let rest = step.reward - forward;
        assert!((rest - (1.0 - 0.5 * 8.0)).abs() < 1e-9, "{rest}");
    }
}
