//! The two scenes as environments: observation layouts, targets, rewards,
//! walls, objects, termination and determinism.

use shes::env::flagrun::AntFlagrun;
use shes::env::gather::AntGather;
use shes::env::goal::{progress, walk_reward};
use shes::env::maze::AntMaze;
use shes::env::{Env, Mode, Scenario};
use shes::sim::physics::{Base, PhysicsConfig, World};
use shes::sim::robot::RobotModel;
use shes::sim::scene::{FLAGRUN_TOML, GATHER_TOML, MAZE_TOML, Scene};

fn ant() -> RobotModel {
    RobotModel::ant().unwrap()
}

fn maze_scene(text: &str) -> shes::sim::scene::MazeScene {
    match shes::env::scenes::parse(text, "test maze").unwrap() {
        Scene::Maze(m) => m,
        _ => unreachable!(),
    }
}

fn gather_scene(text: &str) -> shes::sim::scene::GatherScene {
    match shes::env::scenes::parse(text, "test gather").unwrap() {
        Scene::Gather(g) => g,
        _ => unreachable!(),
    }
}

#[test]
fn an_env_moved_to_another_thread_steps_as_it_does_here() {
    // Workers build envs on one thread and step them on others: nothing in
    // an env may depend on the thread it runs on.
    let rollout = |mut env: Box<dyn Env>| -> Vec<u32> {
        let mut obs = env.reset(3).to_vec();
        for t in 0..30 {
            let action: Vec<f64> = (0..env.action_size())
                .map(|j| (0.3 * t as f64 + j as f64).sin())
                .collect();
            obs = env.step(&action).obs.to_vec();
        }
        obs.iter().map(|x| x.to_bits()).collect()
    };
    for name in ["maze", "gather", "flagrun", "ant"] {
        let make =
            || Scenario::new(shes::env::scenes::load(name).unwrap(), ant()).env(Mode::Training);
        let here = rollout(make());
        let env = make();
        let there = std::thread::spawn(move || rollout(env)).join().unwrap();
        assert_eq!(here, there, "{name}");
    }
}

#[test]
fn maze_observation_layout_and_reward() {
    let mut env = AntMaze::new(
        maze_scene(MAZE_TOML),
        ant(),
        PhysicsConfig::default(),
        Mode::Evaluation,
    );
    let obs = env.reset(5).to_vec();
    assert_eq!(obs.len(), 32);
    assert_eq!(&obs[..7], &[0.0, 0.0, 0.75, 1.0, 0.0, 0.0, 0.0]);
    assert_eq!(obs[29], 0.0);
    assert_eq!(&obs[30..], &[0.0, 0.16]);
    let step = env.step(&[0.0; 8]);
    assert!((step.obs[29] - 0.001).abs() < 1e-9);
    let (x, y) = (f64::from(step.obs[0]), f64::from(step.obs[1]));
    let expected = -(x * x + (y - 16.0).powi(2)).sqrt();
    assert!(
        (step.reward - expected).abs() < 1e-5,
        "{} vs {expected}",
        step.reward
    );
    assert!(!step.terminated && !step.truncated && !step.info.success);
    assert!((step.info.distance + step.reward).abs() < 1e-12);
}

/// Property: over many seeds every training target lies in [-4, 20]^2,
/// outside every wall block and at least the clearance away from it.
#[test]
fn maze_training_targets_are_reachable() {
    use rand::SeedableRng;
    let scene = maze_scene(MAZE_TOML);
    let mut seen_far_arm = false;
    for seed in 0..20_000u64 {
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(seed);
        let [x, y] = AntMaze::sample_target(&scene, &mut rng);
        assert!((-4.0..=20.0).contains(&x) && (-4.0..=20.0).contains(&y));
        assert!(
            scene.distance_to_walls(x, y) > 0.5,
            "seed {seed}: ({x}, {y}) too near a wall"
        );
        // Never in the inner wall block [-4, 12] x [4, 12].
        assert!(
            !((-4.0..=12.0).contains(&x) && (4.0..=12.0).contains(&y)),
            "seed {seed}: ({x}, {y})"
        );
        seen_far_arm |= y > 12.5 && x < 4.0;
    }
    assert!(seen_far_arm, "targets reach the far arm of the U");
    // Resets use the same sampler.
    let mut env = AntMaze::new(scene, ant(), PhysicsConfig::default(), Mode::Training);
    let a = env.reset(1).to_vec();
    let b = env.reset(2).to_vec();
    assert_ne!(&a[30..], &b[30..]);
}

