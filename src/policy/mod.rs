//! Policies: a tanh MLP over a flat parameter vector (the view ES
//! perturbs), and the running observation normalisation in front of it.

pub mod mlp;
pub mod obs_norm;
pub mod tanh;

pub use mlp::{Init, Mlp, MlpScratch, PackedParams};
pub use obs_norm::{ObsNorm, ObsStats};

/// Hidden layer sizes of the default networks: the authors' three of 256
/// (OpenAI's S-ES starter has two).
pub const DEFAULT_HIDDEN: [usize; 3] = [256, 256, 256];
