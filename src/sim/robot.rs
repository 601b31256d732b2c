//! The robot description: a URDF file plus a small TOML file beside it.
//!
//! URDF holds the geometry, inertials, joint frames, axes and limits. What it
//! cannot hold (rotor armature, damping, actuators and their order, contact
//! parameters, the start pose) lives in the companion TOML file
//! (`robots/ant.toml`). [`RobotModel`] is the validated union of both: plain
//! `f64` data in SI units, no simulator types, so the physics layer (and any
//! other simulator) builds from it.
//!
//! Links joined by `fixed` joints are merged into their parent: shapes move
//! into the parent's frame and inertials are summed about the combined centre
//! of mass (the reference's jointless leg bodies are welded the same way).
//!
//! Hinge order (the order of qpos\[7..\] and qvel\[6..\]) is a depth-first walk
//! of the kinematic tree from the root, children in the order their joints
//! appear in the URDF file: for `robots/ant.urdf` that is hip_1, ankle_1, …,
//! hip_4, ankle_4, MuJoCo's order.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;

/// The built-in Ant, embedded so that the binary runs from any folder.
pub const ANT_URDF: &str = include_str!("../../robots/ant.urdf");
/// The built-in Ant's companion parameters.
pub const ANT_PARAMS: &str = include_str!("../../robots/ant.toml");

/// Errors from reading or validating a robot description. Each names the
/// file and, where there is one, the element or field at fault.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    #[error("{file}: cannot read: {cause}")]
    Io { file: String, cause: std::io::Error },
    #[error("{file}: not a valid URDF: {message}")]
    Urdf { file: String, message: String },
    #[error("{file}: {message}")]
    Params { file: String, message: String },
    #[error("{file}: {field}: {message}")]
    Invalid {
        file: String,
        field: String,
        message: String,
    },
}

/// A collision shape in its link's frame.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    Sphere {
        center: Vector3<f64>,
        radius: f64,
    },
    /// A capsule: the segment `a`–`b` swept by a ball of `radius`.
    Capsule {
        a: Vector3<f64>,
        b: Vector3<f64>,
        radius: f64,
    },
    Box {
        pose: Isometry3<f64>,
        half_extents: Vector3<f64>,
    },
}

/// Mass, centre of mass and inertia tensor about the centre of mass, all in
/// the link's frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Inertial {
    pub mass: f64,
    pub com: Vector3<f64>,
    pub inertia: Matrix3<f64>,
}

impl Inertial {
    const ZERO: Inertial = Inertial {
        mass: 0.0,
        com: Vector3::new(0.0, 0.0, 0.0),
        inertia: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// `self` and `other` (given in a frame placed at `pose` in ours) as one body.
    fn merged(&self, other: &Inertial, pose: &Isometry3<f64>) -> Inertial {
        let rot = pose.rotation.to_rotation_matrix().into_inner();
        let other_com = pose * nalgebra::Point3::from(other.com);
        let mass = self.mass + other.mass;
        if mass <= 0.0 {
            return Inertial::ZERO;
        }
        let com = (self.com * self.mass + other_com.coords * other.mass) / mass;
        let shift =
            |m: f64, d: Vector3<f64>| m * (Matrix3::identity() * d.dot(&d) - d * d.transpose());
        let inertia = self.inertia
            + shift(self.mass, self.com - com)
            + rot * other.inertia * rot.transpose()
            + shift(other.mass, other_com.coords - com);
        Inertial { mass, com, inertia }
    }
}

/// A rigid link after merging fixed joints.
#[derive(Clone, Debug)]
pub struct Link {
    pub name: String,
    pub shapes: Vec<Shape>,
    /// Per shape, the centre of mass (in this link's frame) of the URDF
    /// link that carried it: MuJoCo keeps each URDF link a body of its own,
    /// and its contact softness reads that body's inverse weight.
    pub shape_body_coms: Vec<Vector3<f64>>,
    pub inertial: Inertial,
}

/// A revolute (hinge) joint between two merged links.
#[derive(Clone, Debug)]
pub struct Hinge {
    pub name: String,
    pub parent: usize,
    pub child: usize,
    /// The child link's frame in the parent link's frame at angle 0.
    pub origin: Isometry3<f64>,
    /// Unit axis in the child's (and, at the joint, the parent's) frame.
    pub axis: Vector3<f64>,
    /// Angle limits in radians.
    pub lower: f64,
    pub upper: f64,
    /// Reflected rotor inertia (kg m²), added to the joint's diagonal of the
    /// mass matrix.
    pub armature: f64,
    /// Viscous damping (N m s / rad).
    pub damping: f64,
}

/// A torque motor on one hinge.
#[derive(Clone, Debug)]
pub struct Actuator {
    /// Index into [`RobotModel::hinges`].
    pub hinge: usize,
    pub gear: f64,
    pub ctrl_range: [f64; 2],
}

/// Contact parameters shared by every geom of the robot and the scene.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactParams {
    pub friction: f64,
    pub margin: f64,
    /// MuJoCo's solref (time constant, damping ratio) and solimp (d0,
    /// dmax, width) of the contacts: the `mujoco` solver's, and the
    /// MuJoCo reference tool's.
    pub mujoco_solref: [f64; 2],
    pub mujoco_solimp: [f64; 3],
}

