//! The SHES hierarchy: a controller that sets a goal every `c` steps and a
//! primitive that walks to it, each its own tanh MLP with its own
//! observation statistics.
//!
//! - **Controller** (every `interval` steps, on the env observation):
//!   `direct`: two tanh outputs × `distance` k give a relative (x, y) goal,
//!   each coordinate pushed out to at least 1/√2 in magnitude (sign kept),
//!   so a goal is always at least 1 m away; `onehot`: d outputs tied to d
//!   equal directions around the robot (relative to its yaw; direction h
//!   points at the centre of sensor bin h, −π + (h + ½)·2π/d), the argmax
//!   o_h sets the goal max(o_h·k, 1) m along its direction. The absolute
//!   target then stays fixed until the next controller step.
//! - **Primitive** (every step): input [goal encoding (3), its part of the
//!   env observation: all of it, or with `primitive_obs = robot` only the
//!   robot's qpos and qvel ([`crate::env::Env::robot_obs`])];
//!   `angle` (default, the authors'): sin θ, cos θ, d/1000 with θ the bearing
//!   of the target minus the torso's yaw and d the distance to it after the
//!   previous step (d_c, the distance when the goal was set, right after a
//!   controller step); `angle_dc`: the same with d_c throughout (the earlier
//!   default); `vector`: the unit vector to the target in the world frame
//!   and d/1000. Output: the 8 torques (tanh × 30).
//! - **Primitive reward** each step: 1 − d_t/d_c + (1 if d_t < 1 else 0)
//!   ([`crate::env::goal::walk_reward`], Flagrun's reward too).
//!
//! [`HierarchyAgent`] acts in an env ([`run_episode`]: one episode); [`shes`] co-evolves
//! the two networks.

pub mod shes;

use serde::{Deserialize, Serialize};

use std::ops::Range;

use crate::env::episode::{self, Agent, EpisodeEnd};
use crate::env::goal::{REACH_RADIUS, bearing_inputs, progress, walk_reward};
use crate::env::{Env, distance_2d};
use crate::es::Tally;
use crate::policy::{Init, Mlp, MlpScratch, ObsNorm, ObsStats, PackedParams};

/// Inputs the goal encoding adds in front of the env observation.
pub const GOAL_INPUTS: usize = 3;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    /// A relative (x, y) goal.
    Direct,
    /// One output per direction around the robot.
    Onehot,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum GoalEncoding {
    /// sin θ, cos θ in the torso's frame, and the distance to the target
    /// after the previous step / 1000 (d_c right after a controller step):
    /// the authors' input.
    Angle,
    /// sin θ, cos θ, and d_c / 1000 (the distance at which the goal was set,
    /// fixed until the next controller step): the earlier default.
    #[serde(rename = "angle_dc")]
    #[value(name = "angle_dc")]
    AngleDc,
    /// Unit vector to the target (world frame), d_t / 1000.
    Vector,
}

/// Which part of the env observation the primitive reads after its goal
/// inputs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PrimitiveObs {
    /// The whole env observation (sensors, time, target too): the authors'
    /// code without its `prim_specific_obs` option.
    #[default]
    Full,
    /// Only the robot's qpos and qvel, as the authors' pre-trained runs
    /// (`prim_specific_obs`): the same inputs as a Flagrun walker, so one
    /// can seed the other.
    Robot,
}

/// The hierarchy's shape and constants (configuration only).
#[derive(Clone, Debug, PartialEq)]
pub struct Hierarchy {
    pub controller: Mlp,
    pub primitive: Mlp,
    pub kind: ControllerKind,
    pub encoding: GoalEncoding,
    /// Env steps between controller steps (c).
    pub interval: u64,
    /// Largest goal distance (k).
    pub distance: f64,
    /// How both networks' first parameters are drawn.
    pub init: Init,
    /// The part of the env observation the primitive reads.
    pub primitive_obs: Range<usize>,
}

