//! The robot on Rapier: a reduced-coordinate multibody over a floor, stepped
//! in MuJoCo's conventions.
//!
//! Two solvers ([`Solver`]): `mujoco`, the default, solves the contacts and
//! limits with MuJoCo's soft-constraint model ([`crate::sim::constraint`],
//! stepped in `soft_step.rs`: Rapier's multibody for the dynamics, none of
//! its pipeline); `rapier` runs Rapier's pipeline and contact solver, with
//! the softness and friction creep below. The notes on the multibody hold
//! for both; those on contacts are the `rapier` solver's.
//!
//! [`World`] is built from a [`RobotModel`] and a [`PhysicsConfig`]; one call
//! to [`World::step`] applies the controls and advances `frame_skip` physics
//! steps of `timestep` seconds (0.1 s for the reference Ant). The state reads
//! out exactly as MuJoCo's `qpos`/`qvel` for a free-floating robot:
//!
//! | qpos    | meaning                                              |
//! |---------|------------------------------------------------------|
//! | 0..3    | root position x, y, z in the world frame (m)         |
//! | 3..7    | root orientation quaternion w, x, y, z               |
//! | 7..     | hinge angles (rad), hinge order of [`RobotModel`]    |
//!
//! | qvel    | meaning                                              |
//! |---------|------------------------------------------------------|
//! | 0..3    | root linear velocity in the world frame (m/s)        |
//! | 3..6    | root angular velocity in the root's own frame (rad/s)|
//! | 6..     | hinge rates (rad/s), hinge order                     |
//!
//! (The root's linear velocity is that of its centre of mass, which for the
//! Ant is the torso's origin, as MuJoCo's free joint reports.)
//!
//! For the Ant the hinge order is hip_1, ankle_1, hip_2, ankle_2, hip_3,
//! ankle_3, hip_4, ankle_4 (qpos 7..15, qvel 6..14); the controls are in the
//! actuator order of `robots/ant.toml`: hip_4, ankle_4, hip_1, ankle_1, hip_2,
//! ankle_2, hip_3, ankle_3, each clamped to its control range, torque = gear ×
//! control.
//!
//! Why it is built this way:
//! - Multibody (reduced-coordinate) joints carry MuJoCo's per-DoF armature and
//!   damping one to one; impulse joints could not hold the Ant's light links
//!   under armature-sized torques.
//! - A motor torque is applied as equal and opposite torques on the hinge's
//!   child and parent about its current world axis, re-applied every physics
//!   step: exactly the generalised force of MuJoCo's motor.
//! - Velocities come from the multibody's generalised velocity, not the rigid
//!   bodies (those lag one physics step).
//! - No sleeping, no CCD: the robot is always moving and slow next to its size.
//! - The robot never collides with itself, only with the scene.
//! - Coriolis, centrifugal and gyroscopic forces are taken explicitly, as
//!   MuJoCo's Euler integrator takes them ([`PhysicsConfig::explicit_coriolis`],
//!   an option of the patched Rapier in `vendor/rapier3d`): the fixed-base
//!   validation then follows MuJoCo Euler to 1.6e-7 rad, and each physics step
//!   builds and factorizes one mass matrix instead of two.
//!
//! Determinism: the same model, config and inputs give bit-identical states
//! in any process; Rapier's `enhanced-determinism` feature makes its maths
//! portable across machines.

use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

mod build;
mod soft_step;

use crate::field_error::FieldError;
use crate::sim::robot::RobotModel;

/// Collision group of the robot's colliders: they meet only the scene.
const ROBOT_GROUP: Group = Group::GROUP_1;
/// Collision group of the scene (floor, walls).
const SCENE_GROUP: Group = Group::GROUP_2;

/// Which model solves the robot's contacts and joint limits.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Solver {
    /// Rapier's own: rigid contacts with a softness, projected Gauss-Seidel
    /// over `solver_iterations` substeps, and the friction creep emulation.
    /// Closer to the continuous-time dynamics at 0.02 s than MuJoCo's Euler;
    /// every run from before the `"mujoco"` solver is on it.
    Rapier,
    /// MuJoCo's soft constraints and Euler step ([`crate::sim::constraint`]):
    /// the dynamics of the paper's task, MuJoCo at 0.02 s. The Rapier-only
    /// keys (`solver_iterations`, `contact_*`, `friction_creep`,
    /// `explicit_coriolis`: always explicit here) are unused.
    #[default]
    Mujoco,
}

