//! The Ant's part of every scene's observation and reset.

use rand::{RngExt, rngs::Xoshiro256PlusPlus};

use crate::rng::standard_normal;
use crate::sim::physics::{Base, LinkPose, PhysicsConfig, PhysicsError, StaticBox, World};
use crate::sim::randomize::Randomization;
use crate::sim::robot::RobotModel;
use crate::sim::scene::Start;

/// Why a state cannot be set.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StateError {
    #[error("{name} has {got} values, not {expected}")]
    Length {
        name: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("{name}[{index}] is not a finite number")]
    NotFinite { name: &'static str, index: usize },
    #[error("qpos[3..7], the root quaternion, has norm {norm}, not 1")]
    NotUnitQuaternion { norm: f64 },
}

/// Joint velocities in observations are clamped to ±10, as in the reference.
pub const QVEL_CLAMP: f64 = 10.0;

/// The robot in a scene's walls, with its state buffers.
pub struct AntBody {
    robot: RobotModel,
    physics: PhysicsConfig,
    /// How far each episode's robot and physics are drawn from the nominal
    /// ones (off unless set: evaluation never randomises).
    randomize: Randomization,
    walls: Vec<StaticBox>,
    world: World,
    pub qpos: Vec<f64>,
    pub qvel: Vec<f64>,
}

/// An env that walks one [`AntBody`] (every built-in scene's).
pub trait Embodied: Sized {
    fn body_mut(&mut self) -> &mut AntBody;

    /// Each training episode's robot and physics drawn from `randomize`.
    fn with_randomization(mut self, randomize: Randomization) -> Self {
        self.body_mut().set_randomization(randomize);
        self
    }
}

/// The [`Env`](super::Env) queries that an env with its [`AntBody`] in
/// `self.body` and its observation buffer in `self.obs` answers from them:
/// `obs_size`, `action_size`, `torso_pose` and `push_link_poses`.
macro_rules! body_queries {
    () => {
        fn obs_size(&self) -> usize {
            self.obs.len()
        }
        fn action_size(&self) -> usize {
            self.body.num_controls()
        }
        fn torso_pose(&self) -> ([f64; 3], f64) {
            self.body.torso()
        }
        fn push_link_poses(&self, out: &mut Vec<$crate::sim::physics::LinkPose>) {
            self.body.push_link_poses(out);
        }
        fn state(&self) -> $crate::sim::physics::State {
            $crate::sim::physics::State {
                qpos: self.body.qpos.clone(),
                qvel: self.body.qvel.clone(),
            }
        }
        fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<(), $crate::env::StateError> {
            self.body.set_state(qpos, qvel)
        }
    };
}
pub(crate) use body_queries;

impl AntBody {
    pub fn new(robot: RobotModel, physics: PhysicsConfig, walls: Vec<StaticBox>) -> AntBody {
        let world = World::with_walls(&robot, &physics, Base::Free, &walls);
        AntBody {
            qpos: robot.reference_qpos(),
            qvel: vec![0.0; robot.nv()],
            robot,
            physics,
            randomize: Randomization::default(),
            walls,
            world,
        }
    }

    /// Draws each episode's robot and physics from `randomize` at reset.
    pub fn set_randomization(&mut self, randomize: Randomization) {
        self.randomize = randomize;
    }

    /// Size of [`AntBody::write_obs`]'s output: qpos then clamped qvel.
    pub fn obs_size(&self) -> usize {
        self.robot.nq() + self.robot.nv()
    }

    pub fn num_controls(&self) -> usize {
        self.robot.actuators.len()
    }

    /// A fresh world at the scene's start pose (hinges 0), its robot and
    /// physics drawn from the randomisation when that is on; with
    /// `reset_noise`, HIRO's: qpos + U(−0.1, 0.1), qvel + N(0, 0.1).
    pub fn reset(&mut self, start: &Start, rng: &mut Xoshiro256PlusPlus) {
        let randomize = &self.randomize;
        self.world = if randomize.is_off() {
            World::with_walls(&self.robot, &self.physics, Base::Free, &self.walls)
        } else {
            let (robot, physics) = randomize.draw(rng, &self.robot, &self.physics);
            World::with_walls(&robot, &physics, Base::Free, &self.walls)
        };
        let mut qpos = self.robot.reference_qpos();
        qpos[..3].copy_from_slice(&start.position);
        let mut qvel = vec![0.0; self.robot.nv()];
        if start.reset_noise {
            for q in &mut qpos {
                *q += rng.random_range(-0.1..0.1);
            }
            for v in &mut qvel {
                *v += 0.1 * f64::from(standard_normal(rng));
            }
        }
        self.world
            .set_state(&qpos, &qvel)
            .expect("sizes from the model");
        self.read_state();
    }

    /// Puts the robot in `qpos`, `qvel`, checked first: the lengths, every
    /// value finite, the root quaternion unit (to 1e-6).
    pub fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<(), StateError> {
        for (name, values, expected) in [
            ("qpos", qpos, self.robot.nq()),
            ("qvel", qvel, self.robot.nv()),
        ] {
            if values.len() != expected {
                return Err(StateError::Length {
                    name,
                    expected,
                    got: values.len(),
                });
            }
            if let Some(index) = values.iter().position(|v| !v.is_finite()) {
                return Err(StateError::NotFinite { name, index });
            }
        }
        let norm = qpos[3..7].iter().map(|q| q * q).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > 1e-6 {
            return Err(StateError::NotUnitQuaternion { norm });
        }
        self.world
            .set_state(qpos, qvel)
            .expect("lengths checked above");
        self.read_state();
        Ok(())
    }

    pub fn step(&mut self, action: &[f64]) -> Result<(), PhysicsError> {
        let result = self.world.step(action);
        self.read_state();
        result
    }

    fn read_state(&mut self) {
        self.world.write_qpos(&mut self.qpos);
        self.world.write_qvel(&mut self.qvel);
    }

    /// Torso position and yaw.
    pub fn torso(&self) -> ([f64; 3], f64) {
        self.world.root_pose_2d()
    }

    /// Appends every link's pose (for a 3D replay).
    pub fn push_link_poses(&self, out: &mut Vec<LinkPose>) {
        self.world.push_link_poses(out);
    }

    /// qpos, then qvel clamped to ±10, as f32.
    pub fn write_obs(&self, out: &mut [f32]) {
        let (q, v) = out.split_at_mut(self.qpos.len());
        for (o, x) in q.iter_mut().zip(&self.qpos) {
            *o = *x as f32;
        }
        for (o, x) in v.iter_mut().zip(&self.qvel) {
            *o = x.clamp(-QVEL_CLAMP, QVEL_CLAMP) as f32;
        }
    }

    /// The bounds of [`AntBody::write_obs`]'s values: the free joint's
    /// quaternion in [−1, 1], the velocities as clamped, the rest unbounded.
    pub fn obs_bounds(&self) -> Vec<(f32, f32)> {
        let v = QVEL_CLAMP as f32;
        let mut bounds = vec![super::UNBOUNDED; self.robot.nq()];
        for b in &mut bounds[3..7] {
            *b = (-1.0, 1.0);
        }
        bounds.extend(std::iter::repeat_n((-v, v), self.robot.nv()));
        bounds
    }

    pub fn walls(&self) -> &[StaticBox] {
        &self.walls
    }

    pub fn is_finite(&self) -> bool {
        self.qpos.iter().chain(&self.qvel).all(|x| x.is_finite())
    }
}
