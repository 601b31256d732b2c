//! `shes`: Scalable Hierarchical Evolution Strategies in pure Rust.
//!
//! The layers, each a module, data flowing one way:
//! - [`robot`]: the robot description (URDF + parameters file) as plain data;
//! - [`physics`]: that robot on Rapier, stepped and read out in MuJoCo's
//!   `qpos`/`qvel` conventions;
//! - [`trace`]: open-loop control files in, state traces out (the validation
//!   path against MuJoCo);
//! - [`bench`]: throughput measurements;
//! - [`cli`]: the `shes` command.

pub mod bench;
pub mod cli;
pub mod physics;
pub mod robot;
pub mod trace;
