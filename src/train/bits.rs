//! The fingerprint of the bits training depends on.
//!
//! A change of physics or arithmetic (a patched Rapier, a new forward pass,
//! another compiler's floating point) makes every older checkpoint a
//! different experiment, with no version bumped by hand. So each process
//! hashes a short fixed computation through the same code training runs:
//! the physics' reference trajectory ([`crate::sim::reference`], whose bits
//! `tests/physics.rs` pins with a golden hash), a Gather episode of the
//! built-in Ant under fixed torques (Rapier's floor contacts, joints and
//! limits, the range sensors, the object placement),
//! the contact manifolds of capsules and a ball against a wall block and
//! the floor at fixed poses (the narrow phase the episode does not reach),
//! a small network's forward pass on its last observation, and a slice of
//! a noise table. It takes about 17 ms here (most of it the reference
//! trajectory's 1,000 physics steps), once per process.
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
use crate::sim::physics::{PhysicsConfig, Solver};
use crate::sim::reference;
use crate::sim::robot::RobotModel;

/// The environment variable that stands in for the computed fingerprint.
pub const OVERRIDE_VAR: &str = "SHES_BITS_FINGERPRINT";

/// Env steps of the fixed episode (4 s of simulated time).
const STEPS: usize = 40;

/// This process's bits fingerprint for `solver`'s physics: [`OVERRIDE_VAR`]
/// if set (an error if it is not 16 hex digits), else [`compute`]'s,
/// computed once.
pub fn current(solver: Solver) -> Result<Fingerprint> {
    if let Some(v) = std::env::var_os(OVERRIDE_VAR) {
        let text = v.to_string_lossy();
        let fake: Fingerprint = text.parse().map_err(|e| {
            anyhow!("{OVERRIDE_VAR}: {e} (unset it to use the computed fingerprint)")
        })?;
        // Noted once a process, so that a fake value left exported does
        // not decide refusals unseen.
        static NOTED: std::sync::Once = std::sync::Once::new();
        NOTED.call_once(|| {
            eprintln!("note: {OVERRIDE_VAR}={text} stands in for this build's bits fingerprint")
        });
        return Ok(fake);
    }
    static COMPUTED: [OnceLock<Fingerprint>; 2] = [OnceLock::new(), OnceLock::new()];
    let slot = match solver {
        Solver::Rapier => &COMPUTED[0],
        Solver::Mujoco => &COMPUTED[1],
    };
    Ok(*slot.get_or_init(|| compute(solver)))
}

/// What ranks of one MPI job agree on: both solvers' fingerprints, hashed.
pub fn both() -> Result<Fingerprint> {
    let mut h = Fnv1a::new();
    for solver in [Solver::Rapier, Solver::Mujoco] {
        h.bytes(&current(solver)?.0.to_le_bytes());
    }
    Ok(Fingerprint(h.finish()))
}

/// The fingerprint of this build's bits for `solver`'s physics (ignores
/// [`OVERRIDE_VAR`]): the fixed computation on the default physics with
/// that solver; the `"mujoco"` one also hashes its contacts against a wall
/// block and the floor at fixed poses. Each solver has its own, so that
/// runs on one keep their fingerprint when the other changes.
pub fn compute(solver: Solver) -> Fingerprint {
    let physics = PhysicsConfig {
        solver,
        ..PhysicsConfig::default()
    };
    match solver {
        Solver::Rapier => fingerprint_on(physics),
        Solver::Mujoco => {
            let mut h = Fnv1a::new();
            h.bytes(&fingerprint_on(physics).0.to_le_bytes());
            hash_soft_contacts(&mut h);
            Fingerprint(h.finish())
        }
    }
}