impl Hierarchy {
    /// Networks for an env with `obs_size` observations and `actions`
    /// torques of ±`action_scale`; one-hot controllers get `directions`
    /// outputs.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        obs_size: usize,
        actions: usize,
        action_scale: f32,
        hidden: &[usize],
        kind: ControllerKind,
        directions: usize,
        encoding: GoalEncoding,
        interval: u64,
        distance: f64,
    ) -> Hierarchy {
        let controller = match kind {
            ControllerKind::Direct => Mlp::new(obs_size, hidden, 2, distance as f32),
            ControllerKind::Onehot => Mlp::new(obs_size, hidden, directions, 1.0),
        };
        Hierarchy {
            controller,
            primitive: Mlp::new(GOAL_INPUTS + obs_size, hidden, actions, action_scale),
            kind,
            encoding,
            interval,
            distance,
            init: Init::default(),
            primitive_obs: 0..obs_size,
        }
    }

    /// The same hierarchy with its networks drawn by `init`.
    pub fn with_init(self, init: Init) -> Hierarchy {
        Hierarchy { init, ..self }
    }

    /// The same hierarchy with a primitive that reads only `part` of the
    /// env observation (after its goal inputs).
    pub fn with_primitive_obs(self, part: Range<usize>) -> Hierarchy {
        assert!(
            part.end <= self.controller.inputs(),
            "inside the observation"
        );
        Hierarchy {
            primitive: self.primitive.with_inputs(GOAL_INPUTS + part.len()),
            primitive_obs: part,
            ..self
        }
    }

    /// The relative goal (world frame) from the controller's output, for a
    /// robot facing `yaw`.
    pub fn goal(&self, output: &[f32], yaw: f64) -> [f64; 2] {
        match self.kind {
            ControllerKind::Direct => {
                let push = |v: f32| {
                    let v = f64::from(v);
                    let floor = std::f64::consts::FRAC_1_SQRT_2;
                    if v.abs() < floor {
                        floor.copysign(if v == 0.0 { 1.0 } else { v })
                    } else {
                        v
                    }
                };
                [push(output[0]), push(output[1])]
            }
            ControllerKind::Onehot => {
                let d = output.len();
                let mut h = 0;
                for (i, &o) in output.iter().enumerate() {
                    if o > output[h] {
                        h = i;
                    }
                }
                let width = std::f64::consts::TAU / d as f64;
                let angle = yaw - std::f64::consts::PI + (h as f64 + 0.5) * width;
                let r = (f64::from(output[h]) * self.distance).max(1.0);
                [r * libm::cos(angle), r * libm::sin(angle)]
            }
        }
    }

    /// Writes the primitive's goal inputs.
    pub fn encode(&self, torso: [f64; 2], yaw: f64, target: [f64; 2], d_c: f64, out: &mut [f32]) {
        let (dx, dy) = (target[0] - torso[0], target[1] - torso[1]);
        let d_t = (dx * dx + dy * dy).sqrt();
        match self.encoding {
            GoalEncoding::Angle => out.copy_from_slice(&bearing_inputs(torso, yaw, target, d_t)),
            GoalEncoding::AngleDc => out.copy_from_slice(&bearing_inputs(torso, yaw, target, d_c)),
            GoalEncoding::Vector => {
                let (ux, uy) = if d_t > 0.0 {
                    (dx / d_t, dy / d_t)
                } else {
                    (0.0, 0.0)
                };
                out[0] = ux as f32;
                out[1] = uy as f32;
                out[2] = (d_t / 1000.0) as f32;
            }
        }
    }
}

/// One episode of the hierarchy.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EpisodeOutcome {
    /// The env's side: its return (the controller's fitness), steps, how
    /// it ended.
    pub end: EpisodeEnd,
    /// The primitive's return.
    pub primitive_return: f64,
    /// Its diagnostics: whether the env ended it early (a fall), the goals
    /// the controller set and those the torso came within 1 m of, their
    /// distances and progress, the controller's saturated outputs.
    pub tally: Tally,
}

/// Parameters (packed for the forward pass) and frozen statistics of both
/// networks.
pub struct Policies<'a> {
    pub controller: &'a PackedParams,
    pub primitive: &'a PackedParams,
    pub controller_norm: &'a ObsNorm,
    pub primitive_norm: &'a ObsNorm,
}

/// Reusable buffers for [`HierarchyAgent`].
pub struct Scratch {
    controller: MlpScratch,
    primitive: MlpScratch,
    ctrl_in: Vec<f32>,
    ctrl_out: Vec<f32>,
    prim_raw: Vec<f32>,
    prim_in: Vec<f32>,
}

impl Scratch {
    pub fn new(h: &Hierarchy) -> Scratch {
        Scratch {
            controller: h.controller.scratch(),
            primitive: h.primitive.scratch(),
            ctrl_in: vec![0.0; h.controller.inputs()],
            ctrl_out: vec![0.0; h.controller.outputs()],
            prim_raw: vec![0.0; h.primitive.inputs()],
            prim_in: vec![0.0; h.primitive.inputs()],
        }
    }
}

/// Where an episode's observations go when its rollout contributes them.
pub struct ObsSinks<'a> {
    pub controller: &'a mut ObsStats,
    pub primitive: &'a mut ObsStats,
}

/// The goal the controller set, as the episode follows it.
#[derive(Clone, Copy, Debug)]
struct Goal {
    target: [f64; 2],
    d_c: f64,
    /// The distance after the last step.
    d: f64,
    reached: bool,
}

/// A goal the controller set, as pictures show it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GoalSet {
    /// Env steps taken before it was set.
    pub step: u64,
    /// The torso (x, y) when it was set.
    pub from: [f64; 2],
    /// The absolute target (x, y).
    pub target: [f64; 2],
}

