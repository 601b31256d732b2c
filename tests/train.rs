//! Training end to end: learning on a tiny configuration, identical
//! checkpoints for 1 and 2 threads, resume (and Ctrl-C) equal to an
//! unbroken run, evaluation, plots, and config errors.

use std::path::{Path, PathBuf};
use std::process::Command;

fn shes() -> Command {
    // A fake fingerprint left exported must not move the golden hashes.
    let mut c = Command::new(env!("CARGO_BIN_EXE_shes"));
    c.env_remove("SHES_BITS_FINGERPRINT");
    c
}

/// Every file under `dir` with its bytes, in path order.
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut files = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                todo.push(path);
            } else {
                let bytes = std::fs::read(&path).unwrap();
                files.push((path, bytes));
            }
        }
    }
    files.sort();
    files
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("shes-train-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

mod common;
use common::TINY;

fn train(args: &[&str], out: &Path) -> std::process::Output {
    shes()
        .arg("train")
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

/// `shes eval --json` of two episodes of `ckpt`, asserted to succeed.
fn eval_json(ckpt: &Path) -> serde_json::Value {
    let out = shes()
        .args(["eval", "--json", "--episodes", "2", "--checkpoint"])
        .arg(ckpt)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Trains as [`train`] and asserts that it succeeded.
fn train_ok(args: &[&str], out: &Path) {
    let result = train(args, out);
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
}

fn metrics(run: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(run.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn run_folder_holds_config_metrics_checkpoints_and_curve() {
    let dir = temp_dir("folder");
    let run = dir.join("run");
    train_ok(
        &[&["--generations", "3", "--scene", "maze"], TINY].concat(),
        &run,
    );
    for f in [
        "config.toml",
        "scene.toml",
        "robot.urdf",
        "robot.toml",
        "metrics.jsonl",
        "learning_curve.svg",
        "checkpoints/latest.ckpt",
        "checkpoints/gen-000003.ckpt",
    ] {
        assert!(run.join(f).exists(), "{f}");
    }
    let m = metrics(&run);
    assert_eq!(m.len(), 3);
    for (i, line) in m.iter().enumerate() {
        assert_eq!(line["generation"], i as u64 + 1);
        assert_eq!(line["env_steps"], 400 * (i as u64 + 1));
        for key in [
            "wall_s",
            "env_steps_per_s",
            "controller_fitness_mean",
            "controller_fitness_max",
            "primitive_fitness_mean",
            "primitive_fitness_max",
            "failed_rollouts",
            "goal_reach_rate",
        ] {
            assert!(!line[key].is_null(), "{key} missing from {line}");
        }
    }
    assert!(
        m[1]["eval_score"].is_number()
            && m[2]["eval_score"].is_number()
            && m[0]["eval_score"].is_null()
    );
    let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(config.contains("scene = \"maze\"") && config.contains("policies = 8"));

    // eval --json and plot on the result.
    let v = eval_json(&run.join("checkpoints/latest.ckpt"));
    assert_eq!(v["generation"], 3);
    assert_eq!(v["scores"].as_array().unwrap().len(), 2);
    assert!(
        (0.0..=1.0).contains(&v["score"].as_f64().unwrap()),
        "a maze success rate"
    );
    std::fs::remove_file(run.join("learning_curve.svg")).unwrap();
    assert!(shes().arg("plot").arg(&run).status().unwrap().success());
    assert!(
        std::fs::read_to_string(run.join("learning_curve.svg"))
            .unwrap()
            .contains("<polyline")
    );
    // render --checkpoint draws the controller's goals.
    let svg = dir.join("ep.svg");
    assert!(
        shes()
            .args(["render", "--checkpoint"])
            .arg(run.join("checkpoints/latest.ckpt"))
            .arg("--out")
            .arg(&svg)
            .status()
            .unwrap()
            .success()
    );
    assert!(
        std::fs::read_to_string(&svg).unwrap().contains("#e08a1e"),
        "goals drawn"
    );
    // ... and its 3D replay holds them, each with the step it was set.
    let html = dir.join("ep.html");
    assert!(
        shes()
            .args(["render", "--checkpoint"])
            .arg(run.join("checkpoints/latest.ckpt"))
            .arg("--out")
            .arg(&html)
            .status()
            .unwrap()
            .success()
    );
    let page = std::fs::read_to_string(&html).unwrap();
    assert!(page.contains(r#""goals":[{"from":"#), "goals in the replay");
}

#[test]
fn threads_do_not_change_checkpoints_and_resume_equals_a_straight_run() {
    let dir = temp_dir("determinism");
    let (a, b) = (dir.join("a"), dir.join("b"));
    assert!(
        train(
            &[&["--generations", "4", "--threads", "1"], TINY].concat(),
            &a
        )
        .status
        .success()
    );
    assert!(
        train(
            &[&["--generations", "2", "--threads", "2"], TINY].concat(),
            &b
        )
        .status
        .success()
    );
    let out = shes()
        .args([
            "train",
            "--generations",
            "4",
            "--threads",
            "2",
            "--quiet",
            "--resume",
        ])
        .arg(&b)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in ["checkpoints/gen-000002.ckpt", "checkpoints/latest.ckpt"] {
        assert!(
            std::fs::read(a.join(f)).unwrap() == std::fs::read(b.join(f)).unwrap(),
            "{f} differs"
        );
    }
    assert_eq!(metrics(&b).len(), 4);
    // Only --generations, --threads and --quiet may change on resume.
    let out = shes()
        .args(["train", "--generations", "5", "--set", "lr=0.1", "--resume"])
        .arg(&b)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--set"));
    // A run folder is not overwritten.
    let out = train(&[&["--generations", "1"], TINY].concat(), &a);
    assert!(
        !out.status.success()
            && String::from_utf8_lossy(&out.stderr).contains("already holds a run")
    );
}

/// SIGINT mid-run: exit 130, the last completed generation checkpointed,
/// and resuming it reaches what an unbroken run reaches.
#[test]
fn ctrl_c_and_sigterm_checkpoint_and_resume_exactly() {
    for (signal, code) in [("-INT", 130), ("-TERM", 143)] {
        interrupt_and_resume(signal, code);
    }
}

/// Sends `signal` to a training run after a few generations: it exits with
/// `code`, and resuming it equals a run that never stopped, byte for byte.
fn interrupt_and_resume(signal: &str, code: i32) {
    let dir = temp_dir(&format!("signal{signal}"));
    let (killed, straight) = (dir.join("killed"), dir.join("straight"));
    let args: Vec<&str> = [
        &["--generations", "1000", "--set", "checkpoint_every=1000"],
        TINY,
    ]
    .concat();
    let mut child = shes()
        .arg("train")
        .args(&args)
        .arg("--out")
        .arg(&killed)
        .spawn()
        .unwrap();
    // Wait for a few generations, then interrupt.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while std::fs::read_to_string(killed.join("metrics.jsonl")).map_or(0, |t| t.lines().count()) < 3
    {
        assert!(
            std::time::Instant::now() < deadline,
            "training made no progress"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert!(
        Command::new("kill")
            .args([signal, &child.id().to_string()])
            .status()
            .unwrap()
            .success()
    );
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(code), "{signal}");
    let done = metrics(&killed).len();
    assert!((3..1000).contains(&done));
    let target = (done + 2).to_string();
    let out = shes()
        .args(["train", "--quiet", "--generations", &target, "--resume"])
        .arg(&killed)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let args: Vec<&str> = [
        &[
            "--generations",
            target.as_str(),
            "--set",
            "checkpoint_every=1000",
        ],
        TINY,
    ]
    .concat();
    assert!(train(&args, &straight).status.success());
    let a = std::fs::read(killed.join("checkpoints/latest.ckpt")).unwrap();
    let b = std::fs::read(straight.join("checkpoints/latest.ckpt")).unwrap();
    assert!(
        a == b,
        "{signal}: interrupted + resumed differs from straight"
    );
    tensorboard_equals_metrics(&killed);
}

/// The run's TensorBoard file holds each metrics line once: its numeric
/// keys at its env steps.
fn tensorboard_equals_metrics(run: &Path) {
    let files: Vec<PathBuf> = std::fs::read_dir(run.join("tb"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    let events = shes::train::tensorboard::read(&files[0]).unwrap();
    let mut expected = Vec::new();
    for line in metrics(run) {
        let step = line["env_steps"].as_u64().unwrap();
        let mut values: Vec<(u64, String, f32)> = line
            .as_object()
            .unwrap()
            .iter()
            .filter_map(|(k, v)| Some((step, shes::train::tensorboard::tag(k), v.as_f64()? as f32)))
            .collect();
        values.sort_by(|a, b| a.1.cmp(&b.1));
        expected.extend(values);
    }
    assert!(expected.len() > 20);
    assert_eq!(events, expected);
}

/// With goals 1 m away in one of four diagonal directions (controller
/// distance 1/√2), the primitive's fitness rises within 8 generations, on
/// the rapier solver. (On the mujoco solver these 8 tiny generations are
/// too few: its fitness rose on 1 of seeds 0-4, whose starts are higher
/// and noisier, the ankles' limit kicking the reset pose.)
#[test]
fn the_primitive_learns_to_reach_goals() {
    let dir = temp_dir("learn");
    let run = dir.join("run");
    train_ok(
        &[
            "--scene",
            "maze",
            "--generations",
            "8",
            "--quiet",
            "--set",
            "policies=32",
            "--set",
            "episodes=2",
            "--set",
            "episode_steps=100",
            "--set",
            "noise_table_size=2000000",
            "--set",
            "hidden=[32]",
            "--set",
            "eval_every=0",
            "--set",
            "lr=0.03",
            "--set",
            "sigma=0.05",
            "--set",
            "controller_distance=0.7071",
            "--set",
            "solver=\"rapier\"",
        ],
        &run,
    );
    let p: Vec<f64> = metrics(&run)
        .iter()
        .map(|m| m["primitive_fitness_mean"].as_f64().unwrap())
        .collect();
    let first = p[..3].iter().sum::<f64>() / 3.0;
    let last = p[5..].iter().sum::<f64>() / 3.0;
    println!("primitive fitness by generation: {p:.1?}");
    assert!(
        last > first + 10.0,
        "primitive fitness {first:.1} -> {last:.1}"
    );
}

#[test]
fn the_flat_baseline_trains_too() {
    let dir = temp_dir("flat");
    let run = dir.join("run");
    train_ok(
        &[
            &["--generations", "2", "--method", "es", "--scene", "gather"],
            TINY,
        ]
        .concat(),
        &run,
    );
    let m = metrics(&run);
    assert_eq!(m.len(), 2);
    assert!(m[0]["primitive_fitness_mean"].is_null());
    eval_json(&run.join("checkpoints/latest.ckpt"));
}

#[test]
fn bad_configs_name_the_key() {
    let dir = temp_dir("bad");
    for (args, needle) in [
        (vec!["--set", "policy=8"], "policy"),
        (vec!["--set", "sigma=big"], "sigma"),
        (vec!["--set", "policies=10"], "policies"),
        (vec!["--scene", "/no/such.toml"], "/no/such.toml"),
    ] {
        let out = shes()
            .arg("train")
            .args(&args)
            .arg("--out")
            .arg(dir.join("r"))
            .arg("--quiet")
            .output()
            .unwrap();
        assert!(!out.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(
            !dir.join("r").join("checkpoints").exists(),
            "nothing written for {args:?}"
        );
    }
    let file = dir.join("c.toml");
    std::fs::write(&file, "polices = 8\n").unwrap();
    let out = shes()
        .args(["train", "--quiet", "--config"])
        .arg(&file)
        .arg("--out")
        .arg(dir.join("r2"))
        .output()
        .unwrap();
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("polices"));
}

#[test]
fn the_onehot_controller_and_vector_encoding_train() {
    let dir = temp_dir("onehot");
    for (name, extra) in [
        ("onehot", vec!["--controller", "onehot"]),
        ("vector", vec!["--set", "goal_encoding=vector"]),
    ] {
        let run = dir.join(name);
        let out = train(
            &[&["--generations", "1"], extra.as_slice(), TINY].concat(),
            &run,
        );
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(metrics(&run).len(), 1);
    }
    let config = std::fs::read_to_string(dir.join("onehot/config.toml")).unwrap();
    assert!(config.contains("controller = \"onehot\""));
}

/// The primitive's parameters in a checkpoint (the flat policy's, if it
/// holds one network).
fn primitive_theta(ckpt: &Path) -> Vec<f32> {
    let states = shes::es::checkpoint::load(ckpt).unwrap().states;
    states.last().unwrap().theta.clone()
}

#[test]
fn a_flagrun_walker_seeds_the_shes_primitive() {
    let dir = temp_dir("seed");
    let walker = dir.join("walker");
    train_ok(
        &[
            &["--generations", "2", "--method", "es", "--scene", "flagrun"],
            TINY,
        ]
        .concat(),
        &walker,
    );
    let walker_ckpt = walker.join("checkpoints/latest.ckpt");
    let states = shes::es::checkpoint::load(&walker_ckpt).unwrap().states;
    assert_eq!(states[0].obs.dim(), 32, "Flagrun's inputs");

    // Seeded and frozen: the primitive stays the walker's, statistics too.
    let frozen = dir.join("frozen");
    train_ok(
        &[
            &[
                "--generations",
                "2",
                "--scene",
                "gather",
                "--set",
                "primitive_lr=0",
                "--set",
                "primitive_obs=robot",
            ],
            TINY,
            &["--init-primitive", walker_ckpt.to_str().unwrap()],
        ]
        .concat(),
        &frozen,
    );
    let start = frozen.join("checkpoints/gen-000000.ckpt");
    assert_eq!(
        primitive_theta(&start),
        states[0].theta,
        "seeded at generation 0"
    );
    let end = shes::es::checkpoint::load(&frozen.join("checkpoints/latest.ckpt"))
        .unwrap()
        .states;
    assert_eq!(end[1].theta, states[0].theta, "primitive_lr = 0 freezes it");
    assert_eq!(end[1].obs, states[0].obs, "and its statistics");
    let begun = shes::es::checkpoint::load(&start).unwrap().states;
    assert_ne!(end[0].theta, begun[0].theta, "the controller learns");

    // Seeded and co-evolved: the primitive moves on from the walker.
    let coevolved = dir.join("coevolved");
    train_ok(
        &[
            &[
                "--generations",
                "1",
                "--scene",
                "gather",
                "--set",
                "primitive_obs=robot",
            ],
            TINY,
            &["--init-primitive", walker_ckpt.to_str().unwrap()],
        ]
        .concat(),
        &coevolved,
    );
    assert_ne!(
        primitive_theta(&coevolved.join("checkpoints/latest.ckpt")),
        states[0].theta
    );

    // A primitive that reads the whole observation does not fit: a clear
    // error with both shapes, and no run folder.
    let misfit = dir.join("misfit");
    let out = train(
        &[
            &[
                "--generations",
                "1",
                "--scene",
                "gather",
                "--set",
                "primitive_obs=full",
            ],
            TINY,
            &["--init-primitive", walker_ckpt.to_str().unwrap()],
        ]
        .concat(),
        &misfit,
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("(parameters, inputs)") && err.contains("32)") && err.contains("53)"),
        "{err}"
    );
    assert!(!misfit.exists(), "nothing written");

    // A flat run on Flagrun fine-tunes the walker, here under domain
    // randomisation: seeded at generation 0, then moving on.
    let tuned = dir.join("tuned");
    train_ok(
        &[
            &["--generations", "1", "--method", "es", "--scene", "flagrun"],
            TINY,
            &[
                "--set",
                "randomize_contact=0.7",
                "--set",
                "randomize_friction=0.3",
                // The contact softness is the rapier solver's.
                "--set",
                "solver=\"rapier\"",
            ],
            &["--init-primitive", walker_ckpt.to_str().unwrap()],
        ]
        .concat(),
        &tuned,
    );
    let start = tuned.join("checkpoints/gen-000000.ckpt");
    assert_eq!(primitive_theta(&start), states[0].theta);
    assert_ne!(
        primitive_theta(&tuned.join("checkpoints/latest.ckpt")),
        states[0].theta
    );
    let config = std::fs::read_to_string(tuned.join("config.toml")).unwrap();
    assert!(config.contains("randomize_contact = 0.7"), "{config}");
}

#[test]
fn the_paper_presets_are_valid_configs() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/paper");
    let mut names = Vec::new();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap();
        let config = shes::train::TrainConfig::from_file(&text, &path.display().to_string())
            .unwrap_or_else(|e| panic!("{e}"));
        config
            .resolve()
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(
            (config.policies, config.episodes, config.episode_steps),
            (256, 5, 500)
        );
        names.push(path.file_name().unwrap().to_string_lossy().into_owned());
    }
    names.sort();
    assert_eq!(
        names,
        [
            "flagrun-es.toml",
            "ses-gather.toml",
            "ses-maze.toml",
            "shes-gather-onehot.toml",
            "shes-gather.toml",
            "shes-maze.toml"
        ]
    );
}

#[test]
fn generations_zero_writes_the_untrained_start() {
    let dir = temp_dir("zero");
    let run = dir.join("run");
    train_ok(
        &[
            &["--generations", "0", "--method", "es", "--scene", "flagrun"],
            TINY,
        ]
        .concat(),
        &run,
    );
    assert!(run.join("learning_curve.svg").exists());
    let v = eval_json(&run.join("checkpoints/latest.ckpt"));
    assert_eq!(v["generation"], 0);
    // Flagrun's evaluation reports flags reached and progress per flag.
    assert!(
        v["goal_reach_rate"].is_f64() && v["mean_progress"].is_f64(),
        "{v}"
    );
}

#[test]
fn a_run_records_its_robot_and_refuses_another() {
    let dir = temp_dir("robot");
    let run = dir.join("run");
    train_ok(
        &[&["--generations", "1", "--scene", "maze"], TINY].concat(),
        &run,
    );
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    assert_eq!(
        std::fs::read_to_string(run.join("robot.toml")).unwrap(),
        std::fs::read_to_string(root.join("robots/ant.toml")).unwrap()
    );
    // Other files are another robot (here they differ by a comment only).
    let params = dir.join("other.toml");
    let text = std::fs::read_to_string(root.join("robots/ant.toml")).unwrap();
    std::fs::write(&params, format!("{text}\n# another robot\n")).unwrap();
    let out = shes()
        .args(["train", "--quiet", "--generations", "2", "--resume"])
        .arg(&run)
        .arg("--robot-urdf")
        .arg(root.join("robots/ant.urdf"))
        .arg("--robot-params")
        .arg(&params)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("robot.toml") && err.contains("other.toml"),
        "{err}"
    );
    // The same files as recorded are fine, and so is giving none.
    let out = shes()
        .args(["train", "--quiet", "--generations", "2", "--resume"])
        .arg(&run)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn failed_starts_leave_no_run_folder() {
    let dir = temp_dir("nofolder");
    for (args, needle) in [
        (vec!["--threads", "0"], "--threads"),
        (vec!["--set", "noise_table_size=10"], "noise_table_size"),
        (vec!["--set", "primitive_lr=-1"], "primitive_lr"),
        (
            vec!["--method", "es", "--set", "controller_lr=0.1"],
            "controller_lr",
        ),
        (vec!["--init-primitive", "/no/such.ckpt"], "/no/such.ckpt"),
    ] {
        let run = dir.join("r");
        let out = train(
            &[&["--generations", "1"], TINY, args.as_slice()].concat(),
            &run,
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && err.contains(needle),
            "{args:?}: {err}"
        );
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(!run.exists(), "{args:?} left a folder");
    }
}

#[test]
fn a_checkpoint_drawn_in_a_scene_it_does_not_fit_is_an_error() {
    let dir = temp_dir("misfit-render");
    let run = dir.join("run");
    train_ok(
        &[&["--generations", "1", "--scene", "gather"], TINY].concat(),
        &run,
    );
    let picture = dir.join("ep.svg");
    let out = shes()
        .args(["render", "--scene", "maze", "--checkpoint"])
        .arg(run.join("checkpoints/latest.ckpt"))
        .arg("--out")
        .arg(&picture)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("does not fit --scene maze"),
        "{err}"
    );
    assert!(!err.contains("panicked") && !picture.exists(), "{err}");
}

/// FNV-1a of a file's bytes.
fn file_hash(path: &Path) -> u64 {
    shes::hash::fnv1a(&std::fs::read(path).unwrap())
}

/// The bytes of `latest.ckpt` after two tiny generations of each method and
/// scene, pinned: a change of the physics, the envs, the networks or the
/// strategy that moves any bit of training shows here. Move a hash only on
/// purpose, and say why in the commit.
#[test]
fn checkpoints_match_golden_hashes() {
    let dir = temp_dir("golden");
    let cases: [(&str, &[&str], u64); 5] = [
        ("shes-maze", &["--scene", "maze"], 0xbf68_ec9d_495e_23a4),
        ("shes-gather", &["--scene", "gather"], 0xef9e_e585_9d0b_edfd),
        (
            "shes-gather-onehot",
            &["--scene", "gather", "--set", "controller=\"onehot\""],
            0xf890_d78d_0570_6ae7,
        ),
        (
            "es-maze",
            &["--scene", "maze", "--method", "es"],
            0x33bb_8ae8_6e51_3167,
        ),
        (
            "es-flagrun",
            &["--scene", "flagrun", "--method", "es"],
            0xe653_5724_41c0_a6d9,
        ),
    ];
    let mut moved = Vec::new();
    for (name, args, golden) in cases {
        let run = dir.join(name);
        train_ok(&[&["--generations", "2"], args, TINY].concat(), &run);
        let hash = file_hash(&run.join("checkpoints/latest.ckpt"));
        if hash != golden {
            moved.push(format!("{name}: {hash:#018x}"));
        }
    }
    assert!(moved.is_empty(), "checkpoint bytes moved: {moved:?}");
}

/// Without the `mpi` feature, `--mpi` is a clear error, before any folder.
#[cfg(not(feature = "mpi"))]
#[test]
fn mpi_without_the_feature_says_how_to_build_it() {
    let dir = temp_dir("no-mpi");
    let run = dir.join("run");
    let out = train(&[&["--mpi"], TINY].concat(), &run);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("--features mpi"), "{err}");
    assert!(!run.exists());
}

/// Asserts that `out` succeeded, showing its stderr if not.
fn assert_ok(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The bits fingerprint a checkpoint records, as text.
fn checkpoint_bits(ckpt: &Path) -> Option<String> {
    let bits = shes::es::checkpoint::load(ckpt).unwrap().bits;
    bits.map(|b| b.to_string())
}

/// Asserts that `text` contains every one of `parts`.
fn assert_has(text: &str, parts: &[&str]) {
    for p in parts {
        assert!(text.contains(p), "no {p:?} in:\n{text}");
    }
}

/// `shes train` with the bits fingerprint faked to `fingerprint`.
fn train_on_bits(args: &[&str], fingerprint: &str) -> std::process::Output {
    shes()
        .arg("train")
        .args(args)
        .env("SHES_BITS_FINGERPRINT", fingerprint)
        .output()
        .unwrap()
}

/// A run records the bits it trains on; a resume on other bits is refused
/// (nothing written) unless `--accept-new-bits`, which records the switch;
/// `eval` of such a checkpoint warns and goes on.
#[test]
fn a_resume_on_other_bits_is_refused_unless_accepted() {
    let dir = temp_dir("bits");
    let run = dir.join("run");
    let (a, b) = ("00000000000000aa", "00000000000000bb");
    let made = train_on_bits(
        &[
            &["--generations", "1", "--scene", "maze", "--out"],
            &[run.to_str().unwrap()][..],
            TINY,
        ]
        .concat(),
        a,
    );
    assert_ok(&made);
    let provenance = || std::fs::read_to_string(run.join("provenance.toml")).unwrap();
    let first = provenance();
    assert_has(
        &first,
        &[
            &format!("bits_fingerprint = \"{a}\""),
            "shes_version",
            "created",
        ],
    );
    let ckpt = run.join("checkpoints/latest.ckpt");
    assert_eq!(checkpoint_bits(&ckpt).as_deref(), Some(a));

    let resume_to = |generations: &str, extra: &[&str], bits: &str| {
        train_on_bits(
            &[
                &[
                    "--resume",
                    run.to_str().unwrap(),
                    "--generations",
                    generations,
                ],
                extra,
            ]
            .concat(),
            bits,
        )
    };
    let resume = |extra: &[&str], bits: &str| resume_to("2", extra, bits);
    let before = snapshot(&run);
    let refused = resume(&[], b);
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success(), "{err}");
    assert!(
        err.contains(a) && err.contains(b) && err.contains("--accept-new-bits"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        snapshot(&run) == before,
        "a refused resume changed the run folder"
    );
    // Accepted, but with nothing to train: nothing recorded, and the
    // build that made it still resumes it without a switch.
    assert_ok(&resume_to("1", &["--accept-new-bits"], b));
    assert_eq!(provenance(), first);
    assert!(!resume_to("1", &[], b).status.success());
    assert_ok(&resume_to("1", &[], a));
    assert_eq!(provenance(), first);
    assert_eq!(metrics(&run).len(), 1);

    let accepted = resume(&["--accept-new-bits"], b);
    assert_ok(&accepted);
    let after = provenance();
    assert_has(
        &after,
        &[
            &format!("bits_fingerprint = \"{b}\""),
            "[[bits_switch]]",
            "generation = 1",
        ],
    );
    let lines = metrics(&run);
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[1]["bits_switch"]["from"], a);
    assert_eq!(lines[1]["bits_switch"]["to"], b);
    assert_eq!(lines[1]["bits_switch"]["generation"], 1);
    assert!(lines[0].get("bits_switch").is_none());
    assert_eq!(checkpoint_bits(&ckpt).as_deref(), Some(b));
    // Now on b, it trains on b with no note of a switch.
    let again = resume_to("3", &[], b);
    assert_ok(&again);
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(
        !err.contains("trained on bits") && !err.contains("warning"),
        "{err}"
    );
    assert_eq!(metrics(&run).len(), 3);
    assert!(metrics(&run)[2].get("bits_switch").is_none());
    assert_eq!(provenance(), after);

    // eval on bits a: a warning, and it goes on.
    let out = shes()
        .args(["eval", "--json", "--episodes", "1", "--checkpoint"])
        .arg(&ckpt)
        .env("SHES_BITS_FINGERPRINT", a)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && err.contains("warning") && err.contains(b),
        "{err}"
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        (
            v["bits_fingerprint"].as_str(),
            v["checkpoint_bits_fingerprint"].as_str()
        ),
        (Some(a), Some(b))
    );

    // A malformed override is an error naming the variable.
    let bad = resume(&[], "xyz");
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        !bad.status.success() && err.contains("SHES_BITS_FINGERPRINT"),
        "{err}"
    );
    // --accept-new-bits means nothing without --resume.
    let lone = train(&[&["--accept-new-bits"], TINY].concat(), &dir.join("lone"));
    assert!(!lone.status.success() && !dir.join("lone").exists());
}

/// A run from before runs recorded their bits (no provenance.toml, a
/// version-1 checkpoint) resumes with a note and is recorded from then on;
/// its checkpoint evaluates with a note.
#[test]
fn a_run_without_a_fingerprint_resumes_and_evaluates_with_a_note() {
    let dir = temp_dir("old-bits");
    let run = dir.join("run");
    train_ok(
        &[&["--generations", "1", "--scene", "maze"], TINY].concat(),
        &run,
    );
    // Make it old: no provenance.toml, latest.ckpt in format version 1.
    std::fs::remove_file(run.join("provenance.toml")).unwrap();
    let ckpt = run.join("checkpoints/latest.ckpt");
    std::fs::write(&ckpt, common::as_format_1(&std::fs::read(&ckpt).unwrap())).unwrap();
    assert_eq!(checkpoint_bits(&ckpt), None);

    let out = shes()
        .args(["eval", "--json", "--episodes", "1", "--checkpoint"])
        .arg(&ckpt)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && err.contains("no bits fingerprint"),
        "{err}"
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["checkpoint_bits_fingerprint"].is_null() && v["bits_fingerprint"].is_string());

    let resumed = shes()
        .args(["train", "--generations", "2", "--resume"])
        .arg(&run)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&resumed.stderr);
    assert!(
        resumed.status.success() && err.contains("no bits fingerprint"),
        "{err}"
    );
    let p = std::fs::read_to_string(run.join("provenance.toml")).unwrap();
    assert!(
        p.contains("unfingerprinted_until_generation = 1") && p.contains("bits_fingerprint"),
        "{p}"
    );
    assert!(checkpoint_bits(&ckpt).is_some());
}

/// A run records its solver; one made with the mujoco solver cannot resume
/// on the rapier one (its config.toml edited), nor the other way round,
/// and a stored config without the key is a rapier run's.
#[test]
fn a_resume_across_solvers_is_refused() {
    let dir = temp_dir("solvers");
    let run = dir.join("run");
    train_ok(
        &[&["--generations", "1", "--scene", "maze"], TINY].concat(),
        &run,
    );
    let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(config.contains("solver = \"mujoco\""), "{config}");
    let provenance = std::fs::read_to_string(run.join("provenance.toml")).unwrap();
    assert!(provenance.contains("solver = \"mujoco\""), "{provenance}");
    for edited in [
        config.replace("solver = \"mujoco\"", "solver = \"rapier\""),
        // Read as a run from before the key: rapier's.
        config.replace("solver = \"mujoco\"\n", ""),
    ] {
        std::fs::write(run.join("config.toml"), edited).unwrap();
        let out = shes()
            .args(["train", "--quiet", "--generations", "2", "--resume"])
            .arg(&run)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && err.contains("differs") && !err.contains("panicked"),
            "{err}"
        );
    }
}
