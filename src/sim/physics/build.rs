//! Building a [`World`]: the scene's colliders, then the robot's links (a
//! body and its colliders each), then its hinges as one multibody, then the
//! multibody's damping and armature. The order is part of the bits: Rapier
//! numbers what is inserted in insertion order.

use rapier3d::prelude::*;

use super::{
    Base, FrictionCreep, HingeHandles, Motor, PhysicsConfig, ROBOT_GROUP, SCENE_GROUP, Solver,
    StaticBox, Stepper, World, rot3, soft_step, vec3, x_onto,
};
use crate::sim::robot::{RobotModel, Shape};

impl World {
    /// As [`World::new`], with fixed boxes (a scene's walls) on the floor.
    pub fn with_walls(
        model: &RobotModel,
        config: &PhysicsConfig,
        base: Base,
        walls: &[StaticBox],
    ) -> World {
        debug_assert_eq!(config.validate(), Ok(()));
        let mut physics = empty_world(config);
        let creep = FrictionCreep {
            // Impulses are per solver substep: timestep / iterations.
            slip_per_impulse: (config.friction_creep * config.solver_iterations as f64
                / config.timestep) as f32,
        };
        let hooks = if config.friction_creep > 0.0 {
            ActiveHooks::MODIFY_SOLVER_CONTACTS
        } else {
            ActiveHooks::empty()
        };
        insert_scene(&mut physics, model, walls);
        let links = insert_links(&mut physics, model, base, hooks);
        for h in &model.hinges {
            physics
                .multibody_joints
                .insert(links[h.parent], links[h.child], hinge_joint(h), true)
                .expect("a URDF tree gives a valid multibody");
        }
        let (multibody, hinges) = tune_multibody(&mut physics, model, config, base, &links);
        let motors = model
            .actuators
            .iter()
            .map(|a| Motor {
                hinge: a.hinge,
                gear: a.gear,
                low: a.ctrl_range[0],
                high: a.ctrl_range[1],
            })
            .collect();
        let stepper = match config.solver {
            Solver::Rapier => Stepper::Rapier,
            Solver::Mujoco => {
                let parts = soft_step::Parts {
                    physics: &mut physics,
                    multibody,
                    links: &links,
                    hinges: &hinges,
                };
                match soft_step::SoftStep::new(parts, model, walls) {
                    Ok(soft) => Stepper::Soft(Box::new(soft)),
                    Err(why) => Stepper::Unsupported(why),
                }
            }
        };
        World {
            physics,
            stepper,
            creep,
            base,
            root: links[0],
            multibody,
            links,
            hinge_torque: vec![0.0; hinges.len()],
            hinges,
            motors,
            frame_skip: config.frame_skip,
            divergence_speed: config.divergence_speed,
            physics_steps: 0,
            nq: model.nq(),
            nv: model.nv(),
        }
    }
}

/// Rapier's world for `config`, with nothing in it.
fn empty_world(config: &PhysicsConfig) -> super::PhysicsWorld {
    super::PhysicsWorld {
        gravity: Vector::new(0.0, 0.0, config.gravity as f32),
        integration_parameters: integration_parameters(config),
        // A dozen colliders: re-optimising their tree every step costs
        // more than the queries it would speed up.
        broad_phase: BroadPhaseBvh::with_optimization_strategy(BvhOptimizationStrategy::None),
        // Floor-capsule manifolds on their own path (same bits).
        narrow_phase: NarrowPhase::with_query_dispatcher(
            crate::sim::floor_contacts::FloorFirst::dispatcher(),
        ),
        ..super::PhysicsWorld::default()
    }
}

