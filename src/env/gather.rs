//! Ant Gather: eat the apples, avoid the bombs.
//!
//! **Scene** (`scenes/ant_gather.toml`): an open square [−12, 12]² ringed by
//! walls; 8 apples and 8 bombs placed uniformly in [−10, 10]², rejected
//! within 2 m of the start, new each episode.
//!
//! **Action** (8): torques in actuator order hip_4, ankle_4, hip_1,
//! ankle_1, hip_2, ankle_2, hip_3, ankle_3, each clamped to ±30 N m.
//!
//! **Observation** (50):
//!
//! | index  | meaning                                                  |
//! |--------|----------------------------------------------------------|
//! | 0..3   | torso x, y, z (m)                                        |
//! | 3..7   | torso quaternion w, x, y, z                              |
//! | 7..15  | hip_1, ankle_1, hip_2, ankle_2, hip_3, ankle_3, hip_4, ankle_4 (rad) |
//! | 15..18 | torso linear velocity, world frame, clamped ±10          |
//! | 18..21 | torso angular velocity, torso frame, clamped ±10         |
//! | 21..29 | joint rates in the order of 7..15, clamped ±10           |
//! | 29..39 | apple sensor bins 0..10 ([`crate::sim::sensors`])             |
//! | 39..49 | bomb sensor bins 0..10                                   |
//! | 49     | t · 0.001 (t = env steps since reset)                    |
//!
//! Sensor bin b covers headings [−π + b·36°, −π + (b+1)·36°) relative to the
//! torso's yaw (bin 5 starts straight ahead, counter-clockwise is positive);
//! each reads 1 − d²/8² for the nearest object of its kind in it, 0 if none.
//!
//! **Reward** each step: +1 per apple and −1 per bomb whose centre comes
//! within 1 m of the torso centre (the object is removed), plus
//! `dying_penalty` (0) on the step the ant falls.
//!
//! **Start**: torso at (0, 0, 0.75), joints 0 (HIRO's noise optional).
//!
//! **Termination**: the state is not finite, the physics blows up
//! (`info.failed`), or the torso height leaves [0.2, 1.0]. Episodes are
//! truncated at 500 steps by [`super::TimeLimit`]. The evaluation score is
//! apples − bombs at the end (`info.apples`, `info.bombs`); the authors'
//! score, `info.best_total`, is the best running total over the episode.

use rand::{RngExt, SeedableRng, rngs::Xoshiro256PlusPlus};
use rapier3d::parry::query::{Ray, RayCast};
use rapier3d::parry::shape::Cuboid;
use rapier3d::prelude::{Pose, Vector};

use super::TimeLimit;
use super::body::{AntBody, Embodied, body_queries};
use super::scene_entry::{SceneEntry, plural};
use super::{Env, Info, Step, distance_2d};
use crate::sim::physics::PhysicsConfig;
use crate::sim::robot::RobotModel;
use crate::sim::scene::{GatherScene, Scene};
use crate::sim::sensors;

/// An apple or a bomb.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Object {
    pub position: [f64; 2],
    pub apple: bool,
    /// The step at which it was eaten, if it was.
    pub eaten_at: Option<u64>,
}

pub struct AntGather {
    scene: GatherScene,
    body: AntBody,
    objects: Vec<Object>,
    /// The walls as parry shapes, for sensor occlusion.
    wall_shapes: Vec<(Pose, Cuboid)>,
    t: u64,
    apples: u32,
    bombs: u32,
    /// The best running total of apples − bombs this episode.
    best_total: i64,
    obs: Vec<f32>,
}

/// The scene's entry in the registry ([`super::scenes`]).
pub const SCENE: SceneEntry = SceneEntry {
    name: "gather",
    kind: "gather",
    file: "scenes/ant_gather.toml",
    text: crate::sim::scene::GATHER_TOML,
    title: "Ant Gather",
    gym_id: "shes/AntGather-v0",
    score_meaning: "apples - bombs",
    parse: |text| toml::from_str(text).map(Scene::Gather),
    env: |scene, robot, physics, randomize, _| {
        let Scene::Gather(g) = scene else {
            unreachable!("the registry hands each entry its own kind")
        };
        let env = AntGather::new(g.clone(), robot, physics).with_randomization(randomize);
        Box::new(TimeLimit::new(env, g.episode_steps))
    },
    score: |last| f64::from(last.apples) - f64::from(last.bombs),
    score_best: |last| Some(last.best_total as f64),
    directions: |scene| match scene {
        Scene::Gather(g) => g.sensors.bins,
        _ => 8,
    },
    target_radius: |_| None,
    describe: |s| {
        let (apples, bombs) = (plural(s.eaten[0], "apple"), plural(s.eaten[1], "bomb"));
        format!("{apples}, {bombs}")
    },
};

impl AntGather {
    pub fn new(scene: GatherScene, robot: RobotModel, physics: PhysicsConfig) -> AntGather {
        let walls = scene.arena.walls();
        let wall_shapes = walls
            .iter()
            .map(|w| {
                let [x, y, z] = w.center.map(|c| c as f32);
                let [hx, hy, hz] = w.half_extents.map(|h| h as f32);
                (
                    Pose::from_translation(Vector::new(x, y, z)),
                    Cuboid::new(Vector::new(hx, hy, hz)),
                )
            })
            .collect();
        let body = AntBody::new(robot, physics, walls);
        let obs_size = body.obs_size() + 2 * scene.sensors.bins + 1;
        let mut env = AntGather {
            objects: Vec::with_capacity(scene.objects.apples + scene.objects.bombs),
            scene,
            body,
            wall_shapes,
            t: 0,
            apples: 0,
            bombs: 0,
            best_total: 0,
            obs: vec![0.0; obs_size],
        };
        env.observe();
        env
    }