/// The validated robot: links (index 0 is the root), hinges in qpos order,
/// actuators in control order.
#[derive(Clone, Debug)]
pub struct RobotModel {
    pub name: String,
    pub links: Vec<Link>,
    pub hinges: Vec<Hinge>,
    pub actuators: Vec<Actuator>,
    pub root_armature: f64,
    pub root_damping: f64,
    pub contact: ContactParams,
    pub start_position: Vector3<f64>,
}

/// A robot's two files as text (what a run folder records of its robot).
#[derive(Clone, Debug, PartialEq)]
pub struct RobotFiles {
    pub urdf: String,
    pub urdf_name: String,
    pub params: String,
    pub params_name: String,
}

impl RobotFiles {
    /// The built-in Ant.
    pub fn ant() -> RobotFiles {
        RobotFiles {
            urdf: ANT_URDF.into(),
            urdf_name: "robots/ant.urdf".into(),
            params: ANT_PARAMS.into(),
            params_name: "robots/ant.toml".into(),
        }
    }

    pub fn read(urdf: &Path, params: &Path) -> Result<RobotFiles, RobotError> {
        let read = |p: &Path| {
            std::fs::read_to_string(p).map_err(|cause| RobotError::Io {
                file: p.display().to_string(),
                cause,
            })
        };
        Ok(RobotFiles {
            urdf: read(urdf)?,
            urdf_name: urdf.display().to_string(),
            params: read(params)?,
            params_name: params.display().to_string(),
        })
    }

    /// Whether both files have the same contents as `other`'s.
    pub fn same_robot(&self, other: &RobotFiles) -> bool {
        self.urdf == other.urdf && self.params == other.params
    }

    pub fn model(&self) -> Result<RobotModel, RobotError> {
        RobotModel::from_strs(&self.urdf, &self.urdf_name, &self.params, &self.params_name)
    }
}

impl RobotModel {
    /// The reference Ant, from the files embedded in the binary.
    pub fn ant() -> Result<RobotModel, RobotError> {
        Self::from_strs(ANT_URDF, "robots/ant.urdf", ANT_PARAMS, "robots/ant.toml")
    }

    /// Reads a URDF file and its parameters file.
    pub fn load(urdf: &Path, params: &Path) -> Result<RobotModel, RobotError> {
        RobotFiles::read(urdf, params)?.model()
    }

