//! The robot description: what the built-in Ant is, that its inertials are
//! those of its shapes at density 5, and that bad files give errors naming
//! the file and the field.

use rapier3d::prelude::{MassProperties, SharedShape};
use shes::sim::robot::{RobotError, RobotModel, Shape};

const URDF: &str = shes::sim::robot::ANT_URDF;
const PARAMS: &str = shes::sim::robot::ANT_PARAMS;

fn load(urdf: &str, params: &str) -> Result<RobotModel, RobotError> {
    RobotModel::from_strs(urdf, "test.urdf", params, "test.toml")
}

#[test]
fn the_ant_has_mujocos_layout() {
    let ant = RobotModel::ant().unwrap();
    let hinges: Vec<&str> = ant.hinges.iter().map(|h| h.name.as_str()).collect();
    assert_eq!(
        hinges,
        [
            "hip_1", "ankle_1", "hip_2", "ankle_2", "hip_3", "ankle_3", "hip_4", "ankle_4"
        ]
    );
    let actuators: Vec<&str> = ant
        .actuators
        .iter()
        .map(|a| ant.hinges[a.hinge].name.as_str())
        .collect();
    assert_eq!(
        actuators,
        [
            "hip_4", "ankle_4", "hip_1", "ankle_1", "hip_2", "ankle_2", "hip_3", "ankle_3"
        ]
    );
    assert_eq!((ant.nq(), ant.nv()), (15, 14));
    // Torso + 4 upper + 4 lower legs; the aux links are welded into the torso.
    assert_eq!(ant.links.len(), 9);
    assert_eq!(ant.links[0].shapes.len(), 5);
    for a in &ant.actuators {
        assert_eq!((a.gear, a.ctrl_range), (1.0, [-30.0, 30.0]));
    }
    for h in &ant.hinges {
        assert_eq!((h.armature, h.damping), (1.0, 1.0));
    }
    assert_eq!((ant.root_armature, ant.root_damping), (0.0, 0.0));
    let deg = |d: f64| d.to_radians();
    let ankle_1 = &ant.hinges[1];
    assert!((ankle_1.lower - deg(30.0)).abs() < 1e-8 && (ankle_1.upper - deg(70.0)).abs() < 1e-8);
    let s = std::f64::consts::FRAC_1_SQRT_2;
    assert!((ankle_1.axis - nalgebra::Vector3::new(-s, s, 0.0)).norm() < 1e-8);
    assert_eq!(
        ant.reference_qpos()[..7],
        [0.0, 0.0, 0.75, 1.0, 0.0, 0.0, 0.0]
    );
}

/// The URDF's written inertials equal the mass properties Rapier computes
/// from the collision shapes at density 5 (MuJoCo's inertiafromgeom).
#[test]
fn inertials_are_the_shapes_at_density_5() {
    let ant = RobotModel::ant().unwrap();
    for link in &ant.links {
        let mut sum: Option<MassProperties> = None;
        for shape in &link.shapes {
            let mp = match shape {
                Shape::Sphere { center, radius } => {
                    let c = rapier3d::math::Vector::new(
                        center.x as f32,
                        center.y as f32,
                        center.z as f32,
                    );
                    SharedShape::ball(*radius as f32)
                        .mass_properties(5.0)
                        .transform_by(&rapier3d::math::Pose::from_translation(c))
                }
                Shape::Capsule { a, b, radius } => {
                    let v = |p: &nalgebra::Vector3<f64>| {
                        rapier3d::math::Vector::new(p.x as f32, p.y as f32, p.z as f32)
                    };
                    SharedShape::capsule(v(a), v(b), *radius as f32).mass_properties(5.0)
                }
                Shape::Box { .. } => unreachable!("the ant has no boxes"),
            };
            sum = Some(match sum {
                Some(s) => s + mp,
                None => mp,
            });
        }
        let expected = sum.expect("every ant link has shapes");
        let got = &link.inertial;
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs().max(1e-12);
        assert!(
            rel(got.mass, f64::from(expected.mass())) < 1e-5,
            "{}: mass {} vs {}",
            link.name,
            got.mass,
            expected.mass()
        );
        let com = expected.local_com;
        assert!(
            (got.com - nalgebra::Vector3::new(com.x as f64, com.y as f64, com.z as f64)).norm()
                < 1e-6,
            "{}: com",
            link.name
        );
        let m = expected.reconstruct_inertia_matrix();
        let scale = got.inertia.abs().max();
        for r in 0..3 {
            for c in 0..3 {
                let e = f64::from(m.col(c)[r]);
                assert!(
                    (got.inertia[(r, c)] - e).abs() < 1e-4 * scale,
                    "{}: inertia[{r}][{c}] {} vs {e}",
                    link.name,
                    got.inertia[(r, c)]
                );
            }
        }
    }
    // The figures quoted in the reference notes.
    let lower = &ant.links[2].inertial;
    assert!(
        (lower.mass - 0.067592).abs() < 1e-5,
        "lower leg mass {}",
        lower.mass
    );
}

