//! `shes`: Scalable Hierarchical Evolution Strategies in pure Rust.
//!
//! The layers, each a folder or module, data flowing one way (a module
//! uses only those above it):
//! - [`sim`]: the simulator: the robot description (URDF + parameters
//!   file) as plain data, that robot on Rapier in MuJoCo's `qpos`/`qvel`
//!   conventions, the scene layouts as data, Gather's range sensors;
//! - [`env`]: the environments (Gymnasium-shaped `reset`/`step`), the one
//!   registry that builds them, the one episode loop;
//! - [`policy`]: the tanh MLP over a flat parameter vector and the running
//!   observation normalisation (beside `env`: neither uses the other);
//! - [`es`]: Scalable Evolution Strategies: noise table, ranks, Adam, the
//!   method/work-item seam, evaluators, checkpoints, toy problems;
//! - [`hrl`]: the SHES hierarchy (controller, primitive, goal encodings,
//!   primitive reward) and its co-evolution;
//! - [`train`]: training as a product: run folders, metrics, checkpoints,
//!   evaluation, learning curves;
//! - [`cluster`]: training over MPI ranks (the `mpi` feature);
//! - [`app`]: the `shes` command and what only it uses: throughput
//!   benchmarks, episode pictures, open-loop traces;
//! - [`rng`], [`fsutil`], [`hash`], [`field_error`]: seeded random
//!   streams, atomic file writes, the one hash of exact bits and the one
//!   out-of-range error, which every layer may use.

pub mod app;
pub mod cluster;
pub mod env;
pub mod es;
pub mod field_error;
pub mod fsutil;
pub mod hash;
pub mod hrl;
pub mod policy;
pub mod rng;
pub mod sim;
pub mod train;
