//! MuJoCo's soft-constraint model, for the robot's contacts and joint
//! limits on Rapier's multibody: the `"mujoco"` solver of
//! [`crate::sim::physics::PhysicsConfig`].
//!
//! One physics step, as MuJoCo 4.0.1's Euler integrator takes it (checked
//! against it to rounding; docs/method.md has the model):
//! 1. contacts from the current poses ([`contacts`]), as MuJoCo's pair
//!    functions make them; rows for them and for hinges past their limits
//!    ([`rows`]), softened by `solref`/`solimp` ([`impedance`]);
//! 2. the accelerations that minimise MuJoCo's convex problem, with the
//!    plain mass matrix `M` (armature included) and the damping force
//!    explicit ([`newton`]);
//! 3. the final accelerations `(M + h·damping)⁻¹ (f + Jᵀλ)`: the damping
//!    implicit, the constraint force as solved.
//!
//! Everything here is plain f64 data in and out: [`Dynamics`] is the
//! multibody at the step's start (from Rapier), [`SoftModel`] the fixed
//! parameters. The step allocates nothing once its buffers have grown.

pub mod contacts;
pub mod dense;
pub mod impedance;
pub mod newton;
pub mod rows;

use nalgebra::{Isometry3, Vector3};

use crate::sim::robot::{RobotModel, Shape};
use contacts::{AaBox, Contact};
use dense::{NotPositiveDefinite, cholesky_in_place, cholesky_solve};
use impedance::{SolImp, SolRef};
use rows::{Rows, Softness};

/// The multibody at a physics step's start, in its generalised coordinates.
#[derive(Clone, Debug, Default)]
pub struct Dynamics {
    pub nv: usize,
    /// `M` with the armature on its diagonal, `nv × nv` row-major.
    pub mass: Vec<f64>,
    /// Per DoF viscous damping.
    pub damping: Vec<f64>,
    /// The smooth generalised force: applied − bias − damping · v.
    pub force: Vec<f64>,
    pub velocity: Vec<f64>,
    /// Per robot link (model order).
    pub links: Vec<LinkState>,
    /// Per hinge (model order), its angle.
    pub hinge_angles: Vec<f64>,
}

/// A link's pose and Jacobian.
#[derive(Clone, Debug)]
pub struct LinkState {
    pub pose: Isometry3<f64>,
    pub com: Vector3<f64>,
    /// `6 × nv`, column-major as Rapier keeps it: per DoF, the centre of
    /// mass's velocity, then the angular velocity (world frame).
    pub jacobian: Vec<f64>,
}

impl Default for LinkState {
    fn default() -> Self {
        LinkState {
            pose: Isometry3::identity(),
            com: Vector3::zeros(),
            jacobian: Vec::new(),
        }
    }
}

/// A robot shape MuJoCo's pairs cover, in its link's frame.
#[derive(Clone, Copy, Debug)]
enum GeomShape {
    Sphere {
        center: Vector3<f64>,
        radius: f64,
    },
    Capsule {
        center: Vector3<f64>,
        axis: Vector3<f64>,
        half_length: f64,
        radius: f64,
    },
}

#[derive(Clone, Copy, Debug)]
struct Geom {
    link: usize,
    shape: GeomShape,
    /// The translational inverse weight of the shape's body at the start
    /// pose (MuJoCo's `body_invweight0`), which scales its contacts' R.
    tran: f64,
}

#[derive(Clone, Copy, Debug)]
struct Limit {
    dof: usize,
    lower: f64,
    upper: f64,
    /// `(M⁻¹)ᵢᵢ` at the start pose (MuJoCo's `dof_invweight0`).
    inverse_weight: f64,
}

/// Why a robot cannot take the MuJoCo solver.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SoftModelError {
    #[error(
        "link '{link}' has a box shape: the mujoco solver's contacts cover spheres and capsules"
    )]
    BoxShape { link: String },
    #[error(
        "the robot's mass matrix at its start pose is not positive definite (a link or joint \
         without mass, inertia or armature?): the mujoco solver cannot step it"
    )]
    SingularMass,
}

/// The fixed parameters of the constraint model for one robot in one scene.
#[derive(Clone, Debug)]
pub struct SoftModel {
    timestep: f64,
    geoms: Vec<Geom>,
    limits: Vec<Limit>,
    walls: Vec<AaBox>,
    contact: Softness,
    limit: Softness,
    friction: f64,
    /// The pair margin: both geoms' margins summed.
    margin: f64,
}