/// Throws the ant at a wall at 6 m/s: every part of it must stay out.
#[test]
fn walls_hold() {
    let model = ant();
    let Scene::Maze(scene) = shes::env::scenes::load("maze").unwrap() else {
        unreachable!()
    };
    let walls = scene.walls();
    // The outer wall on +x has its face at x = 20; the inner block's lower
    // face is at y = 4.
    for (start, velocity, axis, face) in [
        ([18.5, 0.0], [6.0, 0.0], 0, 20.0),
        ([4.0, 2.5], [0.0, 6.0], 1, 4.0),
    ] {
        let mut world = World::with_walls(&model, &PhysicsConfig::default(), Base::Free, &walls);
        let mut q = model.reference_qpos();
        q[..3].copy_from_slice(&[start[0], start[1], 0.6]);
        let mut v = vec![0.0; model.nv()];
        v[..2].copy_from_slice(&velocity);
        world.set_state(&q, &v).unwrap();
        let mut deepest = f64::NEG_INFINITY;
        for _ in 0..30 {
            world.step(&[0.0; 8]).unwrap();
            // The box around all robot shapes overstates a tilted capsule,
            // so this bounds the true penetration from above.
            deepest = deepest.max(world.robot_bounds().1[axis] - face);
        }
        println!("walls: deepest reach past the face {deepest:.3} m (axis {axis})");
        assert!(deepest > -0.1, "the ant must have reached the wall");
        assert!(deepest < 0.05, "the ant went {deepest:.3} m into the wall");
    }
}

#[test]
fn time_limit_truncates() {
    let scene = shes::env::scenes::parse(
        &MAZE_TOML.replace("episode_steps = 500", "episode_steps = 3"),
        "short",
    )
    .unwrap();
    let mut env = Scenario::new(scene.clone(), ant()).env(Mode::Training);
    env.reset(0);
    let flags: Vec<(bool, bool)> = (0..3)
        .map(|_| {
            let s = env.step(&[0.0; 8]);
            (s.terminated, s.truncated)
        })
        .collect();
    assert_eq!(flags, [(false, false), (false, false), (false, true)]);
    env.reset(0);
    assert!(!env.step(&[0.0; 8]).truncated, "reset restarts the clock");
}

#[test]
fn gather_places_objects_away_from_the_start() {
    let mut env = AntGather::new(gather_scene(GATHER_TOML), ant(), PhysicsConfig::default());
    for seed in 0..200 {
        let obs = env.reset(seed).to_vec();
        assert_eq!(obs.len(), 50);
        let objects = env.objects();
        assert_eq!(objects.iter().filter(|o| o.apple).count(), 8);
        assert_eq!(objects.iter().filter(|o| !o.apple).count(), 8);
        for o in objects {
            let [x, y] = o.position;
            assert!(x.abs() <= 10.0 && y.abs() <= 10.0);
            assert!((x * x + y * y).sqrt() >= 2.0);
        }
        // Sensors see something (16 objects within 8 m of some bin), never > 1.
        assert!(obs[29..49].iter().all(|&v| (0.0..=1.0).contains(&v)));
    }
    let a: Vec<[f64; 2]> = {
        env.reset(1);
        env.objects().iter().map(|o| o.position).collect()
    };
    env.reset(2);
    assert_ne!(a[0], env.objects()[0].position);
}