impl Solver {
    /// The name a config file gives.
    pub fn name(self) -> &'static str {
        match self {
            Solver::Rapier => "rapier",
            Solver::Mujoco => "mujoco",
        }
    }
}

/// How the world is stepped. Configuration only; the state lives in [`World`].
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsConfig {
    /// The contact and limit model.
    pub solver: Solver,
    /// Physics step (s).
    pub timestep: f64,
    /// Physics steps per env step.
    pub frame_skip: usize,
    /// Gravity along z (m/s²).
    pub gravity: f64,
    /// Rapier solver iterations per physics step (its substeps): cost is
    /// linear in this.
    pub solver_iterations: usize,
    /// Contact constraint stiffness (Hz) and damping ratio: Rapier's contact
    /// softness, standing in for MuJoCo's soft contacts. The defaults are
    /// MuJoCo's solref (0.02 s, 1) with solimp's dmax 0.8: natural frequency
    /// 1 / (2π · 0.8 · 0.02 s) ≈ 10 Hz, damping ratio 1.
    pub contact_frequency: f64,
    pub contact_damping_ratio: f64,
    /// Friction creep (m/s of slip per N of friction force): MuJoCo's soft
    /// friction cone lets a loaded contact slide slowly, at a speed about
    /// proportional to its friction force; Rapier's friction is exact
    /// (stick or slide). 0 turns the emulation off. The default 0.035 is
    /// measured, under the solver's collider-pair contact order (patch
    /// 0010): `tools/calibrate_creep.py` (seeds 201-212, against MuJoCo
    /// Euler) keeps the worst settling gap at or under 0.0044 m over
    /// 0.0345-0.0355 (0.0033 m at 0.035; 0.03 gives 0.0144 m).
    pub friction_creep: f64,
    /// Take the Coriolis, centrifugal and gyroscopic forces explicitly, at
    /// each physics step's start velocities, as MuJoCo's Euler integrator
    /// does (damping and armature stay implicit). `false` gives Rapier's
    /// own semi-implicit linearisation, which builds and factorizes a second
    /// mass matrix every step (see the patched `Multibody::set_explicit_coriolis`).
    pub explicit_coriolis: bool,
    /// A speed (m/s) above which any generalised velocity counts as a physics
    /// blow-up.
    pub divergence_speed: f64,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        PhysicsConfig {
            solver: Solver::default(),
            timestep: 0.02,
            frame_skip: 5,
            gravity: -9.81,
            solver_iterations: 1,
            contact_frequency: 10.0,
            contact_damping_ratio: 1.0,
            friction_creep: 0.035,
            explicit_coriolis: true,
            divergence_speed: 1.0e3,
        }
    }
}

impl PhysicsConfig {
    /// Checks every field; the error names the field.
    pub fn validate(&self) -> Result<(), FieldError> {
        let bad = |field: &'static str, message: &str| {
            Err(FieldError {
                field,
                message: message.to_string(),
            })
        };
        let positive = [
            ("timestep", self.timestep),
            ("contact_frequency", self.contact_frequency),
            ("contact_damping_ratio", self.contact_damping_ratio),
            ("divergence_speed", self.divergence_speed),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, "must be a finite number > 0");
            }
        }
        if !(self.friction_creep.is_finite() && self.friction_creep >= 0.0) {
            return bad("friction_creep", "must be a finite number >= 0");
        }
        if !self.gravity.is_finite() {
            return bad("gravity", "must be finite");
        }
        if self.frame_skip == 0 {
            return bad("frame_skip", "must be at least 1");
        }
        if self.solver_iterations == 0 {
            return bad("solver_iterations", "must be at least 1");
        }
        Ok(())
    }
}

/// An axis-aligned fixed box in the world (a wall block), in metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StaticBox {
    pub center: [f64; 3],
    pub half_extents: [f64; 3],
}

/// A link's pose in the world, as Rapier holds it (f32): position (m) and
/// rotation as a unit quaternion (x, y, z, w). What a 3D replay draws.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LinkPose {
    pub position: [f32; 3],
    pub rotation: [f32; 4],
}

/// Whether the root moves freely (the normal case) or is welded in place.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Base {
    Free,
    /// The root is welded at its start pose (the last [`World::set_state`]):
    /// with the root high enough, a contact-free test of the legs.
    Fixed,
}