    /// Builds the model from the two files' contents; `*_name` name them in errors.
    pub fn from_strs(
        urdf: &str,
        urdf_name: &str,
        params: &str,
        params_name: &str,
    ) -> Result<RobotModel, RobotError> {
        let robot = urdf_rs::read_from_string(urdf).map_err(|e| RobotError::Urdf {
            file: urdf_name.to_string(),
            message: e.to_string(),
        })?;
        let params: ParamsFile = toml::from_str(params).map_err(|e| RobotError::Params {
            file: params_name.to_string(),
            message: e.to_string(),
        })?;
        build(&robot, urdf_name, &params, params_name)
    }

    /// Number of generalised coordinates: 7 for the free root, one per hinge.
    pub fn nq(&self) -> usize {
        7 + self.hinges.len()
    }

    /// Number of generalised velocities: 6 for the free root, one per hinge.
    pub fn nv(&self) -> usize {
        6 + self.hinges.len()
    }

    /// Index of the hinge called `name`.
    pub fn hinge_index(&self, name: &str) -> Option<usize> {
        self.hinges.iter().position(|h| h.name == name)
    }

    /// The start qpos: root at `start_position`, upright, hinges at 0 (the
    /// reference reset; its ankles then lie outside their limits).
    pub fn reference_qpos(&self) -> Vec<f64> {
        let mut q = vec![0.0; self.nq()];
        q[..3].copy_from_slice(self.start_position.as_slice());
        q[3] = 1.0;
        q
    }
}

/// `robots/*.toml`: what URDF cannot hold.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ParamsFile {
    root_link: String,
    start_position: [f64; 3],
    root_joint: JointDynamics,
    joint_defaults: JointDynamics,
    #[serde(default)]
    joints: std::collections::BTreeMap<String, JointDynamics>,
    actuators: Vec<ActuatorEntry>,
    actuator_defaults: ActuatorDefaults,
    contact: ContactParams,
}

#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(deny_unknown_fields)]
struct JointDynamics {
    armature: f64,
    damping: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ActuatorEntry {
    joint: String,
    gear: Option<f64>,
    ctrl_range: Option<[f64; 2]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ActuatorDefaults {
    gear: f64,
    ctrl_range: [f64; 2],
}

fn pose_of(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [roll, pitch, yaw] = p.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(roll, pitch, yaw),
    )
}

struct Builder<'a> {
    robot: &'a urdf_rs::Robot,
    params: &'a ParamsFile,
    urdf_name: &'a str,
    link_index: HashMap<&'a str, usize>,
    /// Joints (indices into `robot.joints`) leaving each URDF link, in file order.
    children: Vec<Vec<usize>>,
    visited: Vec<bool>,
    links: Vec<Link>,
    hinges: Vec<Hinge>,
}

fn invalid(file: &str, field: impl Into<String>, message: impl Into<String>) -> RobotError {
    RobotError::Invalid {
        file: file.to_string(),
        field: field.into(),
        message: message.into(),
    }
}

fn check_finite(file: &str, field: &str, values: &[f64]) -> Result<(), RobotError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(invalid(file, field, "must be finite"))
    }
}

fn build(
    robot: &urdf_rs::Robot,
    urdf_name: &str,
    params: &ParamsFile,
    params_name: &str,
) -> Result<RobotModel, RobotError> {
    let (link_index, children, has_parent) = joint_tree(robot, urdf_name)?;
    let root = root_link(&link_index, &has_parent, params, urdf_name, params_name)?;
    let mut builder = Builder {
        robot,
        params,
        urdf_name,
        link_index,
        children,
        visited: vec![false; robot.links.len()],
        links: Vec::new(),
        hinges: Vec::new(),
    };
    builder.links.push(Link {
        name: robot.links[root].name.clone(),
        shapes: Vec::new(),
        shape_body_coms: Vec::new(),
        inertial: Inertial::ZERO,
    });
    builder.visit(root, 0, Isometry3::identity())?;
    if let Some(orphan) = builder.visited.iter().position(|v| !v) {
        return Err(invalid(
            urdf_name,
            format!("link '{}'", robot.links[orphan].name),
            format!("not connected to the root link '{}'", params.root_link),
        ));
    }
    for (i, link) in builder.links.iter().enumerate() {
        if i > 0 && link.inertial.mass <= 0.0 {
            return Err(invalid(
                urdf_name,
                format!("link '{}' inertial/mass", link.name),
                "a moving link needs mass > 0",
            ));
        }
    }
    let actuators = actuators(params, &builder.hinges, urdf_name, params_name)?;
    check_params(params, &builder.hinges, urdf_name, params_name)?;
    Ok(RobotModel {
        name: robot.name.clone(),
        links: builder.links,
        hinges: builder.hinges,
        actuators,
        root_armature: params.root_joint.armature,
        root_damping: params.root_joint.damping,
        contact: params.contact.clone(),
        start_position: Vector3::from(params.start_position),
    })
}

