//! What flat ES knows of the world: a [`Task`] runs one episode of a
//! parameter vector and returns its total reward. [`super::method::FlatEs`]
//! optimises any task.

use super::tally::Tally;
use crate::policy::{ObsNorm, ObsStats};

/// What an episode may use besides the parameters.
pub struct EpisodeContext<'a> {
    /// The seed of everything random in this episode (start state, targets,
    /// action noise).
    pub seed: u64,
    /// The normalisation frozen at the start of the generation.
    pub obs_norm: &'a ObsNorm,
    /// Standard deviation of the Gaussian noise added to actions (0 when
    /// evaluating).
    pub action_noise: f32,
}

/// One episode's outcome.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Episode {
    /// Total reward. Non-finite counts as a failure.
    pub ret: f64,
    /// Env steps taken.
    pub steps: u64,
    /// What else it did, for the generation's diagnostics.
    pub tally: Tally,
}

/// Why an episode could not finish (a physics blow-up, say): the rollout
/// ranks lowest and is counted in the metrics.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeFailure {
    pub steps: u64,
    pub reason: String,
}

/// A problem ES can optimise.
pub trait Task: Send + Sync {
    /// Length of the parameter vector.
    fn num_params(&self) -> usize;
    /// Length of the observation the task normalises (0: none).
    fn obs_dim(&self) -> usize;
    /// Parameters to start from.
    fn initial_params(&self, seed: u64) -> Vec<f32>;
    /// Runs one episode; pushes every raw observation into `obs` when given.
    fn episode(
        &self,
        params: &[f32],
        ctx: &EpisodeContext,
        obs: Option<&mut ObsStats>,
    ) -> Result<Episode, EpisodeFailure>;
}

/// A borrowed task is a task (so that a method can run one it does not own).
impl<T: Task> Task for &T {
    fn num_params(&self) -> usize {
        (**self).num_params()
    }
    fn obs_dim(&self) -> usize {
        (**self).obs_dim()
    }
    fn initial_params(&self, seed: u64) -> Vec<f32> {
        (**self).initial_params(seed)
    }
    fn episode(
        &self,
        params: &[f32],
        ctx: &EpisodeContext,
        obs: Option<&mut ObsStats>,
    ) -> Result<Episode, EpisodeFailure> {
        (**self).episode(params, ctx, obs)
    }
}
