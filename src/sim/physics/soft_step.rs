//! The `"mujoco"` solver's physics step: Rapier's multibody gives the
//! kinematics, mass matrix, bias forces and Jacobians
//! (`Multibody::update_dynamics`, patch 0033), [`crate::sim::constraint`]
//! solves MuJoCo's constraint model on them, and the multibody integrates
//! (semi-implicit Euler, as MuJoCo's). Rapier's own pipeline (broad and
//! narrow phase, contact solver) does not run.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;

use super::{HingeHandles, PhysicsError, PhysicsWorld, StaticBox};
use crate::sim::constraint::{Dynamics, LinkState, SoftModel, SoftModelError, SoftSolver};
use crate::sim::robot::RobotModel;

/// The solver's model, its buffers and the link map.
pub(super) struct SoftStep {
    model: SoftModel,
    solver: SoftSolver,
    dynamics: Dynamics,
    /// Per model link, its id in the multibody.
    link_ids: Vec<usize>,
    accelerations: Vec<f64>,
}

/// Where the world's parts are, for one step.
pub(super) struct Parts<'a> {
    pub physics: &'a mut PhysicsWorld,
    pub multibody: MultibodyIndex,
    pub links: &'a [RigidBodyHandle],
    pub hinges: &'a [HingeHandles],
}

fn pose_f64(p: &Pose) -> Isometry3<f64> {
    let (t, r) = (p.translation, p.rotation);
    Isometry3::from_parts(
        Translation3::new(f64::from(t.x), f64::from(t.y), f64::from(t.z)),
        UnitQuaternion::new_unchecked(Quaternion::new(
            f64::from(r.w),
            f64::from(r.x),
            f64::from(r.y),
            f64::from(r.z),
        )),
    )
}

impl SoftStep {
    /// The model of `robot` among `walls`, its inverse weights read at the
    /// multibody's current pose (the start pose, hinges at 0, as MuJoCo
    /// reads them at `qpos0`).
    pub(super) fn new(
        mut parts: Parts,
        robot: &RobotModel,
        walls: &[StaticBox],
    ) -> Result<SoftStep, SoftModelError> {
        let link_ids: Vec<usize> = parts
            .links
            .iter()
            .map(|&l| {
                parts
                    .physics
                    .multibody_joints
                    .rigid_body_link(l)
                    .expect("every link is in the multibody")
                    .id
            })
            .collect();
        // The pipeline takes the mass properties at its first step, which
        // this solver never runs.
        let physics = &mut *parts.physics;
        for &l in parts.links {
            physics.bodies[l].recompute_mass_properties_from_colliders(&physics.colliders);
        }
        // The Jacobians' lever arms read the centres of mass just taken.
        let mb = physics
            .multibody_joints
            .get_multibody_mut(parts.multibody)
            .expect("the world's multibody");
        mb.forward_kinematics(&physics.bodies, false);
        mb.update_rigid_bodies(&mut physics.bodies, true);
        let mut dynamics = Dynamics::default();
        // At a zero timestep the augmented mass is M + armature.
        update(&mut dynamics, &mut parts, &link_ids, 0.0);
        let hinge_dofs: Vec<usize> = parts.hinges.iter().map(|h| h.dof).collect();
        let walls: Vec<_> = walls
            .iter()
            .map(|w| (Vector3::from(w.center), Vector3::from(w.half_extents)))
            .collect();
        let timestep = f64::from(parts.physics.integration_parameters.dt);
        let model = SoftModel::new(robot, &walls, timestep, &dynamics, &hinge_dofs)?;
        Ok(SoftStep {
            model,
            solver: SoftSolver::default(),
            dynamics,
            link_ids,
            accelerations: Vec::new(),
        })
    }

    /// One physics step (the controls' torques already on the links).
    pub(super) fn step(&mut self, mut parts: Parts, step: u64) -> Result<(), PhysicsError> {
        let h = parts.physics.integration_parameters.dt;
        update(&mut self.dynamics, &mut parts, &self.link_ids, h);
        let nv = self.dynamics.nv;
        self.accelerations.resize(nv, 0.0);
        self.solver
            .accelerations(&self.model, &self.dynamics, &mut self.accelerations)
            .map_err(|_| PhysicsError::NonFinite { step })?;
        let physics = &mut *parts.physics;
        let mb = physics
            .multibody_joints
            .get_multibody_mut(parts.multibody)
            .expect("the world's multibody");
        let mut v = mb.generalized_velocity_mut();
        for (i, a) in self.accelerations.iter().enumerate() {
            v[i] = (self.dynamics.velocity[i] + f64::from(h) * a) as f32;
        }
        mb.integrate(h);
        mb.forward_kinematics(&physics.bodies, false);
        mb.update_rigid_bodies(&mut physics.bodies, true);
        Ok(())
    }
}

/// The multibody's free dynamics at its current state, read into `out`:
/// `M` (less the `h·damping` Rapier adds), the smooth force, the links'
/// poses and Jacobians, the hinge angles.
fn update(out: &mut Dynamics, parts: &mut Parts, link_ids: &[usize], h: f32) {
    let physics = &mut *parts.physics;
    let gravity = physics.gravity;
    let mb = physics
        .multibody_joints
        .get_multibody_mut(parts.multibody)
        .expect("the world's multibody");
    mb.update_dynamics(h, gravity, &mut physics.bodies);
    let mb = &*mb;
    let nv = mb.ndofs();
    out.nv = nv;
    let m = mb.augmented_mass();
    let damping = mb.damping();
    out.mass.clear();
    out.mass
        .extend((0..nv * nv).map(|k| f64::from(m[(k / nv, k % nv)])));
    out.damping.clear();
    out.damping
        .extend(damping.iter().take(nv).map(|&d| f64::from(d)));
    for d in 0..nv {
        out.mass[d * nv + d] -= f64::from(h) * out.damping[d];
    }
    // f = (M + h·damping) a_free, the force Rapier's free accelerations solve.
    let a = mb.generalized_acceleration();
    out.force.clear();
    out.force.extend((0..nv).map(|r| {
        (0..nv)
            .map(|c| f64::from(m[(r, c)]) * f64::from(a[c]))
            .sum::<f64>()
    }));
    out.velocity.clear();
    out.velocity
        .extend(mb.generalized_velocity().iter().map(|&v| f64::from(v)));
    out.links.resize_with(parts.links.len(), LinkState::default);
    for ((state, &body), &id) in out.links.iter_mut().zip(parts.links).zip(link_ids) {
        let rb = &physics.bodies[body];
        state.pose = pose_f64(rb.position());
        let com = rb.mass_properties().world_com;
        state.com = Vector3::new(f64::from(com.x), f64::from(com.y), f64::from(com.z));
        let j = mb.body_jacobian(id).as_slice();
        state.jacobian.clear();
        state.jacobian.extend(j.iter().map(|&x| f64::from(x)));
    }
    out.hinge_angles.clear();
    out.hinge_angles.extend(
        parts
            .hinges
            .iter()
            .map(|hinge| f64::from(mb.link(hinge.link_id).expect("linked").joint().coords()[3])),
    );
}
