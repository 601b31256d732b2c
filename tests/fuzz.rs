//! Fuzz-style robustness: the committed scene, config, robot, controls and
//! checkpoint files under many seeded mutations (byte flips, truncations,
//! swapped lines, extreme numbers). Each case must give a clear error or a
//! valid result that can then be used, never a panic. The case counts are
//! printed (`cargo test --release --test fuzz -- --nocapture`).

use std::panic::{AssertUnwindSafe, catch_unwind};

use rand::{RngExt, SeedableRng, rngs::Xoshiro256PlusPlus};
use shes::env::{Mode, Scenario};
use shes::sim::physics::{Base, PhysicsConfig, World};
use shes::sim::robot::{ANT_PARAMS, ANT_URDF, RobotModel};
use shes::sim::scene::{FLAGRUN_TOML, GATHER_TOML, MAZE_TOML};
use shes::train::TrainConfig;

/// Values that break naive code.
const EXTREMES: [&str; 12] = [
    "0",
    "-1",
    "-0.0",
    "1e308",
    "-1e308",
    "1e-300",
    "nan",
    "inf",
    "99999999999",
    "0.5",
    "\"x\"",
    "[]",
];

/// One seeded mutation of `text`.
fn mutate(text: &str, rng: &mut Xoshiro256PlusPlus) -> String {
    let bytes = text.as_bytes();
    match rng.random_range(0..4) {
        // A byte flip.
        0 => {
            let mut b = bytes.to_vec();
            let at = rng.random_range(0..b.len());
            b[at] = b"0123456789-.e\"[]=,\n x#\0"[rng.random_range(0..23)];
            String::from_utf8_lossy(&b).into_owned()
        }
        // A truncation.
        1 => String::from_utf8_lossy(&bytes[..rng.random_range(0..bytes.len())]).into_owned(),
        // Two lines swapped.
        2 => {
            let mut lines: Vec<&str> = text.lines().collect();
            let (a, b) = (
                rng.random_range(0..lines.len()),
                rng.random_range(0..lines.len()),
            );
            lines.swap(a, b);
            lines.join("\n")
        }
        // A number replaced by an extreme value.
        _ => {
            let numbers: Vec<(usize, usize)> = number_spans(text);
            if numbers.is_empty() {
                return text.to_string();
            }
            let (start, end) = numbers[rng.random_range(0..numbers.len())];
            let value = EXTREMES[rng.random_range(0..EXTREMES.len())];
            format!("{}{value}{}", &text[..start], &text[end..])
        }
    }
}

/// Byte spans of the numbers in `text`.
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() {
            let start = i;
            while i < b.len() && (b[i].is_ascii_digit() || b"._eE".contains(&b[i])) {
                i += 1;
            }
            spans.push((start, i));
        } else {
            i += 1;
        }
    }
    spans
}

/// Runs `case` on `n` mutations of `text`; counts (errors, valid results).
/// A panic fails the test with the mutated input.
fn fuzz(
    name: &str,
    text: &str,
    n: usize,
    case: impl Fn(&str) -> Result<(), String>,
) -> (usize, usize) {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(name.len() as u64 * 7919);
    let (mut errors, mut valid) = (0, 0);
    for k in 0..n {
        let input = mutate(text, &mut rng);
        match catch_unwind(AssertUnwindSafe(|| case(&input))) {
            Ok(Ok(())) => valid += 1,
            Ok(Err(message)) => {
                assert!(!message.is_empty(), "{name} case {k}: an empty error");
                errors += 1;
            }
            Err(_) => panic!("{name} case {k} panicked on:\n{input}"),
        }
    }
    println!("{name}: {n} cases, {errors} errors, {valid} valid");
    (errors, valid)
}

fn quiet_panics() {
    std::panic::set_hook(Box::new(|_| {}));
}

