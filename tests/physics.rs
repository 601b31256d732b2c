//! Behaviour of the Rapier world that needs no reference simulator: free
//! fall against the closed form, determinism, and bad input.

use shes::sim::physics::{Base, PhysicsConfig, PhysicsError, Solver, World};
use shes::sim::reference::{self, random_controls, standing};
use shes::sim::robot::RobotModel;

fn ant() -> RobotModel {
    RobotModel::ant().expect("built-in ant")
}

#[test]
fn free_fall_follows_the_closed_form() {
    let model = ant();
    let config = PhysicsConfig::default();
    let mut world = World::new(&model, &config, Base::Free);
    let z0 = 5.0;
    world
        .set_state(&standing(&model, z0), &vec![0.0; model.nv()])
        .unwrap();
    let (g, dt) = (-config.gravity, config.timestep);
    // 8 env steps = 0.8 s = 40 physics steps: the feet stay well above the floor.
    for k in 1..=8 {
        world.step(&[0.0; 8]).unwrap();
        let s = world.state();
        let n = (k * config.frame_skip) as f64;
        let t = n * dt;
        // Semi-implicit Euler: v_n = -g n dt, z_n = z0 - g dt^2 n (n + 1) / 2.
        let z_discrete = z0 - g * dt * dt * n * (n + 1.0) / 2.0;
        let z_exact = z0 - g * t * t / 2.0;
        assert!(
            (s.qpos[2] - z_discrete).abs() < 2e-4,
            "t {t}: z {} vs {z_discrete}",
            s.qpos[2]
        );
        assert!(
            (s.qvel[2] + g * t).abs() < 2e-4,
            "t {t}: vz {} vs {}",
            s.qvel[2],
            -g * t
        );
        // ... which is the closed form up to the method's O(dt) lag, g dt t / 2.
        assert!((s.qpos[2] - z_exact).abs() <= g * dt * t / 2.0 + 2e-4);
        // Nothing else moves.
        assert!(s.qpos[0].abs() < 1e-6 && s.qpos[1].abs() < 1e-6);
        assert!((s.qpos[3] - 1.0).abs() < 1e-6);
        for j in 7..15 {
            assert!(
                (s.qpos[j] - standing(&model, z0)[j]).abs() < 1e-4,
                "joint {j} moved in free fall"
            );
        }
    }
}

/// Rapier's solver, whose bits every run from before the mujoco one has
/// (`tests/soft_constraints.rs` pins the mujoco solver's).
fn rapier() -> PhysicsConfig {
    PhysicsConfig {
        solver: Solver::Rapier,
        ..PhysicsConfig::default()
    }
}

fn run_random(model: &RobotModel, steps: usize) -> (u64, Vec<f64>) {
    let s = reference::trajectory(model, &rapier(), steps).unwrap();
    (s.bits_hash(), s.qpos)
}

#[test]
fn same_inputs_give_bit_identical_states() {
    let model = ant();
    let (a, qa) = run_random(&model, 200);
    let (b, _) = run_random(&model, 200);
    assert_eq!(a, b, "two runs in one process differ");
    // The ant moved: the hash is of a real trajectory.
    assert!(
        qa[0].abs() + qa[1].abs() > 0.05,
        "random controls should move the torso: {qa:?}"
    );
}

/// Pins the exact bits of the reference trajectory (200 random-control
/// steps), so a change of platform, dependency or code path that alters the
/// physics shows here. The bits fingerprint hashes the same trajectory.
/// Regenerate only for an intended physics change (the failure prints the
/// new value), and say so in the commit.
#[test]
fn trajectory_matches_golden_hash() {
    let (hash, _) = run_random(&ant(), reference::STEPS);
    assert_eq!(
        hash, GOLDEN_RANDOM_200,
        "physics bits changed: new hash {hash:#018x}"
    );
}

const GOLDEN_RANDOM_200: u64 = 0xff33_2056_b3e7_d776;

#[test]
fn robot_stays_on_the_floor_under_random_controls() {
    // One random-control run's deepest point is a chaotic draw, so the test
    // looks at ten: the worst and the median lowest robot point.
    let model = ant();
    let mut lowest: Vec<f64> = (1..=10)
        .map(|seed| {
            let mut world = World::new(&model, &PhysicsConfig::default(), Base::Free);
            world
                .set_state(&standing(&model, 0.55), &vec![0.0; model.nv()])
                .unwrap();
            let mut lowest = f64::INFINITY;
            for c in random_controls(&model, 500, seed) {
                world.step(&c).unwrap();
                lowest = lowest.min(world.lowest_point());
            }
            lowest
        })
        .collect();
    lowest.sort_by(f64::total_cmp);
    let (worst, median) = (lowest[0], (lowest[4] + lowest[5]) / 2.0);
    println!(
        "random controls, 10 runs of 500 steps: lowest robot point worst {worst:.4} m, median {median:.4} m"
    );
    // Soft contacts sink under load, as MuJoCo's do: over 20 runs of this kind
    // (500 steps of uniform random torques, tools/mujoco_penetration.py)
    // MuJoCo's lowest geom point reached -0.063 m at worst, -0.038 m in the
    // median. Through the floor would be far lower.
    assert!(worst > -0.08, "worst penetration {worst}");
    assert!(median > -0.05, "median penetration {median}");
}