/// The scene: a floor plane and fixed boxes, touching only the robot.
fn insert_scene(physics: &mut super::PhysicsWorld, model: &RobotModel, walls: &[StaticBox]) {
    let skin = model.contact.margin as f32;
    let friction = model.contact.friction as f32;
    let scene_collider = |builder: ColliderBuilder| {
        builder
            .friction(friction)
            .contact_skin(skin)
            .collision_groups(InteractionGroups::new(
                SCENE_GROUP,
                ROBOT_GROUP,
                InteractionTestMode::And,
            ))
            .build()
    };
    physics
        .colliders
        .insert(scene_collider(ColliderBuilder::halfspace(
            nalgebra::Unit::new_unchecked(Vector::Z),
        )));
    for wall in walls {
        let [hx, hy, hz] = wall.half_extents.map(|h| h as f32);
        let [x, y, z] = wall.center.map(|c| c as f32);
        physics.colliders.insert(scene_collider(
            ColliderBuilder::cuboid(hx, hy, hz).translation(Vector::new(x, y, z)),
        ));
    }
}

/// Each link's body at the start configuration (hinges at 0), with its
/// colliders; the bodies' handles in link order.
fn insert_links(
    physics: &mut super::PhysicsWorld,
    model: &RobotModel,
    base: Base,
    hooks: ActiveHooks,
) -> Vec<RigidBodyHandle> {
    let skin = model.contact.margin as f32;
    let friction = model.contact.friction as f32;
    // A hinge's parent always comes before its child.
    let mut link_pose = vec![nalgebra::Isometry3::identity(); model.links.len()];
    link_pose[0] = nalgebra::Isometry3::translation(
        model.start_position.x,
        model.start_position.y,
        model.start_position.z,
    );
    for h in &model.hinges {
        link_pose[h.child] = link_pose[h.parent] * h.origin;
    }
    let mut links = Vec::with_capacity(model.links.len());
    for (i, (link, pose)) in model.links.iter().zip(&link_pose).enumerate() {
        let body_type = if i == 0 && base == Base::Fixed {
            RigidBodyType::Fixed
        } else {
            RigidBodyType::Dynamic
        };
        let body = RigidBodyBuilder::new(body_type)
            .pose(Pose::from_parts(
                vec3(&pose.translation.vector),
                rot3(&pose.rotation),
            ))
            .additional_mass_properties(mass_properties(&link.inertial))
            .can_sleep(false)
            .ccd_enabled(false)
            .build();
        let handle = physics.bodies.insert(body);
        for shape in &link.shapes {
            let collider = shape_collider(shape)
                .active_hooks(hooks)
                .density(0.0) // the link's mass comes from its inertial
                .friction(friction)
                .contact_skin(skin)
                .collision_groups(InteractionGroups::new(
                    ROBOT_GROUP,
                    SCENE_GROUP,
                    InteractionTestMode::And,
                ))
                .build();
            physics
                .colliders
                .insert_with_parent(collider, handle, &mut physics.bodies);
        }
        links.push(handle);
    }
    links
}

/// The multibody's kinematics, Coriolis mode, damping and armature (the
/// model's, where Rapier has defaults of its own); its handle and the
/// hinges' handles.
fn tune_multibody(
    physics: &mut super::PhysicsWorld,
    model: &RobotModel,
    config: &PhysicsConfig,
    base: Base,
    links: &[RigidBodyHandle],
) -> (MultibodyIndex, Vec<HingeHandles>) {
    let multibody = physics
        .multibody_joints
        .rigid_body_link(links[0])
        .expect("the root belongs to the multibody")
        .multibody;
    let link_ids: Vec<usize> = model
        .hinges
        .iter()
        .map(|h| {
            physics
                .multibody_joints
                .rigid_body_link(links[h.child])
                .expect("linked")
                .id
        })
        .collect();
    let mb = physics
        .multibody_joints
        .get_multibody_mut(multibody)
        .expect("just built");
    mb.forward_kinematics(&physics.bodies, true);
    // The mujoco solver reads the free accelerations as (M + h·damping)⁻¹ f:
    // Coriolis forces explicit, as MuJoCo's Euler takes them.
    mb.set_explicit_coriolis(config.explicit_coriolis || config.solver == Solver::Mujoco);
    // Rapier gives a free root 0.1 angular damping by default; MuJoCo's
    // free joint has the model's (0 for the Ant).
    let root_dofs = if base == Base::Free { 6 } else { 0 };
    for dof in 0..root_dofs {
        mb.damping_mut()[dof] = model.root_damping as f32;
        mb.armature_mut()[dof] = model.root_armature as f32;
    }
    let mut hinges = Vec::with_capacity(model.hinges.len());
    for (h, &link_id) in model.hinges.iter().zip(&link_ids) {
        let dof = mb.link(link_id).expect("linked").assembly_id();
        mb.damping_mut()[dof] = h.damping as f32;
        mb.armature_mut()[dof] = h.armature as f32;
        hinges.push(HingeHandles {
            parent: links[h.parent],
            child: links[h.child],
            link_id,
            dof,
            axis: vec3(&h.axis),
        });
    }
    (multibody, hinges)
}

