//! The `"mujoco"` solver against MuJoCo 4.0.1 Euler itself, one env step at
//! a time, from the states of MuJoCo rollouts (`tests/data/one_step.mujoco_euler.csv`,
//! written by `tools/mujoco_one_step.py`: feet on the floor, hinges past
//! their limits, the torso on its side and upside down), and its bits.

use shes::sim::physics::{Base, PhysicsConfig, Solver, World};
use shes::sim::reference;
use shes::sim::robot::RobotModel;

fn ant() -> RobotModel {
    RobotModel::ant().expect("built-in ant")
}

fn on(solver: Solver) -> PhysicsConfig {
    PhysicsConfig {
        solver,
        ..PhysicsConfig::default()
    }
}

/// Each row: qpos, qvel, controls, MuJoCo's next qpos and qvel.
fn one_step_rows() -> Vec<Vec<f64>> {
    let text = include_str!("data/one_step.mujoco_euler.csv");
    text.lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect()
}

/// The largest next-state differences from MuJoCo's (qpos, qvel) over the
/// rows, and how many rows the solver's step failed on.
fn worst_gap(model: &RobotModel, solver: Solver) -> (f64, f64) {
    let (nq, nv, nu) = (model.nq(), model.nv(), model.actuators.len());
    let mut worst = (0.0f64, 0.0f64);
    for row in one_step_rows() {
        let (qpos, rest) = row.split_at(nq);
        let (qvel, rest) = rest.split_at(nv);
        let (ctrl, rest) = rest.split_at(nu);
        let (next_qpos, next_qvel) = rest.split_at(nq);
        let mut world = World::new(model, &on(solver), Base::Free);
        world.set_state(qpos, qvel).unwrap();
        world.step(ctrl).unwrap();
        let s = world.state();
        for (a, b) in s.qpos.iter().zip(next_qpos) {
            worst.0 = worst.0.max((a - b).abs());
        }
        for (a, b) in s.qvel.iter().zip(next_qvel) {
            worst.1 = worst.1.max((a - b).abs());
        }
    }
    worst
}

#[test]
fn the_mujoco_solver_steps_as_mujoco_euler() {
    let model = ant();
    assert_eq!(one_step_rows().len(), 240);
    let (qpos, qvel) = worst_gap(&model, Solver::Mujoco);
    eprintln!("mujoco solver: worst qpos {qpos:.2e} qvel {qvel:.2e}");
    // f32 poses and Jacobians: about 1e-6 of velocities of a few m/s.
    assert!(
        qpos < 1e-5 && qvel < 1e-4,
        "qpos {qpos:.2e}, qvel {qvel:.2e}"
    );
    // The data tells the two models apart: Rapier's misses by far more.
    let (rapier_qpos, rapier_qvel) = worst_gap(&model, Solver::Rapier);
    eprintln!("rapier solver: worst qpos {rapier_qpos:.2e} qvel {rapier_qvel:.2e}");
    assert!(rapier_qvel > 0.1, "rapier's qvel gap {rapier_qvel:.2e}");
}

/// Pins the exact bits of the reference trajectory on the mujoco solver
/// (its bits fingerprint hashes the same). Regenerate only for an intended
/// change of its physics (the failure prints the new value), and say so.
#[test]
fn the_mujoco_solvers_trajectory_matches_its_golden_hash() {
    let model = ant();
    let run = || reference::trajectory(&model, &on(Solver::Mujoco), reference::STEPS).unwrap();
    let (a, b) = (run(), run());
    assert_eq!(
        a.bits_hash(),
        b.bits_hash(),
        "two runs in one process differ"
    );
    assert!(a.qpos[0].abs() + a.qpos[1].abs() > 0.05, "{:?}", a.qpos);
    assert_eq!(
        a.bits_hash(),
        GOLDEN_MUJOCO_200,
        "mujoco solver bits changed: new hash {:#018x}",
        a.bits_hash()
    );
}

const GOLDEN_MUJOCO_200: u64 = 0x0f3c_9d99_3d68_b0a4;

#[test]
fn a_box_shaped_link_is_an_error_naming_it() {
    let urdf = include_str!("../robots/ant.urdf").replacen(
        "<sphere radius=\"0.25\"/>",
        "<box size=\"0.5 0.5 0.5\"/>",
        1,
    );
    let params = include_str!("../robots/ant.toml");
    let model = RobotModel::from_strs(&urdf, "boxy.urdf", params, "ant.toml").unwrap();
    let mut world = World::new(&model, &on(Solver::Mujoco), Base::Free);
    let err = world.step(&[0.0; 8]).unwrap_err().to_string();
    assert!(err.contains("torso") && err.contains("box"), "{err}");
}