/// Why a step failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PhysicsError {
    #[error("physics produced a non-finite state at physics step {step}")]
    NonFinite { step: u64 },
    #[error("physics blew up at physics step {step}: a velocity reached {speed:.3e}")]
    Diverged { step: u64, speed: f64 },
    #[error("expected {expected} values, got {got}")]
    BadLength { expected: usize, got: usize },
    #[error(transparent)]
    Unsupported(#[from] crate::sim::constraint::SoftModelError),
}

/// The MuJoCo-layout state of the robot.
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    pub qpos: Vec<f64>,
    pub qvel: Vec<f64>,
}

impl State {
    /// A hash of the exact bits of the state, for determinism tests.
    pub fn bits_hash(&self) -> u64 {
        crate::hash::Fnv1a::new()
            .f64s(&self.qpos)
            .f64s(&self.qvel)
            .finish()
    }
}

/// Emulates MuJoCo's soft friction. MuJoCo regularises its friction
/// constraints, so a contact under a steady friction force f slides at a
/// speed about proportional to f; Rapier's friction sticks exactly. This hook
/// gives each contact a target slip velocity of `friction_creep` × the
/// friction force it carried at the previous solver substep, in the direction
/// that force resists. (The sign is pinned by the settling test: the other
/// one holds the feet harder instead of letting them creep.)
struct FrictionCreep {
    /// m/s per N divided by the substep (the stored impulses are N s).
    slip_per_impulse: f32,
}

impl PhysicsHooks for FrictionCreep {
    fn modify_solver_contacts(&self, context: &mut ContactModificationContext) {
        let Some(m) = context.rigid_mut() else { return };
        for contact in m.solver_contacts.iter_mut() {
            let id = (contact.contact_id[0] & !NEW_CONTACT_BIT) as usize;
            if let Some(point) = m.manifold.points.get(id) {
                contact.tangent_velocity =
                    point.data.warmstart_tangent_world * self.slip_per_impulse;
            }
        }
    }
}

/// A hinge as the stepper needs it.
#[derive(Clone, Debug)]
struct HingeHandles {
    parent: RigidBodyHandle,
    child: RigidBodyHandle,
    /// The child's link index in the multibody.
    link_id: usize,
    /// Index of the hinge's DoF in the multibody's generalised vectors.
    dof: usize,
    /// Unit axis in the child's frame.
    axis: Vector,
}

/// An actuator ready to apply: which hinge, gear and range.
#[derive(Clone, Debug)]
struct Motor {
    hinge: usize,
    gear: f64,
    low: f64,
    high: f64,
}

/// What steps the world: Rapier's pipeline, or MuJoCo's constraint model
/// on Rapier's multibody (or the reason the robot cannot take it).
enum Stepper {
    Rapier,
    Soft(Box<soft_step::SoftStep>),
    Unsupported(crate::sim::constraint::SoftModelError),
}

/// The robot in its scene, on Rapier.
pub struct World {
    physics: PhysicsWorld,
    stepper: Stepper,
    creep: FrictionCreep,
    base: Base,
    root: RigidBodyHandle,
    multibody: MultibodyIndex,
    links: Vec<RigidBodyHandle>,
    hinges: Vec<HingeHandles>,
    motors: Vec<Motor>,
    /// Torque per hinge for the current env step, from the controls.
    hinge_torque: Vec<f64>,
    frame_skip: usize,
    divergence_speed: f64,
    physics_steps: u64,
    nq: usize,
    nv: usize,
}

