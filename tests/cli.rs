//! The `shes` binary: its verbs' outputs and its errors on bad input.

use std::path::{Path, PathBuf};
use std::process::Command;

fn shes() -> Command {
    Command::new(env!("CARGO_BIN_EXE_shes"))
}

/// A fresh folder for one test's files.
fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("shes-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// Runs `shes trace --controls CONTROLS --out OUT` expecting it to fail;
/// returns its stderr.
fn trace_fails(controls: &Path, out: &Path) -> String {
    let result = shes()
        .args(["trace", "--controls"])
        .arg(controls)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(!result.status.success());
    String::from_utf8_lossy(&result.stderr).into_owned()
}

/// Runs `shes trace` on a committed control file from a committed start
/// pose and returns the trace file's text.
fn trace(controls: &str, qpos_file: &str, fixed_base: bool, out: &Path) -> String {
    let q = std::fs::read_to_string(data(qpos_file)).unwrap();
    let mut cmd = shes();
    cmd.args(["trace", "--controls"])
        .arg(data(controls))
        .arg("--out")
        .arg(out)
        .args(["--init-qpos", q.trim()]);
    if fixed_base {
        cmd.arg("--fixed-base");
    }
    assert!(cmd.status().unwrap().success());
    std::fs::read_to_string(out).unwrap()
}

#[test]
fn trace_writes_one_row_per_env_step() {
    let dir = temp_dir("trace");
    let text = trace(
        "settle.controls.csv",
        "start_qpos.txt",
        false,
        &dir.join("t.csv"),
    );
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 1 + 15 + 14);
    assert_eq!(
        (header[0], header[1], header[15], header[16], header[29]),
        ("t", "qpos0", "qpos14", "qvel0", "qvel13")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 21, "20 control rows give the start row plus 20");
    assert_eq!(rows[0][0], 0.0);
    assert!((rows[20][0] - 2.0).abs() < 1e-9);
    assert!((rows[0][3] - 0.55).abs() < 1e-6, "starts at the given pose");
    // The ant fell onto its feet and rests there.
    assert!(rows[20][3] > 0.3 && rows[20][3] < 0.55);
}

/// Same inputs, two processes: byte-identical traces.
#[test]
fn trace_is_identical_across_processes() {
    let dir = temp_dir("twice");
    let run = |name: &str| {
        trace(
            "trot.controls.csv",
            "start_qpos.txt",
            false,
            &dir.join(name),
        )
    };
    let (a, b) = (run("a.csv"), run("b.csv"));
    assert_eq!(a.len(), b.len());
    assert!(a == b, "two processes wrote different traces");
}

#[test]
fn trace_with_fixed_base_holds_the_root() {
    let dir = temp_dir("fixed");
    let text = trace(
        "fixed_sine.controls.csv",
        "fixed_base_qpos.txt",
        true,
        &dir.join("t.csv"),
    );
    for line in text.lines().skip(1) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        assert_eq!(&v[1..8], &[0.0, 0.0, 1.5, 1.0, 0.0, 0.0, 0.0]);
        assert_eq!(&v[16..22], &[0.0; 6]);
    }
}

#[test]
fn bad_controls_name_the_file_and_line_and_write_nothing() {
    let dir = temp_dir("bad");
    let controls = dir.join("c.csv");
    let out = dir.join("t.csv");
    std::fs::write(&out, "previous contents").unwrap();
    std::fs::write(
        &controls,
        "a,b,c,d,e,f,g,h\n0,0,0,0,0,0,0,0\n0,0,0,zero,0,0,0,0\n",
    )
    .unwrap();
    let err = trace_fails(&controls, &out);
    assert!(err.contains("c.csv:3") && err.contains("column 4"), "{err}");
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "previous contents");

    std::fs::write(&controls, "0,0,0\n").unwrap();
    let err = trace_fails(&controls, &out);
    assert!(err.contains("expected 8 controls"), "{err}");

    // Another delimiter is an error, not rows of headers.
    for (text, needle) in [
        ("a;b;c;d;e;f;g;h\n0;0;0;0;0;0;0;0\n", "separated by commas"),
        ("0 0 0 0 0 0 0 0\n0 0 0 0 0 0 0 0\n", "separated by commas"),
        ("# only a comment\n", "no rows"),
    ] {
        std::fs::write(&controls, text).unwrap();
        let err = trace_fails(&controls, &out);
        assert!(err.contains(needle), "{text}: {err}");
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "previous contents");
    }

    let result = shes()
        .args(["trace", "--init-qpos", "0,0,1", "--controls"])
        .arg(data("settle.controls.csv"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(!result.status.success());
    assert!(String::from_utf8_lossy(&result.stderr).contains("--init-qpos"));

    let err = trace_fails(&dir.join("missing.csv"), &out);
    assert!(err.contains("missing.csv"), "{err}");
}

#[test]
fn bench_physics_prints_json() {
    let result = shes()
        .args([
            "bench", "physics", "--json", "--runs", "1", "--steps", "100",
        ])
        .env("SHES_NO_MUJOCO", "1")
        .output()
        .unwrap();
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&result.stdout).expect("one JSON object");
    assert!(v["physics_env_steps_per_s"].as_f64().unwrap() > 0.0);
    // Which build the figures are from (this test is built like the binary).
    let build = if cfg!(all(target_arch = "x86_64", target_feature = "avx")) {
        "AVX (x86-64-v3 or similar)"
    } else {
        "baseline"
    };
    assert_eq!(v["build_cpu_features"], build);
}

