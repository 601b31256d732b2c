//! `shes sweep`: a tiny sweep runs to the end with its marks kept, one
//! stopped by SIGINT and run again writes the same checkpoints as one run
//! straight, the report's numbers are `shes eval --json`'s, and a run whose
//! config is not the sweep's is refused with nothing written, as is one
//! trained on other bits unless `--accept-new-bits` is given.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn shes() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_shes"));
    c.env_remove("SHES_BITS_FINGERPRINT");
    c
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("shes-sweep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// What every tiny setting shares: 8 rollouts of one 50-step episode.
const TINY: &str = "policies = 8, episodes = 1, episode_steps = 50, noise_table_size = 2000000, \
                    hidden = [16], eval_every = 2, eval_episodes = 2, obs_fraction = 0.5";

/// A sweep file of two settings (SHES on Gather, flat ES on Maze) and two
/// seeds, written into `dir`.
fn sweep_file(dir: &Path, generations: u64, marks: &str, extra: &str) -> PathBuf {
    let text = format!(
        "name = \"tiny\"\ngenerations = {generations}\nmarks = {marks}\nseeds = [1, 2]\n\
         eval_episodes = 3\neval_seed = 1000\n\
         [setting.gather]\nset = {{ {TINY}{extra} }}\n\
         [setting.maze]\nset = {{ {TINY}, scene = \"maze\", method = \"es\" }}\n"
    );
    let path = dir.join("tiny.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn sweep(args: &[&str], file: &Path, out: &Path) -> Output {
    shes()
        .arg("sweep")
        .args(args)
        .arg(file)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

fn ok(out: Output) -> Output {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

const RUNS: [&str; 4] = [
    "gather/seed-1",
    "gather/seed-2",
    "maze/seed-1",
    "maze/seed-2",
];

/// Every checkpoint of every run, by name, with its bytes.
fn checkpoints(out: &Path) -> Vec<(String, Vec<u8>)> {
    let mut all = Vec::new();
    for run in RUNS {
        let mut names: Vec<_> = std::fs::read_dir(out.join(run).join("checkpoints"))
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        for n in names {
            let bytes = std::fs::read(out.join(run).join("checkpoints").join(&n)).unwrap();
            all.push((format!("{run}/{n}"), bytes));
        }
    }
    all
}

fn generations_done(out: &Path) -> usize {
    RUNS.iter()
        .map(|r| {
            std::fs::read_to_string(out.join(r).join("metrics.jsonl"))
                .map_or(0, |t| t.lines().count())
        })
        .sum()
}

#[test]
fn a_sweep_runs_every_setting_and_seed_to_the_end_keeping_its_marks() {
    let dir = temp_dir("straight");
    let file = sweep_file(&dir, 4, "[2]", "");
    let out = dir.join("out");
    ok(sweep(&["run", "--quiet"], &file, &out));
    let names: Vec<String> = checkpoints(&out).into_iter().map(|(n, _)| n).collect();
    let mut expected = Vec::new();
    for run in RUNS {
        for n in ["gen-000002.ckpt", "gen-000004.ckpt", "latest.ckpt"] {
            expected.push(format!("{run}/{n}"));
        }
    }
    assert_eq!(names, expected, "marks and latest only");
    assert_eq!(generations_done(&out), 16);
    // Evaluated as a run trained straight is (eval_every = 2, and the
    // last), not at the end of each one-generation step.
    for run in RUNS {
        let text = std::fs::read_to_string(out.join(run).join("metrics.jsonl")).unwrap();
        let evaluated: Vec<bool> = text.lines().map(|l| l.contains("\"eval_score\"")).collect();
        assert_eq!(evaluated, [false, true, false, true], "{run}");
    }
    assert!(out.join("sweep.toml").exists());
    // Each run is a normal run folder: train --resume finds it done.
    let resumed = ok(shes()
        .args(["train", "--generations", "4", "--resume"])
        .arg(out.join("maze/seed-2"))
        .output()
        .unwrap());
    assert!(String::from_utf8_lossy(&resumed.stderr).contains("already at generation 4"));
    // Run again: nothing to do, nothing changes.
    let before = checkpoints(&out);
    ok(sweep(&["run", "--quiet"], &file, &out));
    assert!(before == checkpoints(&out));
}

#[test]
fn a_setting_of_its_own_length_ends_there_and_reports_its_own_marks() {
    let dir = temp_dir("lengths");
    let file = sweep_file(&dir, 4, "[2]", "");
    let text = std::fs::read_to_string(&file).unwrap().replace(
        "[setting.maze]\n",
        "[setting.maze]\ngenerations = 6\nmarks = [3]\n",
    );
    std::fs::write(&file, text).unwrap();
    let out = dir.join("out");
    ok(sweep(&["run", "--quiet"], &file, &out));
    let names: Vec<String> = checkpoints(&out).into_iter().map(|(n, _)| n).collect();
    let mut expected = Vec::new();
    for (run, marks) in [
        ("gather/seed-1", [2, 4]),
        ("gather/seed-2", [2, 4]),
        ("maze/seed-1", [3, 6]),
        ("maze/seed-2", [3, 6]),
    ] {
        for m in marks {
            expected.push(format!("{run}/gen-{m:06}.ckpt"));
        }
        expected.push(format!("{run}/latest.ckpt"));
    }
    assert_eq!(names, expected);
    assert_eq!(generations_done(&out), 4 + 4 + 6 + 6);
    let report = String::from_utf8(ok(sweep(&["report"], &file, &out)).stdout).unwrap();
    for row in ["| gather | 4 |", "| maze | 3 |", "| maze | 6 |"] {
        assert!(report.contains(row), "{row} in\n{report}");
    }
    assert!(!report.contains("| maze | 4 |"), "{report}");
}

#[test]
fn a_sweep_stopped_by_sigint_and_run_again_writes_what_a_straight_one_writes() {
    let dir = temp_dir("sigint");
    let file = sweep_file(&dir, 30, "[10, 20]", "");
    let (stopped, straight) = (dir.join("stopped"), dir.join("straight"));
    let mut child = shes()
        .args(["sweep", "run", "--quiet"])
        .arg(&file)
        .arg("--out")
        .arg(&stopped)
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    while generations_done(&stopped) < 10 {
        assert!(
            std::time::Instant::now() < deadline,
            "the sweep made no progress"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    assert_eq!(child.wait().unwrap().code(), Some(130));
    let done = generations_done(&stopped);
    assert!((10..120).contains(&done), "stopped halfway, at {done}");
    // Balanced: no run more than one generation ahead of another.
    let per_run: Vec<usize> = RUNS
        .iter()
        .map(|r| {
            std::fs::read_to_string(stopped.join(r).join("metrics.jsonl"))
                .map_or(0, |t| t.lines().count())
        })
        .collect();
    let (lo, hi) = (per_run.iter().min().unwrap(), per_run.iter().max().unwrap());
    assert!(hi - lo <= 1, "{per_run:?}");
    ok(sweep(&["run", "--quiet"], &file, &stopped));
    ok(sweep(&["run", "--quiet"], &file, &straight));
    let (a, b) = (checkpoints(&stopped), checkpoints(&straight));
    assert_eq!(a.len(), 4 * 4, "gen 10, 20, 30 and latest per run");
    for ((name_a, bytes_a), (name_b, bytes_b)) in a.iter().zip(&b) {
        assert_eq!(name_a, name_b);
        assert!(bytes_a == bytes_b, "{name_a} differs");
    }
}

fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text).unwrap()
}

#[test]
fn the_report_gives_what_eval_gives_and_caches_it() {
    let dir = temp_dir("report");
    let file = sweep_file(&dir, 2, "[1]", "");
    let out = dir.join("out");
    ok(sweep(&["run", "--quiet"], &file, &out));
    let printed = String::from_utf8(ok(sweep(&["report"], &file, &out)).stdout).unwrap();
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert_eq!(printed, report);
    for seed in [1, 2] {
        let run = out.join(format!("gather/seed-{seed}"));
        let eval = ok(shes()
            .args([
                "eval",
                "--json",
                "--episodes",
                "3",
                "--seed",
                "1000",
                "--checkpoint",
            ])
            .arg(run.join("checkpoints/gen-000002.ckpt"))
            .output()
            .unwrap());
        let eval = json(&String::from_utf8(eval.stdout).unwrap());
        let mut cached = json(&std::fs::read_to_string(run.join("eval-gen-000002.json")).unwrap());
        // The cache is eval's object (mean progress and all) with its
        // protocol and the checkpoint's hash.
        assert!(eval["mean_progress"].as_f64().unwrap() != 0.0);
        let fields = cached.as_object_mut().unwrap();
        assert_eq!(fields.remove("eval_episodes"), Some(3.into()));
        assert_eq!(fields.remove("eval_seed"), Some(1000.into()));
        assert!(fields.remove("checkpoint_hash").is_some());
        assert_eq!(eval, cached);
    }
    // Every row has its header's cells, where settings of other scenes
    // (Maze has no score_best) share a table.
    for table in report.split("\n\n").filter(|t| t.starts_with("| setting")) {
        let cells: Vec<usize> = table.lines().map(|l| l.matches('|').count()).collect();
        assert!(cells.iter().all(|&c| c == cells[0]), "{table}");
    }
    // Both marks of both settings, and the curves.
    assert!(report.contains("| maze | 1 |") && report.contains("| gather | 2 |"));
    assert!(out.join("eval_score.svg").exists() && out.join("eval_score_best.svg").exists());
    // The report reads the cache: given other values there (the tiny
    // policies all score 0), it summarises those, and leaves the files be.
    let mut cached = Vec::new();
    for (seed, best) in [(1, 1.25), (2, 2.75)] {
        let path = out.join(format!("gather/seed-{seed}/eval-gen-000002.json"));
        let mut v = json(&std::fs::read_to_string(&path).unwrap());
        v["score_best"] = best.into();
        let text = v.to_string();
        std::fs::write(&path, &text).unwrap();
        cached.push((path, text));
    }
    let report = String::from_utf8(ok(sweep(&["report"], &file, &out)).stdout).unwrap();
    let row = |prefix: &str| {
        report
            .lines()
            .find(|l| l.starts_with(prefix))
            .unwrap_or_else(|| panic!("no row {prefix} in\n{report}"))
            .to_string()
    };
    // Mean 2.00, standard error |1.25 - 2.75| / 2 = 0.75.
    assert!(row("| gather | 2 | 0.0 | 2/2 |").contains("| 2.00 ± 0.75 |"));
    assert!(row("| gather | 2 | 1 |").contains("| 1.25 |"));
    assert!(row("| gather | 2 | 2 |").contains("| 2.75 |"));
    for (path, text) in cached {
        assert_eq!(std::fs::read_to_string(path).unwrap(), text);
    }
    // The MuJoCo column, from what tools/sweep_mujoco.py writes: the
    // protocol and the checkpoint's hash, as the cached evaluation has them.
    assert!(!report.contains("MuJoCo"));
    let mujoco = |seed: u64, best: f64, hash: &str| {
        let path = out.join(format!("gather/seed-{seed}/mujoco-gen-000002.json"));
        let text = format!(
            "{{\"score\": 0.0, \"score_best\": {best}, \"eval_episodes\": 3, \
             \"eval_seed\": 1000, \"checkpoint_hash\": \"{hash}\"}}"
        );
        std::fs::write(path, text).unwrap();
    };
    let hash = |seed: u64| {
        let cache = out.join(format!("gather/seed-{seed}/eval-gen-000002.json"));
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(cache).unwrap()).unwrap();
        v["checkpoint_hash"].as_str().unwrap().to_string()
    };
    mujoco(1, 0.5, &hash(1));
    mujoco(2, 1.5, &hash(2));
    let summary_of = |report: &str| {
        report
            .lines()
            .find(|l| l.starts_with("| gather | 2 | 0.0 | 2/2 |"))
            .unwrap()
            .to_string()
    };
    let report = String::from_utf8(ok(sweep(&["report"], &file, &out)).stdout).unwrap();
    let summary = summary_of(&report);
    assert!(summary.ends_with("| 1.00 ± 0.50 |"), "{summary}");
    assert!(report.contains("| MuJoCo score_best |"));
    // A MuJoCo file of another checkpoint is left out, with a warning.
    mujoco(2, 1.5, "0123456789abcdef");
    let output = ok(sweep(&["report"], &file, &out));
    let summary = summary_of(&String::from_utf8(output.stdout).unwrap());
    assert!(summary.ends_with("| 0.50 |"), "{summary}");
    assert!(String::from_utf8_lossy(&output.stderr).contains("left out"));
}

#[test]
fn a_run_whose_config_is_not_the_sweeps_is_refused_and_nothing_is_written() {
    let dir = temp_dir("mismatch");
    let out = dir.join("out");
    ok(sweep(
        &["run", "--quiet"],
        &sweep_file(&dir, 1, "[]", ""),
        &out,
    ));
    let snapshot = checkpoints(&out);
    let metrics = generations_done(&out);
    let changed = sweep_file(&dir, 2, "[]", ", lr = 0.5");
    let e = sweep(&["run", "--quiet"], &changed, &out);
    assert!(!e.status.success());
    let stderr = String::from_utf8_lossy(&e.stderr);
    assert!(
        stderr.contains("key lr") && stderr.contains("gather/seed-1"),
        "{stderr}"
    );
    assert!(snapshot == checkpoints(&out));
    assert_eq!(generations_done(&out), metrics);
    // A bad sweep file names its key, and makes no folder.
    std::fs::write(
        dir.join("bad.toml"),
        "name = \"x\"\ngenerations = 2\nseeds = []\n",
    )
    .unwrap();
    let e = sweep(&["run"], &dir.join("bad.toml"), &dir.join("never"));
    assert!(String::from_utf8_lossy(&e.stderr).contains("seeds"));
    assert!(!dir.join("never").exists());
    // A primitive to start from that does not load stops the sweep before
    // any run is made.
    let seeded = sweep_file(&dir, 1, "[]", ", init_primitive = \"no-such.ckpt\"");
    let e = sweep(&["run", "--quiet"], &seeded, &dir.join("never"));
    let stderr = String::from_utf8_lossy(&e.stderr);
    assert!(!e.status.success());
    assert!(
        stderr.contains("setting.gather") && stderr.contains("no-such.ckpt"),
        "{stderr}"
    );
    assert!(!dir.join("never").exists());
}

/// A sweep whose runs were trained on other bits is refused, naming both
/// fingerprints, with nothing changed; `--accept-new-bits` goes on, and
/// each run records the switch.
#[test]
fn runs_trained_on_other_bits_are_refused_unless_accepted() {
    let dir = temp_dir("bits");
    let out = dir.join("out");
    let (old, new) = ("00000000000000aa", "00000000000000bb");
    let on_bits = |bits: &str, generations: u64, extra: &[&str]| {
        shes()
            .env("SHES_BITS_FINGERPRINT", bits)
            .args(["sweep", "run", "--quiet"])
            .args(extra)
            .arg(sweep_file(&dir, generations, "[]", ""))
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap()
    };
    ok(on_bits(old, 1, &[]));
    let snapshot = checkpoints(&out);
    let provenance = |run: &str| std::fs::read_to_string(out.join(run).join("provenance.toml"));
    let before: Vec<_> = RUNS.iter().map(|r| provenance(r).unwrap()).collect();
    let e = on_bits(new, 2, &[]);
    assert!(!e.status.success());
    let stderr = String::from_utf8_lossy(&e.stderr);
    assert!(
        stderr.contains(old) && stderr.contains(new) && stderr.contains("--accept-new-bits"),
        "{stderr}"
    );
    assert!(snapshot == checkpoints(&out));
    assert_eq!(generations_done(&out), RUNS.len());
    let after: Vec<_> = RUNS.iter().map(|r| provenance(r).unwrap()).collect();
    assert_eq!(before, after, "a refused sweep changed a provenance.toml");

    ok(on_bits(new, 2, &["--accept-new-bits"]));
    assert_eq!(generations_done(&out), 2 * RUNS.len());
    for run in RUNS {
        let text = provenance(run).unwrap();
        assert!(text.contains(old) && text.contains(new), "{run}: {text}");
        let metrics = std::fs::read_to_string(out.join(run).join("metrics.jsonl")).unwrap();
        let last: serde_json::Value =
            serde_json::from_str(metrics.lines().last().unwrap()).unwrap();
        assert!(
            last["bits_switch"].to_string().contains(new),
            "{run}: {last}"
        );
    }
}