/// The hierarchy as an [`Agent`]: a controller step every `interval`
/// steps, the primitive's torques every step, the primitive's reward and
/// the goal diagnostics kept along the way.
pub struct HierarchyAgent<'a> {
    h: &'a Hierarchy,
    policies: &'a Policies<'a>,
    scratch: &'a mut Scratch,
    sinks: Option<ObsSinks<'a>>,
    /// Each goal set, when recording.
    goals: Option<&'a mut Vec<GoalSet>>,
    episode: HierarchyEpisode,
}

/// Where an episode of the hierarchy stands: the goal, the steps, the
/// primitive's return and the diagnostics so far. An agent acting one step
/// at a time (Python's `act`) keeps it between steps.
#[derive(Clone, Debug, Default)]
pub struct HierarchyEpisode {
    goal: Option<Goal>,
    steps: u64,
    primitive_return: f64,
    tally: Tally,
}

impl<'a> HierarchyAgent<'a> {
    pub fn new(
        h: &'a Hierarchy,
        policies: &'a Policies<'a>,
        scratch: &'a mut Scratch,
        sinks: Option<ObsSinks<'a>>,
        goals: Option<&'a mut Vec<GoalSet>>,
    ) -> Self {
        HierarchyAgent {
            h,
            policies,
            scratch,
            sinks,
            goals,
            episode: HierarchyEpisode::default(),
        }
    }

    /// An agent without recording that goes on from `episode`.
    pub fn resume(
        h: &'a Hierarchy,
        policies: &'a Policies<'a>,
        scratch: &'a mut Scratch,
        episode: HierarchyEpisode,
    ) -> Self {
        HierarchyAgent {
            episode,
            ..HierarchyAgent::new(h, policies, scratch, None, None)
        }
    }

    /// Where the episode stands, to [`HierarchyAgent::resume`] it.
    pub fn pause(self) -> HierarchyEpisode {
        self.episode
    }

    /// The episode's outcome, once `end` says how it ended.
    pub fn finish(mut self, end: EpisodeEnd) -> EpisodeOutcome {
        self.close_goal();
        self.episode.tally.terminated = u64::from(end.terminated);
        EpisodeOutcome {
            end,
            primitive_return: self.episode.primitive_return,
            tally: self.episode.tally,
        }
    }

    /// Counts the progress of the goal being left.
    fn close_goal(&mut self) {
        if let Some(g) = &self.episode.goal {
            self.episode.tally.goal_progress_sum += progress(g.d, g.d_c);
        }
    }

    /// A controller step: the goal it sets from the env observation `obs`.
    fn set_goal(&mut self, obs: &[f32], torso: [f64; 2], yaw: f64) -> Goal {
        let (h, s) = (self.h, &mut *self.scratch);
        if let Some(sinks) = self.sinks.as_mut() {
            sinks.controller.push(obs);
        }
        self.policies.controller_norm.apply(obs, &mut s.ctrl_in);
        h.controller.forward(
            self.policies.controller,
            &s.ctrl_in,
            &mut s.controller,
            &mut s.ctrl_out,
        );
        let scale = match h.kind {
            ControllerKind::Direct => h.distance as f32,
            ControllerKind::Onehot => 1.0,
        };
        let tally = &mut self.episode.tally;
        tally.controller_outputs += s.ctrl_out.len() as u64;
        tally.controller_saturated +=
            s.ctrl_out.iter().filter(|o| o.abs() > 0.99 * scale).count() as u64;
        let rel = h.goal(&s.ctrl_out, yaw);
        let d_c = (rel[0] * rel[0] + rel[1] * rel[1]).sqrt();
        tally.goals_set += 1;
        tally.goal_distance_sum += d_c;
        let target = [torso[0] + rel[0], torso[1] + rel[1]];
        if let Some(goals) = self.goals.as_mut() {
            goals.push(GoalSet {
                step: self.episode.steps,
                from: torso,
                target,
            });
        }
        Goal {
            target,
            d_c,
            d: d_c,
            reached: false,
        }
    }
}

impl Agent for HierarchyAgent<'_> {
    fn act(&mut self, obs: &[f32], torso: [f64; 2], yaw: f64, action: &mut [f32]) {
        if self.episode.steps.is_multiple_of(self.h.interval) {
            self.close_goal();
            self.episode.goal = Some(self.set_goal(obs, torso, yaw));
        }
        self.episode.steps += 1;
        let (h, s) = (self.h, &mut *self.scratch);
        let g = self.episode.goal.as_ref().expect("set at step 0");
        let (goal_inputs, robot) = s.prim_raw.split_at_mut(GOAL_INPUTS);
        h.encode(torso, yaw, g.target, g.d_c, goal_inputs);
        robot.copy_from_slice(&obs[h.primitive_obs.clone()]);
        if let Some(sinks) = self.sinks.as_mut() {
            sinks.primitive.push(&s.prim_raw);
        }
        self.policies
            .primitive_norm
            .apply(&s.prim_raw, &mut s.prim_in);
        h.primitive.forward(
            self.policies.primitive,
            &s.prim_in,
            &mut s.primitive,
            action,
        );
    }

    fn moved(&mut self, torso: [f64; 2]) {
        let g = self.episode.goal.as_mut().expect("set at step 0");
        g.d = distance_2d(torso, g.target);
        self.episode.primitive_return += walk_reward(g.d, g.d_c);
        if g.d < REACH_RADIUS && !g.reached {
            g.reached = true;
            self.episode.tally.goals_reached += 1;
        }
    }
}