#[test]
fn bench_mlp_rollout_and_es_print_their_figures() {
    let result = shes()
        .args(["bench", "mlp", "--json", "--runs", "1"])
        .output()
        .unwrap();
    assert!(result.status.success());
    let v: serde_json::Value = serde_json::from_slice(&result.stdout).unwrap();
    assert!(v["mlp_forward_us"].as_f64().unwrap() > 0.0);
    assert!(v["primitive_forward_us"].as_f64().unwrap() > 0.0);
    assert_eq!(
        v["primitive_shape"],
        serde_json::json!([32, 256, 256, 256, 8])
    );
    let result = shes()
        .args(["bench", "rollout", "--json", "--runs", "1"])
        .env("SHES_NO_MUJOCO", "1")
        .output()
        .unwrap();
    assert!(result.status.success());
    let v: serde_json::Value = serde_json::from_slice(&result.stdout).unwrap();
    assert!(v["rollout_1thread_env_steps_per_s"].as_f64().unwrap() > 0.0);
    assert!(v["rollout_thread_scaling"].as_f64().unwrap() > 0.0);
    // Without MuJoCo, no ratio and no MuJoCo figures.
    assert!(v.get("rollout_1thread_to_mujoco").is_none());
    assert!(v.get("rollout_mujoco_runs_env_steps_per_s").is_none());
    let result = shes()
        .args(["bench", "es", "--json", "--runs", "1"])
        .output()
        .unwrap();
    assert!(result.status.success());
    let v: serde_json::Value = serde_json::from_slice(&result.stdout).unwrap();
    assert!(v["es_generation_overhead_ms"].as_f64().unwrap() > 0.0);
    assert_eq!(v["population"], 256);
}

/// `shes render` of the maze under the trot controls, with `flags`, into
/// `out`; must succeed. Its stderr.
fn render_trot(flags: &[&str], out: &Path) -> String {
    let result = shes()
        .args(["render", "--scene", "maze"])
        .args(flags)
        .arg("--controls")
        .arg(data("trot.controls.csv"))
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr).into_owned();
    assert!(result.status.success(), "{stderr}");
    stderr
}

#[test]
fn render_draws_a_scene_and_names_a_bad_scene_file() {
    let dir = temp_dir("render");
    let out = dir.join("ep.svg");
    render_trot(&[], &out);
    let svg = std::fs::read_to_string(&out).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("<polyline") && svg.contains("Ant Maze"));

    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        shes::sim::scene::GATHER_TOML.replace("range = 8.0", "range = -8.0"),
    )
    .unwrap();
    let result = shes()
        .args(["render", "--scene"])
        .arg(&bad)
        .arg("--out")
        .arg(dir.join("x.svg"))
        .output()
        .unwrap();
    assert!(!result.status.success());
    let err = String::from_utf8_lossy(&result.stderr);
    assert!(
        err.contains("bad.toml") && err.contains("sensors.range"),
        "{err}"
    );
    assert!(!dir.join("x.svg").exists());
}

/// The episode JSON a replay page embeds.
fn replay_data(page: &str) -> serde_json::Value {
    let start = page.find("application/json\">").unwrap() + 18;
    let end = start + page[start..].find("</script>").unwrap();
    serde_json::from_str(&page[start..end]).unwrap()
}