impl SoftModel {
    /// The model of `robot` among `walls`, its inverse weights taken from
    /// `start` (the dynamics at the start pose, hinges at 0, as MuJoCo takes
    /// them at `qpos0`); `hinge_dofs` maps hinges to DoFs.
    pub fn new(
        robot: &RobotModel,
        walls: &[(Vector3<f64>, Vector3<f64>)],
        timestep: f64,
        start: &Dynamics,
        hinge_dofs: &[usize],
    ) -> Result<SoftModel, SoftModelError> {
        let nv = start.nv;
        let mut inverse_mass = vec![0.0; nv * nv];
        let mut factor = start.mass.clone();
        cholesky_in_place(&mut factor, nv).map_err(|_| SoftModelError::SingularMass)?;
        for c in 0..nv {
            let column = &mut inverse_mass[c * nv..(c + 1) * nv];
            column[c] = 1.0;
            cholesky_solve(&factor, nv, column);
        }
        let mut geoms = Vec::new();
        for (l, link) in robot.links.iter().enumerate() {
            for (shape, body_com) in link.shapes.iter().zip(&link.shape_body_coms) {
                let shape = geom_shape(shape).ok_or_else(|| SoftModelError::BoxShape {
                    link: link.name.clone(),
                })?;
                let state = &start.links[l];
                let point = state.pose * nalgebra::Point3::from(*body_com);
                let tran = translational_weight(state, point.coords, &inverse_mass, nv);
                geoms.push(Geom {
                    link: l,
                    shape,
                    tran,
                });
            }
        }
        let limits = robot
            .hinges
            .iter()
            .zip(hinge_dofs)
            .map(|(h, &dof)| Limit {
                dof,
                lower: h.lower,
                upper: h.upper,
                inverse_weight: inverse_mass[dof * nv + dof],
            })
            .collect();
        let c = &robot.contact;
        Ok(SoftModel {
            timestep,
            geoms,
            limits,
            walls: walls
                .iter()
                .map(|&(center, half)| AaBox { center, half })
                .collect(),
            contact: Softness {
                solref: SolRef {
                    timeconst: c.mujoco_solref[0],
                    dampratio: c.mujoco_solref[1],
                },
                solimp: SolImp::from_three(c.mujoco_solimp),
            },
            limit: Softness {
                solref: SolRef::DEFAULT,
                solimp: SolImp::DEFAULT,
            },
            // MuJoCo's floor on friction (mjMINMU): a frictionless cone's
            // regulariser would be 0.
            friction: c.friction.max(1e-5),
            margin: 2.0 * c.margin,
        })
    }
}

fn geom_shape(shape: &Shape) -> Option<GeomShape> {
    match *shape {
        Shape::Sphere { center, radius } => Some(GeomShape::Sphere { center, radius }),
        // A capsule of no length is a sphere (MuJoCo's too).
        Shape::Capsule { a, b, radius } if (b - a).norm() == 0.0 => {
            Some(GeomShape::Sphere { center: a, radius })
        }
        Shape::Capsule { a, b, radius } => {
            let (axis, length) = ((b - a).normalize(), (b - a).norm());
            Some(GeomShape::Capsule {
                center: (a + b) / 2.0,
                axis,
                half_length: length / 2.0,
                radius,
            })
        }
        Shape::Box { .. } => None,
    }
}

/// The mean of the diagonal of `J M⁻¹ Jᵀ` for the point's 3 × nv Jacobian.
fn translational_weight(
    link: &LinkState,
    point: Vector3<f64>,
    inverse_mass: &[f64],
    nv: usize,
) -> f64 {
    let arm = point - link.com;
    let columns: Vec<Vector3<f64>> = (0..nv)
        .map(|c| {
            let j = &link.jacobian[c * 6..c * 6 + 6];
            Vector3::new(j[0], j[1], j[2]) + Vector3::new(j[3], j[4], j[5]).cross(&arm)
        })
        .collect();
    let mut trace = 0.0;
    for (a, ja) in columns.iter().enumerate() {
        for (b, jb) in columns.iter().enumerate() {
            trace += inverse_mass[a * nv + b] * ja.dot(jb);
        }
    }
    trace / 3.0
}

/// A contact and the geom it came from; `sign` +1 when its normal points
/// into the robot (the floor), −1 out of it (a wall).
#[derive(Clone, Copy, Debug)]
struct RobotContact {
    contact: Contact,
    geom: usize,
    sign: f64,
}

/// The solver's buffers, reused from step to step.
#[derive(Default)]
pub struct SoftSolver {
    contacts: Vec<RobotContact>,
    found: Vec<Contact>,
    rows: Rows,
    newton: newton::Newton,
    mass_factor: Vec<f64>,
    free: Vec<f64>,
    constrained: Vec<f64>,
    total_force: Vec<f64>,
}

