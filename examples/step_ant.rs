//! The Ant world on its own: build it from the built-in robot files, step it
//! under sinusoidal torques for five seconds, and read its state in MuJoCo's
//! layout (`qpos` = torso position, quaternion, 8 hinge angles; `qvel` =
//! 6 torso velocities, 8 hinge rates).
//!
//!     cargo run --release --example step_ant

use shes::sim::physics::{Base, PhysicsConfig, World};
use shes::sim::robot::RobotModel;

fn main() -> anyhow::Result<()> {
    // Another robot: RobotFiles { urdf, params }.model() from your files.
    let robot = RobotModel::ant()?;
    let physics = PhysicsConfig::default();
    // One step: `frame_skip` (5) physics steps of `timestep` (0.02 s).
    let dt = physics.timestep * physics.frame_skip as f64;
    let mut world = World::new(&robot, &physics, Base::Free);
    let (mut qpos, mut qvel) = (vec![0.0; world.nq()], vec![0.0; world.nv()]);
    let mut controls = vec![0.0; world.num_controls()];
    for step in 0..50 {
        let t = step as f64 * dt;
        for (j, c) in controls.iter_mut().enumerate() {
            *c = 30.0 * (2.0 * t + j as f64).sin();
        }
        // An error (the physics blew up) names what went wrong.
        world.step(&controls)?;
        if step % 10 == 9 {
            world.write_qpos(&mut qpos);
            world.write_qvel(&mut qvel);
            let ((x, y, z), yaw) = ((qpos[0], qpos[1], qpos[2]), world.root_pose_2d().1);
            println!(
                "t = {:.2} s: torso at ({x:.3}, {y:.3}, {z:.3}) m, yaw {yaw:.3} rad, hip 1 {:.3} rad, speed {:.3} m/s",
                t + dt,
                qpos[7],
                qvel[0].hypot(qvel[1]),
            );
        }
    }
    println!(
        "{} physics steps; state hash {:016x}",
        world.physics_steps(),
        world.state().bits_hash()
    );
    Ok(())
}