#[test]
fn render_writes_a_3d_replay_by_extension() {
    let dir = temp_dir("render-html");
    let out = dir.join("ep.html");
    let stderr = render_trot(&["--training", "--seed", "4"], &out);
    let page = std::fs::read_to_string(&out).unwrap();
    assert!(page.starts_with("<!doctype html>") && page.contains("<canvas"));
    assert!(!page.contains("http://") && !page.contains("https://"));
    let episode = replay_data(&page);
    assert_eq!(episode["format"], "shes-replay");
    let steps = episode["steps"].as_u64().unwrap();
    assert_eq!(episode["frames"].as_u64().unwrap(), steps + 1);
    assert!(episode["walls"].as_array().unwrap().len() > 3, "the maze");
    assert!(stderr.contains(&format!("{steps} steps")), "{stderr}");

    // Another extension is an error that names the choice; nothing written.
    let result = shes()
        .args(["render", "--scene", "ant", "--out"])
        .arg(dir.join("ep.png"))
        .output()
        .unwrap();
    assert!(!result.status.success());
    let err = String::from_utf8_lossy(&result.stderr);
    assert!(err.contains("ep.png") && err.contains(".html"), "{err}");
    assert!(!dir.join("ep.png").exists());
}

#[test]
fn bench_env_prints_json() {
    let result = shes()
        .args(["bench", "env", "--json", "--runs", "1", "--steps", "50"])
        .output()
        .unwrap();
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&result.stdout).unwrap();
    for key in [
        "bare_env_steps_per_s",
        "maze_env_steps_per_s",
        "gather_env_steps_per_s",
        "gather_logic_share",
    ] {
        assert!(v[key].as_f64().unwrap() > 0.0, "{key}");
    }
}

/// `shes export` writes the documented schema: both SHES networks with
/// their layer shapes, statistics and the hierarchy's constants; the
/// parameters are the checkpoint's, layer by layer.
#[test]
fn export_writes_the_shes_policy_schema() {
    let dir = temp_dir("export");
    let ckpt = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("docs/runs/gather-shes-glorot/checkpoints/latest.ckpt");
    let out = dir.join("policy.json");
    let result = shes()
        .args(["export", "--checkpoint"])
        .arg(&ckpt)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(
        (doc["format"].as_str(), doc["version"].as_u64()),
        (Some("shes-policy"), Some(1))
    );
    assert_eq!(doc["method"], "shes");
    assert_eq!(doc["hierarchy"]["interval"], 25);
    let states = shes::es::checkpoint::load(&ckpt).unwrap().states;
    for (net, state) in doc["networks"].as_array().unwrap().iter().zip(&states) {
        let mut flat = Vec::new();
        for layer in net["layers"].as_array().unwrap() {
            for row in layer["weights"].as_array().unwrap() {
                flat.extend(
                    row.as_array()
                        .unwrap()
                        .iter()
                        .map(|v| v.as_f64().unwrap() as f32),
                );
            }
            flat.extend(
                layer["bias"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap() as f32),
            );
        }
        assert!(
            flat == state.theta,
            "{}: the checkpoint's parameters, in order",
            net["name"]
        );
        assert_eq!(net["obs_mean"].as_array().unwrap().len(), state.obs.dim());
    }
    // Not a checkpoint: an error naming the file, nothing written.
    let bad = shes()
        .args(["export", "--checkpoint", "README.md", "--out"])
        .arg(dir.join("bad.json"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("README.md"));
    assert!(!dir.join("bad.json").exists());
}

/// `shes eval --flags`: fixed Flagrun flags (the sim-to-sim episodes), the
/// same scores every time; bad files and non-Flagrun checkpoints are
/// errors naming what is wrong.
#[test]
fn eval_with_fixed_flags() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let walker = root.join("docs/runs/flagrun-es-1ep/checkpoints/latest.ckpt");
    let eval = |ckpt: &PathBuf, flags: &Path, seed: &str| {
        shes()
            .args([
                "eval",
                "--json",
                "--episodes",
                "3",
                "--seed",
                seed,
                "--checkpoint",
            ])
            .arg(ckpt)
            .arg("--flags")
            .arg(flags)
            .output()
            .unwrap()
    };
    let flags = data("flagrun_flags.csv");
    let a = eval(&walker, &flags, "1");
    let b = eval(&walker, &flags, "2");
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    let scores = |o: &std::process::Output| {
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        v["scores"].clone()
    };
    // The walker's start is fixed and the flags too: the seed changes nothing.
    assert_eq!(scores(&a), scores(&b));
    let dir = temp_dir("flags");
    for (text, says) in [
        ("episode,dx,dy\n0,0,0\n", "not zero"),
        ("episode,dx,dy\n1,1,1\n", "in order"),
        ("episode,dx,dy\n0,1\n", "episode,dx,dy"),
        ("# nothing\n", "no flags"),
    ] {
        let bad = dir.join("bad.csv");
        std::fs::write(&bad, text).unwrap();
        let out = eval(&walker, &bad, "1");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && err.contains(says) && err.contains("bad.csv"),
            "{err}"
        );
    }
    let gather = root.join("docs/runs/gather-shes-glorot/checkpoints/latest.ckpt");
    let out = eval(&gather, &flags, "1");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("only a Flagrun"));
}

