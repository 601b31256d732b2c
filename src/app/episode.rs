//! One episode recorded for a picture: the torso's path, the goals and
//! objects, and (through [`Filmed`], an env wrapper any driver can step)
//! every link's pose for a 3D replay. [`super::render`] draws a record as
//! SVG, [`super::replay`] as HTML.

use crate::env::episode::Agent;
use crate::env::gather::Object;
use crate::env::{Env, Mode, Scenario, Step};
use crate::es::EsState;
use crate::hrl::GoalSet;
use crate::sim::physics::{LinkPose, PhysicsConfig, StaticBox};
use crate::sim::robot::{RobotModel, Shape};
use crate::train::learner::{Learner, Recording};

/// What a picture shows of one episode.
#[derive(Clone, Debug, Default)]
pub struct EpisodeRecord {
    pub title: String,
    pub walls: Vec<StaticBox>,
    /// Torso (x, y) at reset and after every step (but a failed one).
    pub path: Vec<[f64; 2]>,
    pub targets: Vec<[f64; 2]>,
    /// Drawn as a circle around each target (the maze's success radius).
    pub target_radius: Option<f64>,
    pub objects: Vec<Object>,
    pub goals: Vec<GoalSet>,
    pub total_reward: f64,
    pub steps: u64,
    /// The link poses, for a 3D replay.
    pub film: Film,
}

/// Runs one episode of `scenario` from `seed`, `drive` choosing the
/// actions (and filling the record's path, goals, reward and steps), and
/// returns what a picture shows of it.
pub fn record_episode(
    scenario: &Scenario,
    seed: u64,
    mode: Mode,
    drive: impl FnOnce(&mut dyn Env, u64, &mut EpisodeRecord),
) -> EpisodeRecord {
    let scene = &scenario.scene;
    let mut record = EpisodeRecord {
        walls: scene.walls(),
        ..EpisodeRecord::default()
    };
    let film = Film::new(&scenario.robot, &scenario.physics);
    let mut env = Filmed::new(scenario.env(mode), film);
    drive(&mut env, seed, &mut record);
    record.targets = env.targets();
    record.objects = env.objects().to_vec();
    record.film = env.take();
    let steps = plural(record.steps as usize, "step");
    let entry = crate::env::scenes::of(scene);
    record.target_radius = (entry.target_radius)(scene);
    let summary = crate::env::scenes::EpisodeSummary {
        last: record.path.last().copied().unwrap_or_default(),
        targets: &record.targets,
        eaten: [true, false].map(|apple| {
            let o = &record.objects;
            o.iter()
                .filter(|o| o.apple == apple && o.eaten_at.is_some())
                .count()
        }),
    };
    let end = (entry.describe)(&summary);
    record.title = format!("{}, seed {seed}: {steps}, {end}", entry.title);
    record
}

/// A driver for [`record_episode`]: the trained policies of `state`.
pub fn trained<'a>(
    learner: &'a dyn Learner,
    state: &'a [EsState],
) -> impl FnOnce(&mut dyn Env, u64, &mut EpisodeRecord) + 'a {
    move |env, seed, record| {
        let mut recording = Recording::default();
        let (end, _) = learner.play(state, env, seed, Some(&mut recording));
        record.path = recording.path;
        record.goals = recording.goals;
        record.steps = end.steps;
        record.total_reward = end.env_return;
    }
}

pub use crate::env::scenes::plural;

/// A driver for [`record_episode`]: open-loop `controls`, one row per step
/// (each as wide as the env's actions, as `trace`'s parser checks), zeros
/// once they run out, until the episode ends; through the one episode loop
/// ([`crate::env::episode::run`]), so its actions are rounded to f32 as
/// every agent's are.
pub fn open_loop(controls: &[Vec<f64>]) -> impl FnOnce(&mut dyn Env, u64, &mut EpisodeRecord) + '_ {
    move |env, seed, record| {
        let mut agent = OpenLoop { controls, step: 0 };
        let end = crate::env::episode::run(env, &mut agent, seed, 0.0, Some(&mut record.path));
        record.steps = end.steps;
        record.total_reward = end.env_return;
    }
}

/// Plays rows of controls in order, then zeros.
struct OpenLoop<'a> {
    controls: &'a [Vec<f64>],
    step: usize,
}

impl Agent for OpenLoop<'_> {
    fn act(&mut self, _obs: &[f32], _torso: [f64; 2], _yaw: f64, action: &mut [f32]) {
        action.fill(0.0);
        if let Some(row) = self.controls.get(self.step) {
            debug_assert_eq!(row.len(), action.len(), "a row per actuator");
            for (a, &c) in action.iter_mut().zip(row) {
                *a = c as f32;
            }
        }
        self.step += 1;
    }
}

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