/// Runs one episode of the hierarchy in `env` from `seed`; `action_noise`
/// is the standard deviation of the noise added to each torque. Records
/// observations into `sinks`, the goals set into `goals` and the torso's
/// path into `path`, each when given.
#[allow(clippy::too_many_arguments)]
pub fn run_episode(
    h: &Hierarchy,
    env: &mut dyn Env,
    policies: &Policies,
    seed: u64,
    action_noise: f32,
    scratch: &mut Scratch,
    sinks: Option<ObsSinks>,
    goals: Option<&mut Vec<GoalSet>>,
    path: Option<&mut Vec<[f64; 2]>>,
) -> EpisodeOutcome {
    let mut agent = HierarchyAgent::new(h, policies, scratch, sinks, goals);
    let end = episode::run(env, &mut agent, seed, action_noise, path);
    agent.finish(end)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hierarchy(kind: ControllerKind, encoding: GoalEncoding) -> Hierarchy {
        Hierarchy::new(50, 8, 30.0, &[4], kind, 10, encoding, 25, 5.0)
    }

    #[test]
    fn direct_goals_are_pushed_out_to_one_over_root_two() {
        let h = hierarchy(ControllerKind::Direct, GoalEncoding::Angle);
        let r = std::f64::consts::FRAC_1_SQRT_2;
        assert_eq!(h.goal(&[0.1, -0.2], 0.0), [r, -r]);
        assert_eq!(h.goal(&[0.0, 3.0], 1.0), [r, 3.0]);
        assert_eq!(h.goal(&[-4.5, 5.0], 0.0), [-4.5, 5.0]);
    }

    #[test]
    fn onehot_goals_follow_the_argmax_direction() {
        let h = hierarchy(ControllerKind::Onehot, GoalEncoding::Angle);
        // Output 5 is the bin starting straight ahead: its centre is +18°.
        let mut o = [0.0f32; 10];
        o[5] = 0.8;
        let g = h.goal(&o, 0.0);
        let a = 18f64.to_radians();
        assert!(
            (g[0] - 4.0 * a.cos()).abs() < 1e-6 && (g[1] - 4.0 * a.sin()).abs() < 1e-6,
            "{g:?}"
        );
        // Rotating the robot rotates the goal; a small output still gives 1 m.
        o[5] = 0.05;
        let g = h.goal(&o, std::f64::consts::FRAC_PI_2);
        assert!(((g[0] * g[0] + g[1] * g[1]).sqrt() - 1.0).abs() < 1e-9);
        assert!(g[1] > 0.9, "facing +y, bin 5 points near +y: {g:?}");
    }

    #[test]
    fn encodings() {
        let mut out = [0.0f32; 3];
        let h = hierarchy(ControllerKind::Direct, GoalEncoding::Angle);
        // Target straight to the left of a robot facing +x, 2 m away (the
        // goal was set 2.5 m away): the input is today's distance.
        h.encode([1.0, 1.0], 0.0, [1.0, 3.0], 2.5, &mut out);
        assert!(
            (out[0] - 1.0).abs() < 1e-6 && out[1].abs() < 1e-6 && (out[2] - 0.002).abs() < 1e-9
        );
        let dc = hierarchy(ControllerKind::Direct, GoalEncoding::AngleDc);
        dc.encode([1.0, 1.0], 0.0, [1.0, 3.0], 2.5, &mut out);
        assert!((out[0] - 1.0).abs() < 1e-6 && (out[2] - 0.0025).abs() < 1e-9);
        // Facing +y, the same target is straight ahead.
        h.encode(
            [1.0, 1.0],
            std::f64::consts::FRAC_PI_2,
            [1.0, 3.0],
            2.5,
            &mut out,
        );
        assert!(out[0].abs() < 1e-6 && (out[1] - 1.0).abs() < 1e-6);
        let v = hierarchy(ControllerKind::Direct, GoalEncoding::Vector);
        v.encode([1.0, 1.0], 0.7, [4.0, 5.0], 9.0, &mut out);
        assert_eq!(out, [0.6, 0.8, 0.005]);
    }
}