    /// Places the episode's objects: uniform in the spawn square, rejected
    /// near the start.
    fn place_objects(&mut self, rng: &mut Xoshiro256PlusPlus) {
        let o = &self.scene.objects;
        let start = [self.scene.start.position[0], self.scene.start.position[1]];
        self.objects.clear();
        for k in 0..o.apples + o.bombs {
            let position = loop {
                let p = [
                    rng.random_range(-o.spawn_half_size..o.spawn_half_size),
                    rng.random_range(-o.spawn_half_size..o.spawn_half_size),
                ];
                if distance_2d(p, start) >= o.min_start_distance {
                    break p;
                }
            };
            self.objects.push(Object {
                position,
                apple: k < o.apples,
                eaten_at: None,
            });
        }
    }

    /// Writes the observation from the current state.
    pub fn observe(&mut self) {
        let n = self.body.obs_size();
        let bins = self.scene.sensors.bins;
        let (torso, yaw) = self.body.torso();
        let origin = [torso[0], torso[1]];
        self.body.write_obs(&mut self.obs[..n]);
        let (apple_bins, rest) = self.obs[n..].split_at_mut(bins);
        let (bomb_bins, time) = rest.split_at_mut(bins);
        let walls = &self.wall_shapes;
        let visible = |p: [f64; 2]| line_of_sight(walls, origin, p, torso[2]);
        for (out, apple) in [(apple_bins, true), (bomb_bins, false)] {
            let seen = self
                .objects
                .iter()
                .filter(|o| o.apple == apple && o.eaten_at.is_none())
                .map(|o| o.position);
            sensors::sense(&self.scene.sensors, origin, yaw, seen, visible, out);
        }
        time[0] = self.t as f32 * 0.001;
    }

    fn info(&self) -> Info {
        let (torso, yaw) = self.body.torso();
        Info {
            t: self.t,
            torso,
            yaw,
            apples: self.apples,
            bombs: self.bombs,
            best_total: self.best_total,
            ..Info::default()
        }
    }
}

impl Embodied for AntGather {
    fn body_mut(&mut self) -> &mut AntBody {
        &mut self.body
    }
}

impl Env for AntGather {
    body_queries!();

    /// The objects of this episode (eaten ones keep their place, marked).
    fn objects(&self) -> &[Object] {
        &self.objects
    }

    /// The robot's, the sensors in [0, 1], then the time (≥ 0).
    fn obs_bounds(&self) -> Vec<(f32, f32)> {
        let mut bounds = self.body.obs_bounds();
        bounds.extend(std::iter::repeat_n((0.0, 1.0), 2 * self.scene.sensors.bins));
        bounds.push((0.0, f32::INFINITY));
        bounds
    }

    fn robot_obs(&self) -> std::ops::Range<usize> {
        0..self.body.obs_size()
    }

    fn reset(&mut self, seed: u64) -> &[f32] {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        self.place_objects(&mut rng);
        self.body.reset(&self.scene.start, &mut rng);
        self.t = 0;
        self.apples = 0;
        self.bombs = 0;
        self.best_total = 0;
        self.observe();
        &self.obs
    }

    fn step(&mut self, action: &[f64]) -> Step<'_> {
        let failed = self.body.step(action).is_err() || !self.body.is_finite();
        self.t += 1;
        let (torso, _) = self.body.torso();
        let mut reward = 0.0;
        if !failed {
            let catch = self.scene.objects.catch_radius;
            for o in self.objects.iter_mut().filter(|o| o.eaten_at.is_none()) {
                if distance_2d(o.position, [torso[0], torso[1]]) < catch {
                    o.eaten_at = Some(self.t);
                    if o.apple {
                        self.apples += 1;
                        reward += 1.0;
                    } else {
                        self.bombs += 1;
                        reward -= 1.0;
                    }
                }
            }
            let total = i64::from(self.apples) - i64::from(self.bombs);
            self.best_total = self.best_total.max(total);
        }
        let term = &self.scene.termination;
        let fell = !(term.min_z..=term.max_z).contains(&torso[2]);
        let terminated = failed || fell;
        if fell && !failed {
            reward += term.dying_penalty;
        }
        self.observe();
        let mut info = self.info();
        info.failed = failed;
        Step {
            obs: &self.obs,
            reward,
            terminated,
            truncated: false,
            info,
        }
    }
}

/// Whether the straight line from `from` to `to` at height `z` misses every
/// wall.
fn line_of_sight(walls: &[(Pose, Cuboid)], from: [f64; 2], to: [f64; 2], z: f64) -> bool {
    let d = [to[0] - from[0], to[1] - from[1]];
    let length = (d[0] * d[0] + d[1] * d[1]).sqrt();
    if length == 0.0 {
        return true;
    }
    let ray = Ray::new(
        Vector::new(from[0] as f32, from[1] as f32, z as f32),
        Vector::new((d[0] / length) as f32, (d[1] / length) as f32, 0.0),
    );
    walls
        .iter()
        .all(|(pose, cuboid)| cuboid.cast_ray(pose, &ray, length as f32, true).is_none())
}