/// A valid scene must make an env that resets and steps.
fn use_scene(text: &str) -> Result<(), String> {
    let scene = shes::env::scenes::parse(text, "fuzz.toml").map_err(|e| e.to_string())?;
    let robot = RobotModel::ant().unwrap();
    let mut env = Scenario::new(scene.clone(), robot.clone()).env(Mode::Training);
    env.reset(3);
    let zeros = vec![0.0; env.action_size()];
    for _ in 0..3 {
        if env.step(&zeros).terminated {
            break;
        }
    }
    Ok(())
}

#[test]
fn scenes() {
    quiet_panics();
    let mut total = 0;
    for (name, text) in [
        ("maze", MAZE_TOML),
        ("gather", GATHER_TOML),
        ("flagrun", FLAGRUN_TOML),
    ] {
        let (errors, valid) = fuzz(name, text, 400, use_scene);
        assert!(
            errors > 20 && valid > 20,
            "{name}: the mutations test both sides"
        );
        total += errors + valid;
    }
    assert_eq!(total, 1200);
}

#[test]
fn configs() {
    quiet_panics();
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/configs/paper/shes-gather.toml"
    ))
    .unwrap();
    let (errors, valid) = fuzz("config", &text, 1000, |t| {
        let config = TrainConfig::from_file(t, "fuzz.toml").map_err(|e| e.to_string())?;
        config.resolve().map(drop).map_err(|e| e.to_string())
    });
    assert!(errors > 50 && valid > 50);
}

#[test]
fn robots() {
    quiet_panics();
    let robot_case = |urdf: &str, params: &str| -> Result<(), String> {
        let model = RobotModel::from_strs(urdf, "fuzz.urdf", params, "fuzz.toml")
            .map_err(|e| e.to_string())?;
        let mut world = World::new(&model, &PhysicsConfig::default(), Base::Free);
        let zeros = vec![0.0; world.num_controls()];
        for _ in 0..3 {
            world.step(&zeros).map_err(|e| e.to_string())?;
        }
        Ok(())
    };
    let (e1, v1) = fuzz("urdf", ANT_URDF, 500, |t| robot_case(t, ANT_PARAMS));
    let (e2, v2) = fuzz("robot params", ANT_PARAMS, 500, |t| robot_case(ANT_URDF, t));
    assert!(e1 > 20 && v1 > 20 && e2 > 20 && v2 > 20);
}

#[test]
fn controls() {
    quiet_panics();
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/trot.controls.csv"
    ))
    .unwrap();
    let (errors, valid) = fuzz("controls", &text, 600, |t| {
        shes::app::trace::parse_controls(t, "fuzz.csv", 8)
            .map(|_| ())
            .map_err(|e| e.to_string())
    });
    assert!(errors > 20 && valid > 20);
}

#[test]
fn checkpoints() {
    quiet_panics();
    let config = TrainConfig::default().to_toml();
    let state = shes::es::EsState::from_params(vec![0.5; 300], 7);
    let bytes = shes::es::checkpoint::encode(&config, None, &[&state, &state]);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
    let (mut errors, mut valid) = (0, 0);
    for k in 0..300 {
        let mut b = bytes.clone();
        match k % 3 {
            0 => b.truncate(rng.random_range(0..b.len())),
            1 => {
                let at = rng.random_range(0..b.len());
                b[at] ^= 1 << rng.random_range(0..8);
            }
            _ => {
                // A length field made huge (the checksum then fails, or the
                // length does first).
                let at = rng.random_range(0..b.len() - 8);
                b[at..at + 8].copy_from_slice(&u64::MAX.to_le_bytes());
            }
        }
        match catch_unwind(|| shes::es::checkpoint::decode(&b, "fuzz.ckpt")) {
            Ok(Ok(_)) => valid += 1,
            Ok(Err(e)) => {
                assert!(e.to_string().contains("fuzz.ckpt"), "{e}");
                errors += 1;
            }
            Err(_) => panic!("checkpoint case {k} panicked"),
        }
    }
    println!("checkpoints: 300 cases, {errors} errors, {valid} valid");
    assert_eq!(errors + valid, 300);
    assert!(errors > 250);
}