/// A reader that goes away (`shes eval | head -c 1`) ends the command
/// quietly with SIGPIPE's shell status, not a panic.
#[test]
fn a_closed_stdout_is_no_panic() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut child = shes()
        .args(["eval", "--json", "--episodes", "2", "--checkpoint"])
        .arg(root.join("docs/runs/flagrun-es-1ep/checkpoints/latest.ckpt"))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(141), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// `shes trace --physics FILE`: the defaults trace as no file does, another
/// creep traces otherwise, and a bad file is an error naming it and the key,
/// with no trace written.
#[test]
fn trace_on_other_physics() {
    let dir = temp_dir("trace-physics");
    let run = |physics: Option<&str>, out: &str| {
        let mut command = shes();
        command
            .args(["trace", "--controls"])
            .arg(data("settle.controls.csv"))
            .arg("--out")
            .arg(dir.join(out));
        if let Some(text) = physics {
            let file = dir.join("physics.toml");
            std::fs::write(&file, text).unwrap();
            command.arg("--physics").arg(file);
        }
        command.output().unwrap()
    };
    let text = |o: std::process::Output, out: &str| {
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read_to_string(dir.join(out)).unwrap()
    };
    let nominal = text(run(None, "a.csv"), "a.csv");
    assert_eq!(
        text(run(Some("# the defaults\n"), "b.csv"), "b.csv"),
        nominal
    );
    assert_ne!(
        text(run(Some("solver = \"rapier\"\n"), "c.csv"), "c.csv"),
        nominal
    );
    for (text, says) in [
        ("friction_crep = 0.0\n", "friction_crep"),
        ("friction_creep = \"x\"\n", "friction_creep"),
        ("frame_skip = 2.5\n", "frame_skip"),
    ] {
        let out = run(Some(text), "d.csv");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success()
                && err.contains(says)
                && err.contains("physics.toml")
                && !err.contains("panicked"),
            "{text}: {err}"
        );
        assert!(
            !dir.join("d.csv").exists(),
            "a failed trace wrote its output"
        );
    }
}

/// `shes eval --physics FILE`: the same episodes on other physics; bad
/// files are errors naming the file and the key.
#[test]
fn eval_on_other_physics() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let walker = root.join("docs/runs/flagrun-es-1ep/checkpoints/latest.ckpt");
    let dir = temp_dir("physics");
    let eval = |physics: Option<&str>| {
        let mut command = shes();
        command
            .args(["eval", "--json", "--episodes", "2", "--checkpoint"])
            .arg(&walker);
        if let Some(text) = physics {
            let file = dir.join("physics.toml");
            std::fs::write(&file, text).unwrap();
            command.arg("--physics").arg(file);
        }
        command.output().unwrap()
    };
    let progress = |o: &std::process::Output| {
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        v["mean_progress"].as_f64().unwrap()
    };
    let nominal = progress(&eval(None));
    assert_eq!(progress(&eval(Some("# the defaults\n"))), nominal);
    // The file's keys over the checkpoint's physics (this walker's: rapier).
    assert_ne!(progress(&eval(Some("solver_iterations = 4\n"))), nominal);
    assert_ne!(progress(&eval(Some("solver = \"mujoco\"\n"))), nominal);
    for (text, says) in [
        ("contact_frequency = -1.0\n", "contact_frequency"),
        ("solver_iteration = 4\n", "solver_iteration"),
        ("solver = \"bullet\"\n", "expected `rapier` or `mujoco`"),
        ("[randomize]\nmass = 0.1\n", "randomize"),
    ] {
        let out = eval(Some(text));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && err.contains(says) && err.contains("physics.toml"),
            "{text}: {err}"
        );
    }
}

/// `--scene`'s help names every built-in scene of the registry, and each
/// name runs.
#[test]
fn scene_help_names_every_registered_scene() {
    let help = shes().args(["train", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&help.stdout);
    for e in shes::env::scenes::SCENES {
        assert!(help.contains(e.name), "{} missing from\n{help}", e.name);
        let out = shes()
            .args(["render", "--scene", e.name, "--out"])
            .arg(temp_dir(&format!("help-{}", e.name)).join("e.svg"))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}: {}",
            e.name,
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(e.title),
            "{}",
            e.name
        );
    }
}
