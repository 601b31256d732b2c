//! The simulator: what the envs are made of, with no notion of learning.
//!
//! - [`robot`]: the robot description (URDF + parameters file) as plain data;
//! - [`physics`]: that robot on Rapier, stepped and read out in MuJoCo's
//!   `qpos`/`qvel` conventions, by one of two solvers: MuJoCo's soft
//!   constraints and Euler step ([`constraint`], the default) or Rapier's
//!   own (its floor contacts on their own path, [`floor_contacts`]);
//! - [`scene`]: the Ant Maze, Ant Gather and Flagrun layouts, as data;
//! - [`sensors`]: the Gather food and poison range sensors;
//! - [`randomize`]: domain randomisation, each training episode's physics
//!   drawn around the nominal one;
//! - [`reference`]: the reference trajectory that golden tests and the bits
//!   fingerprint hash.

pub mod constraint;
pub mod floor_contacts;
pub mod physics;
pub mod randomize;
pub mod reference;
pub mod robot;
pub mod scene;
pub mod sensors;
