//! Training over MPI ranks writes the bytes one process writes (the `mpi`
//! feature; `.ci/run` runs this with MPICH's `mpiexec`):
//! `mpiexec -n 2 shes train --mpi --threads 1` = `shes train --threads 2`
//! = `mpiexec -n 1`, for SHES and for flat S-ES, and after a resume with
//! another number of ranks.
#![cfg(feature = "mpi")]

use std::path::{Path, PathBuf};
use std::process::Command;

const SHES: &str = env!("CARGO_BIN_EXE_shes");

mod common;
use common::TINY;

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("shes-mpi-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `shes ARGS` alone (ranks = 0) or under `mpiexec -n RANKS` with `--mpi`;
/// asserts success.
fn shes(ranks: usize, args: &[&str]) {
    let mut command = if ranks == 0 {
        Command::new(SHES)
    } else {
        let mut c = Command::new("mpiexec");
        c.args(["-n", &ranks.to_string(), SHES]);
        c
    };
    command.args(args);
    if ranks > 0 {
        command.arg("--mpi");
    }
    let out = command.output().expect("mpiexec runs (MPICH installed)");
    assert!(
        out.status.success(),
        "{ranks} ranks, {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn latest(run: &Path) -> Vec<u8> {
    std::fs::read(run.join("checkpoints/latest.ckpt")).unwrap()
}

fn same_bytes_for_any_ranks(name: &str, method: &[&str]) {
    let dir = temp_dir(name);
    let run = |ranks: usize, threads: &str, out: &Path, generations: &str| {
        let out = out.to_str().unwrap();
        let args = [
            &[
                "train",
                "--generations",
                generations,
                "--threads",
                threads,
                "--out",
                out,
            ],
            method,
            TINY,
        ]
        .concat();
        shes(ranks, &args);
    };
    let (alone, two, one) = (dir.join("alone"), dir.join("two"), dir.join("one"));
    run(0, "2", &alone, "4");
    run(2, "1", &two, "4");
    run(1, "2", &one, "4");
    let want = latest(&alone);
    assert!(latest(&two) == want, "{name}: 2 ranks x 1 thread differ");
    assert!(latest(&one) == want, "{name}: 1 rank x 2 threads differs");
    for f in ["config.toml", "scene.toml", "robot.urdf"] {
        assert!(two.join(f).exists(), "rank 0 wrote {f}");
    }
    let lines = std::fs::read_to_string(two.join("metrics.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 4, "one metrics line per generation");

    // Two generations on 3 ranks, resumed to 4 on 2 ranks.
    let resumed = dir.join("resumed");
    run(3, "1", &resumed, "2");
    let r = resumed.to_str().unwrap();
    shes(
        2,
        &[
            "train",
            "--generations",
            "4",
            "--threads",
            "1",
            "--quiet",
            "--resume",
            r,
        ],
    );
    assert!(
        latest(&resumed) == want,
        "{name}: 3 ranks, then resumed on 2, differ"
    );
}

#[test]
fn shes_over_ranks_writes_the_bytes_of_one_process() {
    same_bytes_for_any_ranks("shes", &["--scene", "gather"]);
}

#[test]
fn flat_es_over_ranks_writes_the_bytes_of_one_process() {
    same_bytes_for_any_ranks("es", &["--method", "es", "--scene", "maze"]);
}

/// A failed start on rank 0 (a bad config) ends every rank with its error.
#[test]
fn a_bad_config_stops_every_rank() {
    let dir = temp_dir("bad");
    let out = Command::new("mpiexec")
        .args([
            "-n",
            "2",
            SHES,
            "train",
            "--mpi",
            "--quiet",
            "--set",
            "policies=7",
            "--out",
        ])
        .arg(dir.join("run"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("policies"), "{err}");
    assert!(err.contains("rank 0 could not start"), "{err}");
    assert!(!dir.join("run").exists());
}

/// A rank that computes other bits than rank 0 (faked with
/// `SHES_BITS_FINGERPRINT`, MPMD style) stops the run with an error naming
/// both, instead of mixing two builds' generations.
#[test]
fn ranks_on_other_bits_are_refused() {
    let dir = temp_dir("bits");
    let out = dir.join("run");
    let mut c = Command::new("mpiexec");
    c.args([
        "-n",
        "1",
        "-env",
        "SHES_BITS_FINGERPRINT",
        "00000000000000aa",
        SHES,
    ]);
    let train = [
        &[
            "train",
            "--mpi",
            "--generations",
            "1",
            "--threads",
            "1",
            "--scene",
            "maze",
            "--out",
        ][..],
        &[out.to_str().unwrap()],
        TINY,
    ]
    .concat();
    c.args(&train);
    c.args([
        ":",
        "-n",
        "1",
        "-env",
        "SHES_BITS_FINGERPRINT",
        "00000000000000bb",
        SHES,
    ]);
    c.args(&train);
    let result = c.output().expect("mpiexec runs (MPICH installed)");
    let err = String::from_utf8_lossy(&result.stderr);
    assert!(!result.status.success(), "{err}");
    assert!(
        err.contains("00000000000000aa") && err.contains("00000000000000bb"),
        "{err}"
    );
    assert!(!out.exists(), "a refused start writes nothing");
}
