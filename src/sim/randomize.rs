//! Domain randomisation: each training episode's robot and physics drawn
//! around the nominal ones, so that a policy cannot lean on one engine's
//! exact contacts (what a transfer to MuJoCo or hardware punishes).
//!
//! Off (all zero) by default; evaluation episodes always use the nominal
//! physics ([`crate::env::Scenario::env`]).

use rand::{RngExt, rngs::Xoshiro256PlusPlus};
use serde::{Deserialize, Serialize};

use crate::field_error::FieldError;
use crate::sim::physics::PhysicsConfig;
use crate::sim::robot::RobotModel;

/// The most solver iterations an episode may draw.
const MAX_SOLVER_ITERATIONS: usize = 16;
/// The most substeps per physics step an episode may draw.
const MAX_SUBSTEPS: usize = 8;

/// How far each episode's physics may stray from the nominal one.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Randomization {
    /// Friction (robot and scene) × U(1 − f, 1 + f); f in [0, 1).
    pub friction: f64,
    /// Contact stiffness (Hz) and damping ratio, each × exp(U(−c, c)); c in
    /// [0, 3]: 0.69 spans half to twice the nominal softness.
    pub contact: f64,
    /// Each link's mass and inertia × U(1 − m, 1 + m); m in [0, 1).
    pub mass: f64,
    /// Solver iterations drawn uniformly from the nominal count up to this
    /// (0: off; at most 16). One iteration solves contacts and joint limits
    /// loosely, and a policy trained only there can lean on it: more
    /// iterations (or MuJoCo's exact solve) cost the committed Flagrun
    /// walker 12-22% of its progress.
    pub solver_iterations: usize,
    /// Each physics step split into k substeps, k uniform in 1..=this (0:
    /// off; at most 8): timestep / k, frame_skip × k, the same 0.1 s env
    /// step. Finer stepping also costs the walker progress (13% at k = 2).
    pub substeps: usize,
}

impl Randomization {
    pub fn is_off(&self) -> bool {
        *self == Randomization::default()
    }