#[test]
fn gather_eats_scores_and_removes() {
    // Every object spawns within 0.5 of the start: all are caught at step 1.
    let text = GATHER_TOML
        .replace("apples = 8", "apples = 3")
        .replace("bombs = 8", "bombs = 1")
        .replace("spawn_half_size = 10.0", "spawn_half_size = 0.5")
        .replace("min_start_distance = 2.0", "min_start_distance = 0.0");
    let mut env = AntGather::new(gather_scene(&text), ant(), PhysicsConfig::default());
    let before = env.reset(3).to_vec();
    assert!(
        before[29..39].iter().any(|&v| v > 0.9),
        "apples sensed next to the torso"
    );
    let step = env.step(&[0.0; 8]);
    assert_eq!(step.reward, 2.0);
    assert_eq!((step.info.apples, step.info.bombs), (3, 1));
    assert!(
        step.obs[29..49].iter().all(|&v| v == 0.0),
        "eaten objects are no longer sensed"
    );
    assert!(env.objects().iter().all(|o| o.eaten_at == Some(1)));
    assert_eq!(env.step(&[0.0; 8]).reward, 0.0, "an object scores once");
}

#[test]
fn gather_ends_when_the_torso_leaves_its_height_band() {
    let text = GATHER_TOML
        .replace("max_z = 1.0", "max_z = 0.7")
        .replace("dying_penalty = 0.0", "dying_penalty = -10.0");
    let mut env = AntGather::new(gather_scene(&text), ant(), PhysicsConfig::default());
    env.reset(0);
    // The torso drops from 0.75 below 0.7 within the first step or two.
    let mut ended = None;
    for k in 0..5 {
        let s = env.step(&[0.0; 8]);
        if s.terminated {
            ended = Some((k, s.reward, s.info.failed));
            break;
        }
    }
    let (k, reward, failed) = ended.expect("terminated");
    assert!(k <= 2 && reward == -10.0 && !failed);
}

#[test]
fn episodes_are_deterministic() {
    let run = |scene: &str| {
        let scene = shes::env::scenes::load(scene).unwrap();
        let mut env = Scenario::new(scene.clone(), ant()).env(Mode::Training);
        let controls = shes::sim::reference::random_controls(&ant(), 50, 9);
        let mut h = shes::hash::Fnv1a::new();
        env.reset(77);
        for c in &controls {
            let s = env.step(c);
            h.f32s(s.obs).f64s(&[s.reward]);
        }
        h.finish()
    };
    for scene in ["maze", "gather"] {
        assert_eq!(run(scene), run(scene), "{scene}");
    }
}

/// `info.best_total`, the authors' Gather score, is the best running total
/// of apples − bombs: it follows the rewards' running sum up and ignores a
/// bomb after the peak.
#[test]
fn gather_best_total_is_the_best_running_total() {
    let scene = gather_scene(
        &GATHER_TOML
            .replace("apples = 8", "apples = 20")
            .replace("bombs = 8", "bombs = 20")
            .replace("spawn_half_size = 10.0", "spawn_half_size = 3.0")
            .replace("min_start_distance = 2.0", "min_start_distance = 0.0")
            .replace("catch_radius = 1.0", "catch_radius = 0.5"),
    );
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/trot.controls.csv"
    ))
    .unwrap();
    let controls = shes::app::trace::parse_controls(&text, "trot", 8).unwrap();
    let mut env = AntGather::new(scene, ant(), PhysicsConfig::default());
    let mut fell_after_peak = 0;
    for seed in 0..12 {
        env.reset(seed);
        let (mut total, mut best) = (0.0f64, 0.0f64);
        let mut last = None;
        for c in &controls {
            let s = env.step(c);
            total += s.reward; // dying_penalty is 0: rewards are eats only
            best = best.max(total);
            assert_eq!(s.info.best_total as f64, best, "seed {seed}");
            assert_eq!(
                f64::from(s.info.apples) - f64::from(s.info.bombs),
                total,
                "seed {seed}"
            );
            last = Some(s.info);
            if s.terminated {
                break;
            }
        }
        let last = last.unwrap();
        if (last.best_total as f64) > f64::from(last.apples) - f64::from(last.bombs) {
            fell_after_peak += 1;
        }
    }
    // Not vacuous: some episodes ate a bomb after their best total.
    assert!(fell_after_peak > 0);
}

