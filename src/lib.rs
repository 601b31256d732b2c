//! `shes`: Scalable Hierarchical Evolution Strategies in pure Rust.
//!
//! The layers, each a module, data flowing one way:
//! - [`robot`]: the robot description (URDF + parameters file) as plain data;
//! - [`physics`]: that robot on Rapier, stepped and read out in MuJoCo's
//!   `qpos`/`qvel` conventions;
//! - [`scene`]: the Ant Maze and Ant Gather layouts, as data;
//! - [`sensors`]: the Gather food and poison range sensors;
//! - [`env`]: the environments (Gymnasium-shaped `reset`/`step`);
//! - [`render`]: top-down SVG pictures of episodes;
//! - [`trace`]: open-loop control files in, state traces out (the validation
//!   path against MuJoCo);
//! - [`policy`]: the tanh MLP over a flat parameter vector and the running
//!   observation normalisation;
//! - [`es`]: Scalable Evolution Strategies: noise table, ranks, Adam, the
//!   strategy (ask/tell), parallel evaluation, checkpoints;
//! - [`hrl`]: the SHES hierarchy (controller, primitive, goal encodings,
//!   primitive reward) and its co-evolution;
//! - [`toy`]: small problems to test the optimiser on;
//! - [`train`]: the training loop, run folders, metrics, checkpoints,
//!   evaluation, learning curves;
//! - [`bench`]: throughput measurements;
//! - [`fsutil`]: atomic file writes;
//! - [`cli`]: the `shes` command.

pub mod bench;
pub mod cli;
pub mod env;
pub mod es;
pub mod fsutil;
pub mod hrl;
pub mod physics;
pub mod policy;
pub mod render;
pub mod robot;
pub mod scene;
pub mod sensors;

pub mod trace;
pub mod train;