    /// Checks each range; the error names the field.
    pub fn validate(&self) -> Result<(), FieldError> {
        let check = |field: &'static str, v: f64, max: f64, closed: bool| {
            let inside = v.is_finite() && v >= 0.0 && (v < max || (closed && v == max));
            if inside {
                Ok(())
            } else {
                let bracket = if closed { "]" } else { ")" };
                Err(FieldError {
                    field,
                    message: format!("must be in [0, {max}{bracket}, got {v}"),
                })
            }
        };
        check("randomize.friction", self.friction, 1.0, false)?;
        check("randomize.contact", self.contact, 3.0, true)?;
        check("randomize.mass", self.mass, 1.0, false)?;
        let at_most = |field: &'static str, n: usize, max: usize| {
            if n <= max {
                Ok(())
            } else {
                Err(FieldError {
                    field,
                    message: format!("must be at most {max} (0: off), got {n}"),
                })
            }
        };
        at_most("randomize.substeps", self.substeps, MAX_SUBSTEPS)?;
        at_most(
            "randomize.solver_iterations",
            self.solver_iterations,
            MAX_SOLVER_ITERATIONS,
        )
    }

    /// One episode's robot and physics, drawn from `rng`.
    pub fn draw(
        &self,
        rng: &mut Xoshiro256PlusPlus,
        robot: &RobotModel,
        physics: &PhysicsConfig,
    ) -> (RobotModel, PhysicsConfig) {
        let (mut robot, mut physics) = (robot.clone(), physics.clone());
        let mut around = |half_width: f64| {
            if half_width > 0.0 {
                1.0 + rng.random_range(-half_width..half_width)
            } else {
                1.0
            }
        };
        robot.contact.friction *= around(self.friction);
        for link in &mut robot.links {
            let s = around(self.mass);
            link.inertial.mass *= s;
            link.inertial.inertia *= s;
        }
        if self.contact > 0.0 {
            physics.contact_frequency *= rng.random_range(-self.contact..self.contact).exp();
            physics.contact_damping_ratio *= rng.random_range(-self.contact..self.contact).exp();
        }
        if self.solver_iterations > physics.solver_iterations {
            physics.solver_iterations =
                rng.random_range(physics.solver_iterations..=self.solver_iterations);
        }
        if self.substeps > 1 {
            let k = rng.random_range(1..=self.substeps);
            physics.timestep /= k as f64;
            physics.frame_skip *= k;
        }
        (robot, physics)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn draws_stay_in_their_ranges_and_off_changes_nothing() {
        let robot = RobotModel::ant().unwrap();
        let physics = PhysicsConfig::default();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let (off_robot, off_physics) = Randomization::default().draw(&mut rng, &robot, &physics);
        assert_eq!(off_physics, physics);
        assert_eq!(off_robot.contact.friction, robot.contact.friction);
        let masses = |r: &RobotModel| {
            r.links
                .iter()
                .map(|l| l.inertial.clone())
                .collect::<Vec<_>>()
        };
        assert_eq!(masses(&off_robot), masses(&robot));

        let r = Randomization {
            friction: 0.3,
            contact: 0.7,
            mass: 0.1,
            solver_iterations: 4,
            substeps: 2,
        };
        let mut substeps = [0; 3];
        let mut frequencies = Vec::new();
        let mut iterations = [0; 5];
        for _ in 0..200 {
            let (rb, ph) = r.draw(&mut rng, &robot, &physics);
            let f = rb.contact.friction / robot.contact.friction;
            assert!((0.7..1.3).contains(&f), "{f}");
            for (a, b) in rb.links.iter().zip(&robot.links) {
                let s = a.inertial.mass / b.inertial.mass;
                assert!((0.9..1.1).contains(&s), "{s}");
                let i = a.inertial.inertia[(0, 0)] / b.inertial.inertia[(0, 0)];
                assert!((i - s).abs() < 1e-12, "inertia scales with mass");
            }
            let c = ph.contact_frequency / physics.contact_frequency;
            assert!((-0.7..0.7).contains(&c.ln()), "{c}");
            assert_eq!(ph.validate(), Ok(()));
            frequencies.push(c);
            iterations[ph.solver_iterations] += 1;
            substeps[ph.frame_skip / physics.frame_skip] += 1;
            let env_step = ph.timestep * ph.frame_skip as f64;
            assert!((env_step - 0.1).abs() < 1e-12, "{env_step}");
        }
        assert!(substeps[1] > 50 && substeps[2] > 50, "{substeps:?}");
        assert_eq!(iterations[0], 0);
        assert!(
            iterations[1..].iter().all(|&n| n > 20),
            "1 to 4: {iterations:?}"
        );
        let (lo, hi) = frequencies
            .iter()
            .fold((f64::MAX, f64::MIN), |(l, h), &c| (l.min(c), h.max(c)));
        assert!(
            lo < 0.6 && hi > 1.7,
            "the draws spread over the range: {lo}..{hi}"
        );
    }

    #[test]
    fn bad_ranges_are_named() {
        let bad = |r: Randomization| r.validate().unwrap_err().field;
        let d = Randomization::default;
        assert_eq!(d().validate(), Ok(()));
        assert_eq!(
            bad(Randomization {
                friction: 1.0,
                ..d()
            }),
            "randomize.friction"
        );
        assert_eq!(
            bad(Randomization {
                contact: f64::NAN,
                ..d()
            }),
            "randomize.contact"
        );
        assert_eq!(bad(Randomization { mass: -0.1, ..d() }), "randomize.mass");
        assert_eq!(
            bad(Randomization {
                solver_iterations: 17,
                ..d()
            }),
            "randomize.solver_iterations"
        );
        assert_eq!(
            bad(Randomization { substeps: 9, ..d() }),
            "randomize.substeps"
        );
    }
}