/// The URDF's links by name, each link's child joints and whether it has a
/// parent: a tree (no duplicate names, no unknown links, one parent each).
#[allow(clippy::type_complexity)]
fn joint_tree<'a>(
    robot: &'a urdf_rs::Robot,
    urdf_name: &str,
) -> Result<(HashMap<&'a str, usize>, Vec<Vec<usize>>, Vec<bool>), RobotError> {
    let link_index: HashMap<&str, usize> = robot
        .links
        .iter()
        .enumerate()
        .map(|(i, l)| (l.name.as_str(), i))
        .collect();
    if link_index.len() != robot.links.len() {
        return Err(invalid(urdf_name, "link", "duplicate link names"));
    }
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    let mut has_parent = vec![false; robot.links.len()];
    for (j, joint) in robot.joints.iter().enumerate() {
        let field = format!("joint '{}'", joint.name);
        let lookup = |name: &str, role: &str| {
            link_index.get(name).copied().ok_or_else(|| {
                invalid(
                    urdf_name,
                    field.clone(),
                    format!("unknown {role} link '{name}'"),
                )
            })
        };
        let parent = lookup(&joint.parent.link, "parent")?;
        let child = lookup(&joint.child.link, "child")?;
        if has_parent[child] {
            return Err(invalid(
                urdf_name,
                field,
                format!("link '{}' has two parents", joint.child.link),
            ));
        }
        has_parent[child] = true;
        children[parent].push(j);
    }
    Ok((link_index, children, has_parent))
}

/// The index of the parameters file's `root_link`, which no joint may have
/// as its child.
fn root_link(
    link_index: &HashMap<&str, usize>,
    has_parent: &[bool],
    params: &ParamsFile,
    urdf_name: &str,
    params_name: &str,
) -> Result<usize, RobotError> {
    let root = link_index
        .get(params.root_link.as_str())
        .copied()
        .ok_or_else(|| {
            invalid(
                params_name,
                "root_link",
                format!("no link '{}' in {urdf_name}", params.root_link),
            )
        })?;
    if has_parent[root] {
        return Err(invalid(
            params_name,
            "root_link",
            format!("'{}' is a joint's child", params.root_link),
        ));
    }

    Ok(root)
}

/// The parameters file's actuators on the built hinges: one per joint at
/// most, each with a finite gear and a control range low < high.
fn actuators(
    params: &ParamsFile,
    hinges: &[Hinge],
    urdf_name: &str,
    params_name: &str,
) -> Result<Vec<Actuator>, RobotError> {
    let mut actuators = Vec::with_capacity(params.actuators.len());
    for (i, a) in params.actuators.iter().enumerate() {
        let field = format!("actuators[{i}].joint");
        let hinge = hinges
            .iter()
            .position(|h| h.name == a.joint)
            .ok_or_else(|| {
                invalid(
                    params_name,
                    field.clone(),
                    format!("no revolute joint '{}' in {urdf_name}", a.joint),
                )
            })?;
        if actuators.iter().any(|x: &Actuator| x.hinge == hinge) {
            return Err(invalid(
                params_name,
                field,
                format!("joint '{}' has two actuators", a.joint),
            ));
        }
        let gear = a.gear.unwrap_or(params.actuator_defaults.gear);
        let ctrl_range = a.ctrl_range.unwrap_or(params.actuator_defaults.ctrl_range);
        check_finite(params_name, &format!("actuators[{i}].gear"), &[gear])?;
        if !(ctrl_range[0].is_finite()
            && ctrl_range[1].is_finite()
            && ctrl_range[0] < ctrl_range[1])
        {
            return Err(invalid(
                params_name,
                format!("actuators[{i}].ctrl_range"),
                "need finite low < high",
            ));
        }
        actuators.push(Actuator {
            hinge,
            gear,
            ctrl_range,
        });
    }
    Ok(actuators)
}