/// The fixed computation's hash, its episode on `physics`.
fn fingerprint_on(physics: PhysicsConfig) -> Fingerprint {
    let mut h = Fnv1a::new();
    let model = RobotModel::ant().expect("the built-in Ant loads");
    let state = reference::trajectory(&model, &physics, reference::STEPS)
        .expect("the reference trajectory steps");
    h.f64s(&state.qpos).f64s(&state.qvel);
    let scene = crate::env::scenes::load("gather").expect("the built-in gather scene parses");
    let n = model.actuators.len();
    let world = Scenario {
        physics,
        ..Scenario::new(scene, model)
    };
    let mut env = world.env(Mode::Training);
    h.f32s(env.reset(3));
    let mut obs = Vec::new();
    for t in 0..STEPS {
        // Fixed torques, each joint's flipping every 8 steps.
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
    mlp.forward(&mlp.pack(&params), &obs, &mut mlp.scratch(), &mut out);
    h.f32s(&out);
    hash_manifolds(&mut h);
    // The noise table's normals (its generator, libm's log), on this
    // thread: rayon's global pool is not ours to start (an MPI rank sizes
    // it after this runs).
    let noise = crate::es::NoiseTable::new_on_this_thread(4096, 1);
    h.f32s(noise.slice(0, noise.len()));
    Fingerprint(h.finish())
}

/// Hashes the contact manifolds of the robot's shapes against a wall
/// block and the floor at fixed poses, through the dispatcher a `World`
/// uses; returns how many contact points they hold.
fn hash_manifolds(h: &mut Fnv1a) -> usize {
    use rapier3d::parry::math::{Pose, Rotation, Vector};
    use rapier3d::parry::query::{ContactManifold, PersistentQueryDispatcher};
    use rapier3d::parry::shape::{Ball, Capsule, Cuboid, HalfSpace, Shape};
    let dispatcher = crate::sim::floor_contacts::FloorFirst::dispatcher();
    let capsule = Capsule::new(
        Vector::new(0.0, 0.0, 0.0),
        Vector::new(0.28, 0.0, 0.0),
        0.08,
    );
    let ball = Ball::new(0.25);
    let wall = Cuboid::new(Vector::new(0.5, 2.0, 0.5));
    let floor = HalfSpace::new(Vector::Z);
    let shapes: [&dyn Shape; 2] = [&capsule, &ball];
    let obstacles: [&dyn Shape; 2] = [&wall, &floor];
    let mut points = 0;
    for (k, shape) in shapes.iter().enumerate() {
        for obstacle in obstacles {
            for t in 0..4 {
                let a = 0.3 * t as f32 + k as f32;
                let pose = Pose::from_parts(
                    Vector::new(0.55 + 0.02 * t as f32, 0.1 * a, 0.05 * a),
                    Rotation::from_scaled_axis(Vector::new(0.2 * a, -0.3, 0.7 * a)),
                );
                let mut manifolds: Vec<ContactManifold<(), ()>> = Vec::new();
                let _ = dispatcher.contact_manifolds(
                    &pose,
                    obstacle,
                    *shape,
                    0.02,
                    &mut manifolds,
                    &mut None,
                );
                for m in &manifolds {
                    points += m.points.len();
                    h.f32s(&m.local_n1.to_array()).f32s(&m.local_n2.to_array());
                    for p in &m.points {
                        h.f32s(&p.local_p1.to_array())
                            .f32s(&p.local_p2.to_array())
                            .f32s(&[p.dist]);
                    }
                }
            }
        }
    }
    points
}

/// Hashes the `"mujoco"` solver's contacts of a capsule and a sphere
/// against a wall block and the floor at fixed poses; returns how many.
fn hash_soft_contacts(h: &mut Fnv1a) -> usize {
    use crate::sim::constraint::contacts;
    use nalgebra::Vector3;
    let wall = contacts::AaBox {
        center: Vector3::new(1.0, 0.0, 0.5),
        half: Vector3::new(0.5, 2.0, 0.5),
    };
    let mut found = Vec::new();
    for t in 0..6 {
        let a = 0.3 * t as f64;
        let center = Vector3::new(0.45 + 0.02 * t as f64, 0.1 * a, 0.02 + 0.05 * a);
        let axis = Vector3::new(libm::cos(a), 0.3, libm::sin(a) - 0.5).normalize();
        contacts::capsule_box(center, axis, 0.14, 0.08, &wall, 0.02, &mut found);
        contacts::sphere_box(center, 0.25, &wall, 0.02, &mut found);
        contacts::floor_capsule(center, axis, 0.14, 0.08, 0.02, &mut found);
        contacts::floor_sphere(center, 0.25, 0.02, &mut found);
    }
    for c in &found {
        h.f64s(&[c.dist]).f64s(c.pos.as_slice());
        for v in &c.frame {
            h.f64s(v.as_slice());
        }
    }
    found.len()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fingerprint_is_stable_and_moves_with_the_physics() {
        let a = compute(Solver::Rapier);
        assert_eq!(a, compute(Solver::Rapier));
        assert_ne!(compute(Solver::Mujoco), a);
        let other = fingerprint_on(PhysicsConfig {
            solver: Solver::Rapier,
            solver_iterations: 2,
            ..PhysicsConfig::default()
        });
        assert_ne!(other, a);
        // The fixed poses do touch: the manifolds hash contact points.
        assert!(hash_manifolds(&mut Fnv1a::new()) >= 8);
        assert!(hash_soft_contacts(&mut Fnv1a::new()) >= 8);
    }
}