fn vec3(v: &nalgebra::Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

fn rot3(q: &nalgebra::UnitQuaternion<f64>) -> Rotation {
    Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize()
}

/// The rotation taking the x axis onto unit vector `axis`.
fn x_onto(axis: Vector) -> Rotation {
    Rotation::from_rotation_arc(Vector::X, axis)
}

impl World {
    /// Builds the robot over a floor plane at z = 0, at the model's start pose
    /// with its hinges at 0. Use [`World::set_state`] for any other start.
    /// `config` must pass [`PhysicsConfig::validate`] (checked in debug
    /// builds); a config from a file is validated where it is read.
    pub fn new(model: &RobotModel, config: &PhysicsConfig, base: Base) -> World {
        Self::with_walls(model, config, base, &[])
    }

    /// Why this world's solver cannot step its robot (every step would
    /// fail so), if it cannot: for a check before any training.
    pub fn unsupported(&self) -> Option<&crate::sim::constraint::SoftModelError> {
        match &self.stepper {
            Stepper::Unsupported(why) => Some(why),
            _ => None,
        }
    }

    /// Number of controls (actuators).
    pub fn num_controls(&self) -> usize {
        self.motors.len()
    }

    pub fn nq(&self) -> usize {
        self.nq
    }

    pub fn nv(&self) -> usize {
        self.nv
    }

    /// Physics steps taken since construction.
    pub fn physics_steps(&self) -> u64 {
        self.physics_steps
    }

    fn multibody(&self) -> &Multibody {
        self.physics
            .multibody_joints
            .get_multibody(self.multibody)
            .expect("the world's multibody")
    }

    /// Sets the robot's generalised position and velocity (MuJoCo layout).
    /// With [`Base::Fixed`] the root is welded at qpos's root pose and the
    /// root part of qvel is ignored.
    pub fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<(), PhysicsError> {
        for (values, expected) in [(qpos, self.nq), (qvel, self.nv)] {
            if values.len() != expected {
                return Err(PhysicsError::BadLength {
                    expected,
                    got: values.len(),
                });
            }
        }
        let root_rot = Rotation::from_xyzw(
            qpos[4] as f32,
            qpos[5] as f32,
            qpos[6] as f32,
            qpos[3] as f32,
        )
        .normalize();
        let pose = Pose::from_parts(
            Vector::new(qpos[0] as f32, qpos[1] as f32, qpos[2] as f32),
            root_rot,
        );
        self.physics.bodies[self.root].set_position(pose, true);
        let mb = self
            .physics
            .multibody_joints
            .get_multibody_mut(self.multibody)
            .expect("the world's multibody");
        // Hinges: displace from their current angle to the requested one.
        mb.forward_kinematics(&self.physics.bodies, true);
        let mut disp = vec![0.0f32; mb.ndofs()];
        for (i, h) in self.hinges.iter().enumerate() {
            let current = mb.link(h.link_id).expect("linked").joint().coords()[3];
            disp[h.dof] = qpos[7 + i] as f32 - current;
        }
        mb.apply_displacements(&disp);
        mb.forward_kinematics(&self.physics.bodies, false);
        mb.update_rigid_bodies(&mut self.physics.bodies, true);
        let mut v = mb.generalized_velocity_mut();
        if self.base == Base::Free {
            let lin = Vector::new(qvel[0] as f32, qvel[1] as f32, qvel[2] as f32);
            let ang = root_rot * Vector::new(qvel[3] as f32, qvel[4] as f32, qvel[5] as f32);
            for k in 0..3 {
                v[k] = lin[k];
                v[3 + k] = ang[k];
            }
        }
        for (i, h) in self.hinges.iter().enumerate() {
            v[h.dof] = qvel[6 + i] as f32;
        }
        Ok(())
    }

    /// One env step: clamp the controls, then `frame_skip` physics steps.
    pub fn step(&mut self, controls: &[f64]) -> Result<(), PhysicsError> {
        if controls.len() != self.motors.len() {
            return Err(PhysicsError::BadLength {
                expected: self.motors.len(),
                got: controls.len(),
            });
        }
        self.hinge_torque.fill(0.0);
        for (m, &c) in self.motors.iter().zip(controls) {
            // A NaN control is a caller bug that must not reach the solver.
            let c = if c.is_nan() {
                0.0
            } else {
                c.clamp(m.low, m.high)
            };
            self.hinge_torque[m.hinge] += m.gear * c;
        }
        for _ in 0..self.frame_skip {
            self.apply_hinge_torques();
            match &mut self.stepper {
                Stepper::Rapier => self.physics.step_with_events(&self.creep, &()),
                Stepper::Soft(soft) => {
                    let parts = soft_step::Parts {
                        physics: &mut self.physics,
                        multibody: self.multibody,
                        links: &self.links,
                        hinges: &self.hinges,
                    };
                    soft.step(parts, self.physics_steps)?;
                }
                Stepper::Unsupported(why) => return Err(why.clone().into()),
            }
            self.physics_steps += 1;
        }
        self.check_state()
    }

    fn apply_hinge_torques(&mut self) {
        let bodies = &mut self.physics.bodies;
        for &link in &self.links {
            bodies[link].reset_torques(false);
        }
        for (h, &torque) in self.hinges.iter().zip(&self.hinge_torque) {
            if torque == 0.0 {
                continue;
            }
            let world_axis = *bodies[h.child].rotation() * h.axis;
            let t = world_axis * torque as f32;
            bodies[h.child].add_torque(t, false);
            bodies[h.parent].add_torque(-t, false);
        }
    }

    fn check_state(&self) -> Result<(), PhysicsError> {
        let v = self.multibody().generalized_velocity();
        let root = self.physics.bodies[self.root].position();
        let mut max_speed = 0.0f64;
        for x in v.iter() {
            if !x.is_finite() {
                return Err(PhysicsError::NonFinite {
                    step: self.physics_steps,
                });
            }
            max_speed = max_speed.max(f64::from(x.abs()));
        }
        if !(root.translation.is_finite() && root.rotation.is_finite()) {
            return Err(PhysicsError::NonFinite {
                step: self.physics_steps,
            });
        }
        if max_speed > self.divergence_speed {
            return Err(PhysicsError::Diverged {
                step: self.physics_steps,
                speed: max_speed,
            });
        }
        Ok(())
    }

    /// Writes qpos (length [`World::nq`]) into `out`.
    pub fn write_qpos(&self, out: &mut [f64]) {
        let root = self.physics.bodies[self.root].position();
        let (t, r) = (root.translation, root.rotation);
        out[..7].copy_from_slice(&[
            f64::from(t.x),
            f64::from(t.y),
            f64::from(t.z),
            f64::from(r.w),
            f64::from(r.x),
            f64::from(r.y),
            f64::from(r.z),
        ]);
        let mb = self.multibody();
        for (i, h) in self.hinges.iter().enumerate() {
            out[7 + i] = f64::from(mb.link(h.link_id).expect("linked").joint().coords()[3]);
        }
    }

    /// Writes qvel (length [`World::nv`]) into `out`.
    pub fn write_qvel(&self, out: &mut [f64]) {
        let v = self.multibody().generalized_velocity();
        if self.base == Base::Free {
            let rot = *self.physics.bodies[self.root].rotation();
            let ang = rot.inverse() * Vector::new(v[3], v[4], v[5]);
            out[..6].copy_from_slice(&[
                f64::from(v[0]),
                f64::from(v[1]),
                f64::from(v[2]),
                f64::from(ang.x),
                f64::from(ang.y),
                f64::from(ang.z),
            ]);
        } else {
            out[..6].fill(0.0);
        }
        for (i, h) in self.hinges.iter().enumerate() {
            out[6 + i] = f64::from(v[h.dof]);
        }
    }

    /// The root's position (m) and yaw (rad): the angle of its x axis in
    /// the floor plane, atan2(y, x) of the rotated unit x vector.
    pub fn root_pose_2d(&self) -> ([f64; 3], f64) {
        let p = self.physics.bodies[self.root].position();
        let x_axis = p.rotation * Vector::X;
        let t = p.translation;
        (
            [f64::from(t.x), f64::from(t.y), f64::from(t.z)],
            libm::atan2(f64::from(x_axis.y), f64::from(x_axis.x)),
        )
    }

    /// Appends every link's pose to `out`, in the model's link order.
    pub fn push_link_poses(&self, out: &mut Vec<LinkPose>) {
        out.extend(self.links.iter().map(|&link| {
            let p = self.physics.bodies[link].position();
            let (t, r) = (p.translation, p.rotation);
            LinkPose {
                position: [t.x, t.y, t.z],
                rotation: [r.x, r.y, r.z, r.w],
            }
        }));
    }

    /// The axis-aligned box (min, max corners, m) around every robot shape.
    pub fn robot_bounds(&self) -> ([f64; 3], [f64; 3]) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for &link in &self.links {
            let body = &self.physics.bodies[link];
            for &c in body.colliders() {
                // From the body's pose: the mujoco solver does not move the
                // colliders.
                let collider = &self.physics.colliders[c];
                let pose =
                    *body.position() * collider.position_wrt_parent().copied().unwrap_or_default();
                let aabb = collider.shape().compute_aabb(&pose);
                for k in 0..3 {
                    lo[k] = lo[k].min(f64::from(aabb.mins[k]));
                    hi[k] = hi[k].max(f64::from(aabb.maxs[k]));
                }
            }
        }
        (lo, hi)
    }

    /// Height of the robot's lowest surface point (m): below 0 it penetrates
    /// the floor.
    pub fn lowest_point(&self) -> f64 {
        self.robot_bounds().0[2]
    }

    /// The state, freshly allocated (for tools and tests; hot loops use
    /// [`World::write_qpos`] and [`World::write_qvel`]).
    pub fn state(&self) -> State {
        let mut qpos = vec![0.0; self.nq];
        let mut qvel = vec![0.0; self.nv];
        self.write_qpos(&mut qpos);
        self.write_qvel(&mut qvel);
        State { qpos, qvel }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_config_is_valid_and_bad_fields_are_named() {
        assert_eq!(PhysicsConfig::default().validate(), Ok(()));
        let bad = |c: PhysicsConfig| c.validate().unwrap_err().field;
        let d = PhysicsConfig::default;
        assert_eq!(
            bad(PhysicsConfig {
                timestep: 0.0,
                ..d()
            }),
            "timestep"
        );
        assert_eq!(
            bad(PhysicsConfig {
                timestep: f64::NAN,
                ..d()
            }),
            "timestep"
        );
        assert_eq!(
            bad(PhysicsConfig {
                frame_skip: 0,
                ..d()
            }),
            "frame_skip"
        );
        assert_eq!(
            bad(PhysicsConfig {
                solver_iterations: 0,
                ..d()
            }),
            "solver_iterations"
        );
        assert_eq!(
            bad(PhysicsConfig {
                friction_creep: -1.0,
                ..d()
            }),
            "friction_creep"
        );
        assert_eq!(
            bad(PhysicsConfig {
                gravity: f64::INFINITY,
                ..d()
            }),
            "gravity"
        );
    }

    #[test]
    fn config_reads_from_toml_and_rejects_unknown_keys() {
        let c: PhysicsConfig = toml::from_str("solver_iterations = 2").unwrap();
        assert_eq!(
            c,
            PhysicsConfig {
                solver_iterations: 2,
                ..PhysicsConfig::default()
            }
        );
        let err = toml::from_str::<PhysicsConfig>("solver_iterationz = 2")
            .unwrap_err()
            .to_string();
        assert!(err.contains("solver_iterationz"), "{err}");
    }

    #[test]
    fn link_poses_follow_the_hinges_from_the_root() {
        use nalgebra::{Isometry3, Quaternion, Translation3, Unit, UnitQuaternion};
        let model = RobotModel::ant().unwrap();
        let mut world = World::new(&model, &PhysicsConfig::default(), Base::Free);
        let mut qpos = model.reference_qpos();
        let tilt = UnitQuaternion::from_euler_angles(0.1, -0.2, 0.7);
        qpos[3..7].copy_from_slice(&[tilt.w, tilt.i, tilt.j, tilt.k]);
        for (k, q) in qpos[7..].iter_mut().enumerate() {
            *q = 0.3 - 0.1 * k as f64;
        }
        world.set_state(&qpos, &vec![0.0; model.nv()]).unwrap();
        let mut poses = Vec::new();
        world.push_link_poses(&mut poses);
        assert_eq!(poses.len(), model.links.len());

        // Forward kinematics from qpos, in f64.
        let mut expected = vec![Isometry3::identity(); model.links.len()];
        expected[0] = Isometry3::from_parts(
            Translation3::new(qpos[0], qpos[1], qpos[2]),
            UnitQuaternion::from_quaternion(Quaternion::new(qpos[3], qpos[4], qpos[5], qpos[6])),
        );
        for (k, h) in model.hinges.iter().enumerate() {
            let turn = UnitQuaternion::from_axis_angle(&Unit::new_normalize(h.axis), qpos[7 + k]);
            expected[h.child] = expected[h.parent] * h.origin * turn;
        }
        for (link, (got, want)) in poses.iter().zip(&expected).enumerate() {
            let p = want.translation.vector;
            let r = want.rotation;
            for (g, w) in got.position.iter().zip([p.x, p.y, p.z]) {
                assert!(
                    (f64::from(*g) - w).abs() < 1e-5,
                    "link {link}: {got:?} vs {want}"
                );
            }
            let got_r = UnitQuaternion::from_quaternion(Quaternion::new(
                f64::from(got.rotation[3]),
                f64::from(got.rotation[0]),
                f64::from(got.rotation[1]),
                f64::from(got.rotation[2]),
            ));
            assert!(got_r.angle_to(&r) < 1e-5, "link {link}: {got:?} vs {want}");
        }
    }
}
