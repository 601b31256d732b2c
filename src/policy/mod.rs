//! Policies: a tanh MLP over a flat parameter vector (the view ES
//! perturbs), and the running observation normalisation in front of it.

pub mod mlp;
pub mod obs_norm;
pub mod tanh;

pub use mlp::{Mlp, MlpScratch};
pub use obs_norm::{ObsNorm, ObsStats};
