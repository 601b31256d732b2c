//! The fingerprint of the bits training depends on.
//!
//! A change of physics or arithmetic (a patched Rapier, a new forward pass,
//! another compiler's floating point) makes every older checkpoint a
//! different experiment, with no version bumped by hand. So each process
//! hashes a short fixed computation through the same code training runs:
//! a Gather episode of the built-in Ant under fixed torques (Rapier's
//! contacts, joints and walls, the range sensors, the object placement),
//! a small network's forward pass on its last observation, and a slice of
//! a noise table. It takes a few milliseconds, once per process.
//!
//! Runs record it (`RUN/provenance.toml`, every checkpoint, `shes eval
//! --json`), and resuming on other bits is refused unless asked for
//! (`train --accept-new-bits`).
//!
//! `SHES_BITS_FINGERPRINT` (16 hex digits), when set, stands in for the
//! computed value. It is a testing aid: it fakes a build with other bits
//! without building one.

use std::sync::OnceLock;

use anyhow::{Result, anyhow};

use crate::env::{Mode, Scenario};
use crate::hash::{Fingerprint, Fnv1a};
use crate::policy::{Init, Mlp};
use crate::sim::physics::PhysicsConfig;
use crate::sim::robot::RobotModel;
use crate::sim::scene::Scene;

/// The environment variable that stands in for the computed fingerprint.
pub const OVERRIDE_VAR: &str = "SHES_BITS_FINGERPRINT";

/// Env steps of the fixed episode: enough for the Ant to land, push on
/// the floor and reach joint limits.
const STEPS: usize = 40;

/// This process's bits fingerprint: [`OVERRIDE_VAR`] if set (an error if
/// it is not 16 hex digits), else [`compute`]'s, computed once.
pub fn current() -> Result<Fingerprint> {
    if let Some(v) = std::env::var_os(OVERRIDE_VAR) {
        let text = v.to_string_lossy();
        return text.parse().map_err(|e| {
            anyhow!("{OVERRIDE_VAR}: {e} (unset it to use the computed fingerprint)")
        });
    }
    static COMPUTED: OnceLock<Fingerprint> = OnceLock::new();
    Ok(*COMPUTED.get_or_init(compute))
}

/// The fingerprint of this build's bits (ignores [`OVERRIDE_VAR`]).
pub fn compute() -> Fingerprint {
    fingerprint_on(PhysicsConfig::default())
}

/// The fixed computation's hash, its episode on `physics`.
fn fingerprint_on(physics: PhysicsConfig) -> Fingerprint {
    let mut h = Fnv1a::new();
    let scene = Scene::load("gather").expect("the built-in gather scene parses");
    let model = RobotModel::ant().expect("the built-in Ant loads");
    let n = model.actuators.len();
    let world = Scenario {
        physics,
        ..Scenario::new(scene, model)
    };
    let mut env = world.env(Mode::Training);
    h.f32s(env.reset(3));
    let mut obs = Vec::new();
    for t in 0..STEPS {
        // Fixed torques that swing the joints to their limits and back.
        let controls: Vec<f64> = (0..n)
            .map(|k| if (t / 8 + k) % 3 == 0 { 1.0 } else { -0.6 })
            .collect();
        let step = env.step(&controls);
        h.f32s(step.obs).f64s(&[step.reward]);
        obs.clear();
        obs.extend_from_slice(step.obs);
    }
    // A small network on the last observation: the matrix-vector products
    // and tanh of every forward pass.
    let mlp = Mlp::new(obs.len(), &[32, 32], n, 30.0);
    let params = mlp.init(Init::Glorot, 1);
    let mut out = vec![0.0f32; n];
    mlp.forward(&params, &obs, &mut mlp.scratch(), &mut out);
    h.f32s(&out);
    // The noise table's normals (its generator, libm's log), built on a
    // pool of its own: the global one is not ours to start (an MPI rank
    // sizes it after this runs).
    let noise = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_or_else(
            |_| crate::es::NoiseTable::new(4096, 1),
            |pool| pool.install(|| crate::es::NoiseTable::new(4096, 1)),
        );
    h.f32s(noise.slice(0, noise.len()));
    Fingerprint(h.finish())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fingerprint_is_stable_and_moves_with_the_physics() {
        let a = compute();
        assert_eq!(a, compute());
        let other = fingerprint_on(PhysicsConfig {
            solver_iterations: 2,
            ..PhysicsConfig::default()
        });
        assert_ne!(other, a);
    }
}