fn flagrun() -> AntFlagrun {
    let Scene::Flagrun(scene) = shes::env::scenes::parse(FLAGRUN_TOML, "flagrun").unwrap() else {
        panic!("flagrun")
    };
    AntFlagrun::new(scene, ant(), PhysicsConfig::default())
}

fn trot() -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/trot.controls.csv"
    ))
    .unwrap();
    shes::app::trace::parse_controls(&text, "trot", 8).unwrap()
}

#[test]
fn flagrun_observation_is_a_primitives_input() {
    let mut env = flagrun();
    assert_eq!((env.obs_size(), env.robot_obs()), (32, 3..32));
    let obs = env.reset(4).to_vec();
    let flag = env.targets()[0];
    let d = (flag[0] * flag[0] + flag[1] * flag[1]).sqrt();
    // Placed around the start within the spread square, at least 1 m away.
    assert!(
        flag[0].abs() <= 4.0 && flag[1].abs() <= 4.0 && d >= 1.0,
        "{flag:?}"
    );
    // sin, cos of the bearing (the ant faces +x at reset) and d / 1000.
    let bearing = flag[1].atan2(flag[0]);
    assert!((f64::from(obs[0]) - bearing.sin()).abs() < 1e-5);
    assert!((f64::from(obs[1]) - bearing.cos()).abs() < 1e-5);
    assert!((f64::from(obs[2]) * 1000.0 - d).abs() < 1e-3);
    // Then the robot: qpos from the torso's (0, 0, 0.75), then qvel.
    assert_eq!(&obs[3..6], &[0.0, 0.0, 0.75]);
    assert!(obs[18..].iter().all(|v| *v == 0.0));
}

#[test]
fn flagrun_moves_the_flag_and_counts_progress() {
    let mut env = flagrun();
    let controls = trot();
    for seed in 0..3 {
        env.reset(seed);
        let (mut finished, mut reached, mut hit) = (0.0, 0u32, false);
        let mut flag = env.targets()[0];
        let mut d_c = (flag[0] * flag[0] + flag[1] * flag[1]).sqrt();
        for (t, c) in controls.iter().take(110).enumerate() {
            let s = env.step(c);
            assert!(!s.terminated, "seed {seed} fell at {t}");
            let torso = s.info.torso;
            let d = ((flag[0] - torso[0]).powi(2) + (flag[1] - torso[1]).powi(2)).sqrt();
            assert!(
                (s.reward - walk_reward(d, d_c)).abs() < 1e-12,
                "seed {seed}, step {t}"
            );
            if d < 1.0 && !hit {
                hit = true;
                reached += 1;
            }
            let step = t as u64 + 1;
            // Flags walked towards: one per started 25-step period.
            assert_eq!(
                u64::from(s.info.goals_set),
                step.div_ceil(25),
                "step {step}"
            );
            assert_eq!(s.info.goals_reached, reached);
            if step.is_multiple_of(25) {
                finished += progress(d, d_c);
                assert!((s.info.goal_progress - finished).abs() < 1e-9);
                // The new flag is drawn around where the torso is now.
                let placed = env.targets();
                assert_eq!(placed.len() as u64, step / 25 + 1);
                flag = *placed.last().unwrap();
                d_c = ((flag[0] - torso[0]).powi(2) + (flag[1] - torso[1]).powi(2)).sqrt();
                assert!(d_c >= 1.0 && (flag[0] - torso[0]).abs() <= 4.0);
                hit = false;
            } else {
                assert!((s.info.goal_progress - finished - progress(d, d_c)).abs() < 1e-9);
            }
        }
    }
    // The same seed, the same flags.
    env.reset(1);
    let a = env.targets();
    env.reset(2);
    env.reset(1);
    assert_eq!(a, env.targets());
}

