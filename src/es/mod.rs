//! Scalable Evolution Strategies (Salimans et al., 2017) as the paper uses
//! them.
//!
//! **We maximise**: a task returns rewards, a higher fitness is better, and
//! every function here follows that sign.
//!
//! - [`noise`]: the shared Gaussian noise table; perturbations travel as
//!   indices into it.
//! - [`shaping`]: centred ranks.
//! - [`adam`]: the optimiser.
//! - [`strategy`]: configuration (immutable, serde) apart from state
//!   (parameters, Adam moments, observation statistics, counters); `ask`
//!   gives perturbation indices, `tell` takes fitnesses and returns the new
//!   state and metrics.
//! - [`task`]: what ES knows of the world, `episode(params) -> return`, and
//!   the parallel evaluation of a generation.
//! - [`checkpoint`]: the whole state plus the resolved config on disk.

pub mod adam;
pub mod checkpoint;
pub mod noise;
pub mod shaping;
pub mod strategy;
pub mod task;

pub use noise::NoiseTable;
pub use strategy::{EsConfig, EsState, Metrics, Strategy};
pub use task::{Episode, EpisodeContext, Tally, Task};
