//! Policies: a tanh MLP over a flat parameter vector (the view ES
//! perturbs), and the running observation normalisation in front of it.

pub mod mlp;
pub mod obs_norm;
pub mod tanh;

pub use mlp::{Mlp, MlpScratch};
pub use obs_norm::{ObsNorm, ObsStats};

/// Hidden layer sizes of the default policy (OpenAI's S-ES: two of 256).
pub const DEFAULT_HIDDEN: [usize; 2] = [256, 256];
