//! What the scene registry ([`super::scenes`]) says of one built-in scene:
//! the type of each env file's `SCENE` entry.

use super::{Env, Info, Mode};
use crate::sim::physics::PhysicsConfig;
use crate::sim::randomize::Randomization;
use crate::sim::robot::RobotModel;
use crate::sim::scene::Scene;

/// What an episode's picture says about it (besides its seed and steps).
pub struct EpisodeSummary<'a> {
    /// Torso (x, y) at the end.
    pub last: [f64; 2],
    pub targets: &'a [[f64; 2]],
    /// Gather: the apples and the bombs eaten.
    pub eaten: [usize; 2],
}

/// One built-in scene.
pub struct SceneEntry {
    /// Its `--scene` name.
    pub name: &'static str,
    /// The `kind` its files declare.
    pub kind: &'static str,
    /// Its file, embedded in the binary.
    pub file: &'static str,
    pub text: &'static str,
    /// Its name in titles ("Ant Maze").
    pub title: &'static str,
    /// Its Gymnasium id.
    pub gym_id: &'static str,
    /// What [`SceneEntry::score`] measures, in words.
    pub score_meaning: &'static str,
    /// A file's text as this kind of scene (before its checks).
    pub parse: fn(&str) -> Result<Scene, toml::de::Error>,
    /// The scene's env (without its episode limit).
    pub env: fn(&Scene, RobotModel, PhysicsConfig, Randomization, Mode) -> Box<dyn Env>,
    /// An episode's evaluation score, from its last step's info.
    pub score: fn(&Info) -> f64,
    /// The score as the authors report it, where it differs (Gather).
    pub score_best: fn(&Info) -> Option<f64>,
    /// The one-hot controller's directions when the config leaves them 0.
    pub directions: fn(&Scene) -> usize,
    /// The radius drawn around each target in pictures.
    pub target_radius: fn(&Scene) -> Option<f64>,
    /// The end of an episode, in words ("final distance to target 1.20 m").
    pub describe: fn(&EpisodeSummary) -> String,
}

/// "1 apple", "2 apples".
pub fn plural(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}