#[test]
fn fixed_base_keeps_the_root_welded() {
    let model = ant();
    let mut world = World::new(&model, &PhysicsConfig::default(), Base::Fixed);
    let q0 = standing(&model, 1.5);
    world.set_state(&q0, &vec![0.0; model.nv()]).unwrap();
    for c in random_controls(&model, 50, 5) {
        world.step(&c).unwrap();
    }
    let s = world.state();
    assert_eq!(&s.qpos[..7], &[0.0, 0.0, 1.5, 1.0, 0.0, 0.0, 0.0][..]);
    assert_eq!(&s.qvel[..6], &[0.0; 6][..]);
    assert!(
        s.qpos[7..]
            .iter()
            .zip(&q0[7..])
            .any(|(a, b)| (a - b).abs() > 0.05),
        "the legs should move"
    );
}

#[test]
fn joint_limits_hold_under_full_torque() {
    let model = ant();
    let mut world = World::new(&model, &PhysicsConfig::default(), Base::Fixed);
    world
        .set_state(&standing(&model, 1.5), &vec![0.0; model.nv()])
        .unwrap();
    for sign in [1.0, -1.0] {
        for _ in 0..20 {
            world.step(&[30.0 * sign; 8]).unwrap();
        }
        let s = world.state();
        for (i, h) in model.hinges.iter().enumerate() {
            let q = s.qpos[7 + i];
            // Hard limits: a small overshoot under 30 N m, no more.
            assert!(
                q > h.lower - 0.05 && q < h.upper + 0.05,
                "{} at {q} outside {}..{}",
                h.name,
                h.lower,
                h.upper
            );
        }
    }
}

#[test]
fn controls_are_clamped_to_their_range() {
    let model = ant();
    let run = |value: f64| {
        let mut world = World::new(&model, &PhysicsConfig::default(), Base::Fixed);
        world
            .set_state(&standing(&model, 1.5), &vec![0.0; model.nv()])
            .unwrap();
        world.step(&[value; 8]).unwrap();
        world.state().bits_hash()
    };
    assert_eq!(run(30.0), run(1.0e6));
    assert_ne!(run(30.0), run(29.0));
}

#[test]
fn bad_lengths_are_errors_not_panics() {
    let model = ant();
    let mut world = World::new(&model, &PhysicsConfig::default(), Base::Free);
    assert_eq!(
        world.step(&[0.0; 7]),
        Err(PhysicsError::BadLength {
            expected: 8,
            got: 7
        })
    );
    assert!(world.set_state(&[0.0; 14], &[0.0; 14]).is_err());
    assert!(
        world
            .set_state(&model.reference_qpos(), &[0.0; 13])
            .is_err()
    );
}

#[test]
fn a_blow_up_is_reported() {
    let model = ant();
    let mut world = World::new(&model, &PhysicsConfig::default(), Base::Free);
    let mut qvel = vec![0.0; model.nv()];
    qvel[0] = 1.0e5; // far beyond any physical speed
    world.set_state(&model.reference_qpos(), &qvel).unwrap();
    assert!(matches!(
        world.step(&[0.0; 8]),
        Err(PhysicsError::Diverged { .. }) | Err(PhysicsError::NonFinite { .. })
    ));
}

/// The patched Rapier's fixed-size Cholesky solve (patch 0007, every
/// contact row's M⁻¹Jᵀ) gives nalgebra's bits, at every size it takes and
/// past it.
#[test]
fn the_small_cholesky_solve_has_nalgebras_bits() {
    use rapier3d::dynamics::AugmentedMassFactorization;
    use rapier3d::na::{Cholesky, DMatrix, DVector};
    let mut x = 12_345u32;
    let mut next = move || {
        x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        (x >> 8) as f32 / (1u32 << 24) as f32 - 0.5
    };
    for n in 1..=28 {
        for _ in 0..25 {
            let a = DMatrix::<f32>::from_fn(n, n, |_, _| next());
            let m = &a * a.transpose() + DMatrix::identity(n, n) * 0.1;
            let chol = Cholesky::new(m).expect("positive definite");
            let rhs = DVector::<f32>::from_fn(n, |_, _| next() * 40.0);
            let mut want = rhs.clone();
            chol.solve_mut(&mut want);
            let factor = AugmentedMassFactorization::Cholesky(chol);
            let mut got = rhs.clone();
            assert!(factor.solve_mut(&mut got));
            let bits = |v: &DVector<f32>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&got), bits(&want), "n = {n}");
        }
    }
}