/// The rest of the parameters file: contact, start position, joint
/// damping and armature (each joint named must be a revolute joint).
fn check_params(
    params: &ParamsFile,
    hinges: &[Hinge],
    urdf_name: &str,
    params_name: &str,
) -> Result<(), RobotError> {
    let c = &params.contact;
    check_finite(params_name, "contact", &[c.friction, c.margin])?;
    if c.friction < 0.0 || c.margin < 0.0 {
        return Err(invalid(
            params_name,
            "contact",
            "friction and margin must be >= 0",
        ));
    }
    let soft = [c.mujoco_solref.as_slice(), c.mujoco_solimp.as_slice()].concat();
    check_finite(params_name, "contact", &soft)?;
    let [d0, dmax, width] = c.mujoco_solimp;
    if c.mujoco_solref.iter().any(|&x| x <= 0.0)
        || !(0.0 < d0 && d0 < 1.0 && 0.0 < dmax && dmax < 1.0 && width >= 0.0)
    {
        return Err(invalid(
            params_name,
            "contact",
            "mujoco_solref needs a time constant and damping ratio > 0, mujoco_solimp \
             impedances in (0, 1) and a width >= 0",
        ));
    }
    check_finite(params_name, "start_position", &params.start_position)?;
    for (name, d) in [
        ("root_joint", params.root_joint),
        ("joint_defaults", params.joint_defaults),
    ]
    .into_iter()
    .chain(params.joints.iter().map(|(k, v)| (k.as_str(), *v)))
    {
        if !(d.armature.is_finite()
            && d.damping.is_finite()
            && d.armature >= 0.0
            && d.damping >= 0.0)
        {
            return Err(invalid(
                params_name,
                name,
                "armature and damping must be finite and >= 0",
            ));
        }
    }
    if let Some(name) = params
        .joints
        .keys()
        .find(|k| hinges.iter().all(|h| &h.name != *k))
    {
        return Err(invalid(
            params_name,
            format!("joints.{name}"),
            format!("no revolute joint '{name}' in {urdf_name}"),
        ));
    }

    Ok(())
}

