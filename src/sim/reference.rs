//! The physics' reference trajectory: the Ant dropped standing onto the
//! floor and driven by random controls for 200 env steps.
//!
//! `tests/physics.rs` pins its bits with a golden hash, and the bits
//! fingerprint (`train::bits`) hashes the same trajectory, so a change of
//! physics that moves the golden hash also moves every new run's
//! fingerprint. (A Gather episode under slowly flipping torques alone
//! missed one: a floor bounded by its plane in the broad phase, which,
//! before the solver's contact order was keyed by collider pair, reordered
//! contacts as feet left the floor and landed; `patches/README.md`, 0011.)

use rand::{RngExt, SeedableRng, rngs::Xoshiro256PlusPlus};

use crate::sim::physics::{Base, PhysicsConfig, PhysicsError, State, World};
use crate::sim::robot::RobotModel;

/// Env steps of the reference trajectory.
pub const STEPS: usize = 200;
/// Seed of its controls.
const SEED: u64 = 7;
/// Torso height it starts at (m): the feet just above the floor.
const START_HEIGHT: f64 = 0.55;

/// Random controls, uniform in each actuator's range, from a fixed seed:
/// what the physics bench and the reference trajectory drive the robot with.
pub fn random_controls(model: &RobotModel, steps: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    (0..steps)
        .map(|_| {
            model
                .actuators
                .iter()
                .map(|a| rng.random_range(a.ctrl_range[0]..a.ctrl_range[1]))
                .collect()
        })
        .collect()
}

/// The model's reference pose with the torso at height `z` and the Ant's
/// ankles bent to ±50°, inside their limits (as `tests/data/start_qpos.txt`);
/// hinges with other names stay at the reference.
pub fn standing(model: &RobotModel, z: f64) -> Vec<f64> {
    let mut q = model.reference_qpos();
    q[2] = z;
    for (name, angle) in [
        ("ankle_1", 0.8726646),
        ("ankle_2", -0.8726646),
        ("ankle_3", -0.8726646),
        ("ankle_4", 0.8726646),
    ] {
        if let Some(i) = model.hinge_index(name) {
            q[7 + i] = angle;
        }
    }
    q
}

/// The state after `steps` env steps of the reference trajectory on
/// `config`.
pub fn trajectory(
    model: &RobotModel,
    config: &PhysicsConfig,
    steps: usize,
) -> Result<State, PhysicsError> {
    let mut world = World::new(model, config, Base::Free);
    world.set_state(&standing(model, START_HEIGHT), &vec![0.0; model.nv()])?;
    for c in random_controls(model, steps, SEED) {
        world.step(&c)?;
    }
    Ok(world.state())
}
