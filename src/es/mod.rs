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
//!   (parameters, Adam moments, observation statistics, counters); noise
//!   indices drawn per generation, the update.
//! - [`work`]: a generation as small work items, and their outcomes.
//! - [`method`]: the seam: a method makes work items, runs one in a worker,
//!   folds the outcomes; [`method::FlatEs`] is S-ES over any [`task::Task`].
//! - [`evaluator`]: what maps items to outcomes (threads here, MPI ranks in
//!   `crate::cluster`).
//! - [`task`]: what flat ES knows of the world, `episode(params) -> return`.
//! - [`tally`]: episodes' diagnostics.
//! - [`checkpoint`]: the whole state plus the resolved config on disk.
//! - [`toy`]: small problems to test the optimiser on.

pub mod adam;
pub mod checkpoint;
pub mod evaluator;
pub mod method;
pub mod noise;
pub mod shaping;
pub mod strategy;
pub mod tally;
pub mod task;
pub mod toy;
pub mod work;

pub use evaluator::{Evaluator, Threads};
pub use method::{FlatEs, Method, Metrics};
pub use noise::NoiseTable;
pub use strategy::{EsConfig, EsState, Strategy};
pub use tally::Tally;
pub use task::{Episode, EpisodeContext, Task};