impl SoftSolver {
    /// The step's accelerations into `out` (length nv), with the damping
    /// implicit: what the velocity advances by, times the timestep.
    pub fn accelerations(
        &mut self,
        model: &SoftModel,
        dynamics: &Dynamics,
        out: &mut [f64],
    ) -> Result<(), NotPositiveDefinite> {
        let nv = dynamics.nv;
        self.find_contacts(model, dynamics);
        self.build_rows(model, dynamics);
        // The unconstrained accelerations M⁻¹ f, then the constrained ones.
        self.mass_factor.clear();
        self.mass_factor.extend_from_slice(&dynamics.mass);
        cholesky_in_place(&mut self.mass_factor, nv)?;
        self.free.clear();
        self.free.extend_from_slice(&dynamics.force);
        cholesky_solve(&self.mass_factor, nv, &mut self.free);
        self.constrained.clear();
        self.constrained.extend_from_slice(&self.free);
        let problem = newton::Problem {
            nv,
            m: &dynamics.mass,
            a0: &self.free,
            j: &self.rows.jacobian,
            aref: &self.rows.aref,
            d: &self.rows.stiffness,
        };
        if !self.rows.is_empty() {
            self.newton.solve(&problem, &mut self.constrained)?;
        }
        // f + Jᵀλ = f + M (a − a₀), the force the constrained solve balanced.
        self.total_force.clear();
        self.total_force.extend_from_slice(&dynamics.force);
        for r in 0..nv {
            let row = &dynamics.mass[r * nv..(r + 1) * nv];
            let change = self
                .constrained
                .iter()
                .zip(&self.free)
                .map(|(a, a0)| a - a0);
            self.total_force[r] += row.iter().zip(change).map(|(m, da)| m * da).sum::<f64>();
        }
        // (M + h·damping) â = f + Jᵀλ.
        self.mass_factor.clear();
        self.mass_factor.extend_from_slice(&dynamics.mass);
        for (d, damping) in dynamics.damping.iter().enumerate() {
            self.mass_factor[d * nv + d] += model.timestep * damping;
        }
        cholesky_in_place(&mut self.mass_factor, nv)?;
        out[..nv].copy_from_slice(&self.total_force);
        cholesky_solve(&self.mass_factor, nv, out);
        Ok(())
    }

    /// How many contacts the last step found.
    pub fn num_contacts(&self) -> usize {
        self.contacts.len()
    }

    fn find_contacts(&mut self, model: &SoftModel, dynamics: &Dynamics) {
        self.contacts.clear();
        let threshold = model.margin;
        for (g, geom) in model.geoms.iter().enumerate() {
            let pose = &dynamics.links[geom.link].pose;
            let push = |found: &mut Vec<Contact>, sign: f64, contacts: &mut Vec<RobotContact>| {
                for &contact in found.iter() {
                    // Beyond the margin a contact carries no force (at
                    // it, none to speak of).
                    if contact.dist < threshold {
                        contacts.push(RobotContact {
                            contact,
                            geom: g,
                            sign,
                        });
                    }
                }
                found.clear();
            };
            match geom.shape {
                GeomShape::Sphere { center, radius } => {
                    let c = pose * nalgebra::Point3::from(center);
                    contacts::floor_sphere(c.coords, radius, threshold, &mut self.found);
                    push(&mut self.found, 1.0, &mut self.contacts);
                    for wall in model
                        .walls
                        .iter()
                        .filter(|w| w.may_touch(c.coords, radius, threshold))
                    {
                        contacts::sphere_box(c.coords, radius, wall, threshold, &mut self.found);
                    }
                    push(&mut self.found, -1.0, &mut self.contacts);
                }
                GeomShape::Capsule {
                    center,
                    axis,
                    half_length,
                    radius,
                } => {
                    let c = (pose * nalgebra::Point3::from(center)).coords;
                    let a = pose.rotation * axis;
                    contacts::floor_capsule(c, a, half_length, radius, threshold, &mut self.found);
                    push(&mut self.found, 1.0, &mut self.contacts);
                    let bound = radius + half_length;
                    for wall in model
                        .walls
                        .iter()
                        .filter(|w| w.may_touch(c, bound, threshold))
                    {
                        contacts::capsule_box(
                            c,
                            a,
                            half_length,
                            radius,
                            wall,
                            threshold,
                            &mut self.found,
                        );
                    }
                    push(&mut self.found, -1.0, &mut self.contacts);
                }
            }
        }
    }

    fn build_rows(&mut self, model: &SoftModel, dynamics: &Dynamics) {
        let (nv, h) = (dynamics.nv, model.timestep);
        self.rows.clear(nv);
        let v = &dynamics.velocity;
        for (limit, &q) in model.limits.iter().zip(&dynamics.hinge_angles) {
            let w = limit.inverse_weight;
            self.rows
                .push_limit(&model.limit, h, limit.dof, 1.0, q - limit.lower, w, v);
            self.rows
                .push_limit(&model.limit, h, limit.dof, -1.0, limit.upper - q, w, v);
        }
        for c in &self.contacts {
            let geom = &model.geoms[c.geom];
            let link = &dynamics.links[geom.link];
            self.rows.push_contact(
                &model.contact,
                h,
                &c.contact,
                model.margin,
                model.friction,
                geom.tran,
                &link.jacobian,
                link.com,
                c.sign,
                v,
            );
        }
    }
}