/// The Rust side of the Python package's test that its envs give the Rust
/// numbers: rollouts of every built-in scene under fixed actions, kept in
/// tests/data/env_reference.json (the Python tests replay them and compare
/// every bit). This test fails when the envs move; `SHES_REGENERATE=1 cargo
/// test --release --test env python_reference` rewrites the file.
#[test]
fn python_reference_rollouts_are_current() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/env_reference.json");
    let mut scenes = serde_json::Map::new();
    for name in ["maze", "gather", "flagrun", "ant"] {
        let mut env =
            Scenario::new(shes::env::scenes::load(name).unwrap(), ant()).env(Mode::Training);
        let seed = 7u64;
        let mut observations = vec![env.reset(seed).to_vec()];
        let (mut rewards, mut ends, mut torso) = (Vec::new(), Vec::new(), Vec::new());
        for t in 0..120 {
            let action: Vec<f64> = (0..env.action_size())
                .map(|j| 30.0 * (0.37 * t as f64 + 1.3 * j as f64).sin())
                .collect();
            let step = env.step(&action);
            rewards.push(step.reward);
            ends.push([step.terminated, step.truncated]);
            torso.push([step.info.torso[0], step.info.torso[1], step.info.yaw]);
            let done = step.terminated || step.truncated;
            if t % 20 == 19 || done {
                observations.push(step.obs.to_vec());
            }
            if done {
                break;
            }
        }
        scenes.insert(
            name.into(),
            serde_json::json!({
                "seed": seed,
                "action": "30 sin(0.37 t + 1.3 j) for step t, actuator j",
                "observations": "at reset, then after steps 20, 40, ... and the last",
                "obs": observations,
                "rewards": rewards,
                "ends": ends,
                "torso_xy_yaw": torso,
            }),
        );
    }
    let text = serde_json::to_string(&serde_json::Value::Object(scenes)).unwrap() + "\n";
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    if committed == text {
        return;
    }
    // Regenerating still fails this run: a moved reference is a change to
    // commit with its reason, never a silent pass.
    if std::env::var_os("SHES_REGENERATE").is_some() {
        std::fs::write(&path, &text).unwrap();
        panic!(
            "rewrote {}: the envs moved; commit it and say why",
            path.display()
        );
    }
    panic!(
        "{} is not what the envs give now: if the change is meant, regenerate it \
         (SHES_REGENERATE=1 cargo test --release --test env python_reference) and say why",
        path.display()
    );
}

/// Every observation value stays within the bounds the env declares (the
/// Python package's observation spaces), under random torques.
#[test]
fn observations_stay_within_their_declared_bounds() {
    use rand::{RngExt, SeedableRng};
    for name in ["maze", "gather", "flagrun", "ant"] {
        let mut env =
            Scenario::new(shes::env::scenes::load(name).unwrap(), ant()).env(Mode::Training);
        let bounds = env.obs_bounds();
        assert_eq!(bounds.len(), env.obs_size(), "{name}");
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(5);
        let inside = |obs: &[f32]| {
            obs.iter()
                .zip(&bounds)
                .all(|(v, (lo, hi))| (*lo..=*hi).contains(v))
        };
        assert!(inside(env.reset(1)), "{name} at reset");
        for t in 0..600 {
            let action: Vec<f64> = (0..8).map(|_| rng.random_range(-30.0..30.0)).collect();
            let step = env.step(&action);
            assert!(inside(step.obs), "{name}, step {t}: {:?}", step.obs);
            if step.terminated || step.truncated {
                env.reset(t);
            }
        }
    }
}

/// Fixed flag offsets: flag k is placed at the torso + offset k (cycled).
#[test]
fn fixed_flags_follow_their_offsets() {
    let Scene::Flagrun(mut f) = shes::env::scenes::load("flagrun").unwrap() else {
        unreachable!()
    };
    f.flags.offsets = Some(vec![[2.0, 0.5], [-1.0, 3.0]]);
    let mut env = Scenario::new(Scene::Flagrun(f), ant()).env(Mode::Evaluation);
    env.reset(99);
    assert_eq!(env.targets(), vec![[2.0, 0.5]], "from the start (0, 0)");
    let mut torso = [0.0; 2];
    for _ in 0..25 {
        let s = env.step(&[0.0; 8]);
        torso = [s.info.torso[0], s.info.torso[1]];
    }
    let t = env.targets();
    assert_eq!(t.len(), 2);
    assert_eq!(t[1], [torso[0] - 1.0, torso[1] + 3.0]);
}