fn expect_err(result: Result<RobotModel, RobotError>, needles: &[&str]) {
    let message = match result {
        Ok(_) => panic!("expected an error mentioning {needles:?}"),
        Err(e) => e.to_string(),
    };
    for n in needles {
        assert!(
            message.contains(n),
            "error '{message}' should mention '{n}'"
        );
    }
}

#[test]
fn malformed_files_name_the_file_and_field() {
    expect_err(load("<robot", PARAMS), &["test.urdf"]);
    expect_err(load(URDF, "root_link = "), &["test.toml"]);
    // A joint without limits.
    let no_limit = URDF.replacen(
        r#"<limit lower="-0.523598776" upper="0.523598776" effort="30" velocity="100"/>"#,
        "",
        1,
    );
    assert_ne!(no_limit, URDF);
    expect_err(load(&no_limit, PARAMS), &["test.urdf", "hip_1", "limit"]);
    // A negative radius.
    let bad_radius = URDF.replacen(
        r#"<sphere radius="0.25"/>"#,
        r#"<sphere radius="-0.25"/>"#,
        1,
    );
    expect_err(
        load(&bad_radius, PARAMS),
        &["test.urdf", "torso", "collision"],
    );
    // A non-number.
    let nan_mass = URDF.replacen(
        r#"<mass value="0.327249235"/>"#,
        r#"<mass value="heavy"/>"#,
        1,
    );
    expect_err(load(&nan_mass, PARAMS), &["test.urdf"]);
    // An actuator on a joint that does not exist.
    let bad_actuator = PARAMS.replacen(r#"joint = "hip_4""#, r#"joint = "hip_9""#, 1);
    expect_err(
        load(URDF, &bad_actuator),
        &["test.toml", "actuators[0].joint", "hip_9"],
    );
    // Two actuators on one joint.
    let twice = PARAMS.replacen(r#"joint = "ankle_4""#, r#"joint = "hip_4""#, 1);
    expect_err(load(URDF, &twice), &["test.toml", "actuators[1].joint"]);
    // An unknown key.
    let unknown = PARAMS.replacen("[contact]", "[contact]\nbounciness = 2.0", 1);
    expect_err(load(URDF, &unknown), &["test.toml", "bounciness"]);
    // A root link that is not there.
    let root = PARAMS.replacen(r#"root_link = "torso""#, r#"root_link = "chassis""#, 1);
    expect_err(load(URDF, &root), &["test.toml", "root_link", "chassis"]);
    // A joint to a missing link.
    let orphan = URDF.replacen(r#"<child link="aux_1"/>"#, r#"<child link="aux_9"/>"#, 1);
    expect_err(load(&orphan, PARAMS), &["test.urdf", "aux_9"]);
    // Negative damping.
    let damping = PARAMS.replacen("damping = 1.0", "damping = -1.0", 1);
    expect_err(load(URDF, &damping), &["test.toml", "joint_defaults"]);
}

#[test]
fn files_on_disk_are_named_in_errors() {
    let dir = std::env::temp_dir().join(format!("shes-robot-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let urdf = dir.join("bot.urdf");
    let params = dir.join("bot.toml");
    std::fs::write(&urdf, URDF).unwrap();
    std::fs::write(&params, PARAMS).unwrap();
    assert!(RobotModel::load(&urdf, &params).is_ok());
    std::fs::write(&params, "root_link = 3").unwrap();
    let err = RobotModel::load(&urdf, &params).unwrap_err().to_string();
    assert!(err.contains("bot.toml"), "{err}");
    let err = RobotModel::load(&dir.join("missing.urdf"), &params)
        .unwrap_err()
        .to_string();
    assert!(err.contains("missing.urdf"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