impl Builder<'_> {
    /// Adds URDF link `urdf_link`, whose frame is `pose` in merged link
    /// `target`'s frame, then its subtree depth-first.
    fn visit(
        &mut self,
        urdf_link: usize,
        target: usize,
        pose: Isometry3<f64>,
    ) -> Result<(), RobotError> {
        self.visited[urdf_link] = true;
        let ul = &self.robot.links[urdf_link];
        let file = self.urdf_name;

        let ui = &ul.inertial;
        let i = &ui.inertia;
        let field = format!("link '{}' inertial", ul.name);
        check_finite(
            file,
            &field,
            &[ui.mass.value, i.ixx, i.iyy, i.izz, i.ixy, i.ixz, i.iyz],
        )?;
        if ui.mass.value < 0.0 || i.ixx < 0.0 || i.iyy < 0.0 || i.izz < 0.0 {
            return Err(invalid(
                file,
                field,
                "mass and principal moments must be >= 0",
            ));
        }
        let local = Inertial {
            mass: ui.mass.value,
            com: Vector3::zeros(),
            inertia: Matrix3::new(
                i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
            ),
        };
        let inertial_pose = pose * pose_of(&ui.origin);
        let body_com = inertial_pose.translation.vector;
        let merged = self.links[target].inertial.merged(&local, &inertial_pose);
        self.links[target].inertial = merged;

        for (c, col) in ul.collision.iter().enumerate() {
            let field = format!("link '{}' collision {c}", ul.name);
            let shape = shape_of(&col.geometry, &(pose * pose_of(&col.origin)))
                .map_err(|message| invalid(file, field, message))?;
            self.links[target].shapes.push(shape);
            self.links[target].shape_body_coms.push(body_com);
        }

        for j in self.children[urdf_link].clone() {
            let joint = &self.robot.joints[j];
            let child = self.link_index[joint.child.link.as_str()];
            let field = |what: &str| format!("joint '{}' {what}", joint.name);
            let o = &joint.origin;
            check_finite(
                file,
                &field("origin"),
                &[o.xyz[0], o.xyz[1], o.xyz[2], o.rpy[0], o.rpy[1], o.rpy[2]],
            )?;
            let origin = pose * pose_of(o);
            match joint.joint_type {
                urdf_rs::JointType::Fixed => self.visit(child, target, origin)?,
                urdf_rs::JointType::Revolute => {
                    let axis = Vector3::from(joint.axis.xyz.0);
                    check_finite(file, &field("axis"), axis.as_slice())?;
                    if axis.norm() < 1e-9 {
                        return Err(invalid(file, field("axis"), "must not be zero"));
                    }
                    let (lower, upper) = (joint.limit.lower, joint.limit.upper);
                    if !(lower.is_finite() && upper.is_finite() && lower < upper) {
                        return Err(invalid(
                            file,
                            field("limit"),
                            format!("need finite lower < upper, got {lower}..{upper}"),
                        ));
                    }
                    let dynamics = self
                        .params
                        .joints
                        .get(&joint.name)
                        .copied()
                        .unwrap_or(self.params.joint_defaults);
                    self.links.push(Link {
                        name: self.robot.links[child].name.clone(),
                        shapes: Vec::new(),
                        shape_body_coms: Vec::new(),
                        inertial: Inertial::ZERO,
                    });
                    let child_index = self.links.len() - 1;
                    self.hinges.push(Hinge {
                        name: joint.name.clone(),
                        parent: target,
                        child: child_index,
                        origin,
                        axis: axis.normalize(),
                        lower,
                        upper,
                        armature: dynamics.armature,
                        damping: dynamics.damping,
                    });
                    self.visit(child, child_index, Isometry3::identity())?;
                }
                ref other => {
                    return Err(invalid(
                        file,
                        field("type"),
                        format!("{other:?} joints are not supported (fixed and revolute are)"),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// A URDF geometry placed at `pose`, as a [`Shape`].
fn shape_of(geometry: &urdf_rs::Geometry, pose: &Isometry3<f64>) -> Result<Shape, String> {
    let positive = |values: &[f64]| {
        if values.iter().all(|v| v.is_finite() && *v > 0.0) {
            Ok(())
        } else {
            Err(format!("sizes must be finite and > 0, got {values:?}"))
        }
    };
    match geometry {
        urdf_rs::Geometry::Sphere { radius } => {
            positive(&[*radius])?;
            Ok(Shape::Sphere {
                center: pose.translation.vector,
                radius: *radius,
            })
        }
        urdf_rs::Geometry::Capsule { radius, length } => {
            positive(&[*radius])?;
            if !(length.is_finite() && *length >= 0.0) {
                return Err(format!(
                    "capsule length must be finite and >= 0, got {length}"
                ));
            }
            let half = pose.rotation * Vector3::new(0.0, 0.0, length / 2.0);
            Ok(Shape::Capsule {
                a: pose.translation.vector - half,
                b: pose.translation.vector + half,
                radius: *radius,
            })
        }
        urdf_rs::Geometry::Box { size } => {
            positive(&size.0)?;
            Ok(Shape::Box {
                pose: *pose,
                half_extents: Vector3::from(size.0) / 2.0,
            })
        }
        other => Err(format!(
            "unsupported geometry {other:?} (sphere, capsule and box are supported)"
        )),
    }
}