/// Rapier's stepping parameters for `config`.
fn integration_parameters(config: &PhysicsConfig) -> IntegrationParameters {
    let softness = SpringCoefficients::new(
        config.contact_frequency as f32,
        config.contact_damping_ratio as f32,
    );
    IntegrationParameters {
        dt: config.timestep as f32,
        num_solver_iterations: config.solver_iterations,
        // No CCD: the robot is slow next to its size.
        max_ccd_substeps: 0,
        contact_softness: softness,
        static_contact_softness: softness,
        // MuJoCo's condim 3 has sliding friction only: Coulomb per contact
        // point, not Rapier's default manifold friction with a twist term.
        friction_model: FrictionModel::Coulomb,
        ..IntegrationParameters::default()
    }
}

/// Mass properties of a link's inertial, for Rapier.
fn mass_properties(inertial: &crate::sim::robot::Inertial) -> MassProperties {
    let i = inertial.inertia.map(|x| x as f32);
    let columns = [i.column(0), i.column(1), i.column(2)];
    let matrix = Matrix::from_cols(
        Vector::new(columns[0][0], columns[0][1], columns[0][2]),
        Vector::new(columns[1][0], columns[1][1], columns[1][2]),
        Vector::new(columns[2][0], columns[2][1], columns[2][2]),
    );
    MassProperties::with_inertia_matrix(vec3(&inertial.com), inertial.mass as f32, matrix)
}

/// A collider builder for one robot shape, in its link's frame.
fn shape_collider(shape: &Shape) -> ColliderBuilder {
    match shape {
        Shape::Sphere { center, radius } => {
            ColliderBuilder::ball(*radius as f32).translation(vec3(center))
        }
        Shape::Capsule { a, b, radius } => {
            ColliderBuilder::capsule_from_endpoints(vec3(a), vec3(b), *radius as f32)
        }
        Shape::Box { pose, half_extents } => {
            let h = vec3(half_extents);
            ColliderBuilder::cuboid(h.x, h.y, h.z).position(Pose::from_parts(
                vec3(&pose.translation.vector),
                rot3(&pose.rotation),
            ))
        }
    }
}

/// A hinge as a Rapier multibody joint: its local x axis is the hinge axis,
/// so the joint's angular coordinate 0 (`AngX`) is the hinge angle.
fn hinge_joint(h: &crate::sim::robot::Hinge) -> GenericJoint {
    let onto_axis = x_onto(vec3(&h.axis));
    let frame1 = Pose::from_parts(
        vec3(&h.origin.translation.vector),
        rot3(&h.origin.rotation) * onto_axis,
    );
    GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
        .local_frame1(frame1)
        .local_frame2(Pose::from_rotation(onto_axis))
        .limits(JointAxis::AngX, [h.lower as f32, h.upper as f32])
        .contacts_enabled(false)
        .build()
}
