//! The S-ES engine end to end on the toy tasks: it optimises, it is
//! deterministic across thread counts, and checkpoints resume exactly.

use std::sync::atomic::AtomicBool;

use shes::es::checkpoint::{self, CheckpointError};
use shes::es::evaluator::{Evaluator, Threads, step};
use shes::es::method::{Generation, evaluate_center};
use shes::es::task::{Episode, EpisodeContext, EpisodeFailure};
use shes::es::toy::{CartPole, Sphere};
use shes::es::{EsConfig, EsState, FlatEs, Method, Metrics, NoiseTable, Strategy, Task};
use shes::policy::ObsStats;

mod common;

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

fn small_config() -> EsConfig {
    EsConfig {
        population: 40,
        episodes: 2,
        noise_table_size: 1_000_000,
        obs_fraction: 0.25,
        seed: 11,
        ..EsConfig::default()
    }
}

/// Flat S-ES of `config` on `task`.
fn flat<'a, T: Task>(task: &'a T, config: &EsConfig) -> FlatEs<&'a T> {
    FlatEs::new(config.clone(), task).unwrap()
}

/// The state a run of `config` on `task` starts from.
fn start<T: Task>(task: &T, config: &EsConfig) -> EsState {
    flat(task, config).initial_state().remove(0)
}

/// One generation on the current rayon pool.
fn generation<T: Task>(
    method: &FlatEs<&T>,
    state: &EsState,
    noise: &NoiseTable,
) -> (EsState, Metrics) {
    let never = AtomicBool::new(false);
    let (mut next, m) = step(
        method,
        &Threads::default(),
        std::slice::from_ref(state),
        noise,
        &never,
    )
    .expect("not cancelled");
    (next.remove(0), m)
}

fn run<T: Task>(task: &T, config: &EsConfig, generations: u64, threads: usize) -> EsState {
    let method = flat(task, config);
    let noise = method.strategy.noise_table();
    let mut state = start(task, config);
    pool(threads).install(|| {
        while state.generation < generations {
            state = generation(&method, &state, &noise).0;
        }
    });
    state
}

/// 100 dimensions, start 5.0 from the optimum: the paper's σ and Adam, 64
/// rollouts; within 300 generations the distance falls below 0.1 (measured:
/// 0.029).
#[test]
fn maximises_a_quadratic_in_100_dimensions() {
    let task = Sphere::new(100);
    let config = EsConfig {
        population: 64,
        episodes: 1,
        l2: 0.0,
        action_noise: 0.0,
        noise_table_size: 1_000_000,
        ..EsConfig::default()
    };
    let begin = task.distance(&start(&task, &config).theta);
    let state = run(&task, &config, 300, 2);
    let end = task.distance(&state.theta);
    println!("sphere-100: distance {begin:.3} -> {end:.4} in 300 generations");
    assert!((begin - 5.0).abs() < 1e-6);
    assert!(end < 0.1, "distance {end}");
}

#[test]
fn balances_a_cart_pole() {
    let task = CartPole::new(&[16], 500);
    let config = small_config();
    let method = flat(&task, &config);
    let noise = method.strategy.noise_table();
    let mut state = start(&task, &config);
    let mut first = None;
    let mut last = 0.0;
    for _ in 0..30 {
        let (next, m) = generation(&method, &state, &noise);
        first.get_or_insert(m.networks[0].fitness_mean);
        last = m.networks[0].fitness_mean;
        state = next;
    }
    let first = first.unwrap();
    let center: Vec<f64> = evaluate_center(&task, &state, 10, 99)
        .into_iter()
        .map(|e| e.unwrap().ret)
        .collect();
    let center_mean = center.iter().sum::<f64>() / 10.0;
    println!(
        "cart-pole: mean fitness {first:.1} -> {last:.1} steps in 30 generations; unperturbed policy, no action noise: {center_mean:.1}"
    );
    assert!(last > 3.0 * first && last > 150.0, "{first} -> {last}");
    assert!(
        center_mean > 150.0,
        "the unperturbed policy balances too: {center:?}"
    );
}

#[test]
fn one_and_two_threads_give_identical_parameters() {
    let task = CartPole::new(&[16], 200);
    let config = small_config();
    let a = run(&task, &config, 5, 1);
    let b = run(&task, &config, 5, 2);
    assert!(a.obs.count > 0.01, "some observations were merged");
    assert!(a == b, "states differ between 1 and 2 threads");
    assert!(a.theta != start(&task, &config).theta);
}

fn temp_path(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("shes-es-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join("latest.ckpt")
}

#[test]
fn resume_continues_bit_identically() {
    let task = CartPole::new(&[16], 200);
    let config = small_config();
    let straight = run(&task, &config, 4, 2);

    let method = flat(&task, &config);
    let noise = method.strategy.noise_table();
    let mut state = run(&task, &config, 2, 2);
    let path = temp_path("resume");
    checkpoint::save(&path, &toml::to_string(&config).unwrap(), None, &[&state]).unwrap();
    let (config2, loaded) = checkpoint::load_es(&path, &task).unwrap();
    assert_eq!(config2, config);
    assert!(loaded == state);
    state = loaded;
    while state.generation < 4 {
        state = generation(&method, &state, &noise).0;
    }
    assert!(state == straight, "2 + resume + 2 differs from 4 straight");
    // Same state, same bytes.
    let c = toml::to_string(&config).unwrap();
    assert_eq!(
        checkpoint::encode(&c, None, &[&state]),
        checkpoint::encode(&c, None, &[&straight])
    );
}

/// Version 2 records the bits fingerprint; version 1 files (no
/// fingerprint) still read.
#[test]
fn checkpoints_record_the_bits_and_old_ones_still_read() {
    let task = CartPole::new(&[16], 50);
    let config = small_config();
    let state = run(&task, &config, 1, 1);
    let c = toml::to_string(&config).unwrap();
    let bits = shes::hash::Fingerprint(0x0123_4567_89ab_cdef);
    let read = checkpoint::decode(&checkpoint::encode(&c, Some(bits), &[&state]), "x").unwrap();
    assert_eq!((read.bits, read.config.as_str()), (Some(bits), c.as_str()));
    assert!(read.states == vec![state.clone()]);
    // Version-1 files: no fingerprint field, whatever wrote them.
    for bits in [None, Some(bits)] {
        let v1 = common::as_format_1(&checkpoint::encode(&c, bits, &[&state]));
        let old = checkpoint::decode(&v1, "old.ckpt").unwrap();
        assert_eq!(old.bits, None);
        assert!(old.states == vec![state.clone()]);
    }
}

#[test]
fn bad_checkpoints_give_clear_errors() {
    let task = CartPole::new(&[16], 50);
    let config = small_config();
    let state = run(&task, &config, 1, 1);
    let c = toml::to_string(&config).unwrap();
    let good = checkpoint::encode(&c, None, &[&state]);
    let decode = |b: &[u8]| checkpoint::decode(b, "x.ckpt").unwrap_err();

    assert!(matches!(
        decode(b"hello"),
        CheckpointError::NotACheckpoint { .. }
    ));
    let mut v9 = good.clone();
    v9[8] = 9;
    let e = decode(&v9);
    assert!(
        matches!(e, CheckpointError::Version { found: 9, .. }),
        "{e}"
    );
    let mut marker = good.clone();
    marker[12] = 2;
    let e = decode(&marker);
    assert!(e.to_string().contains("bits fingerprint"), "{e}");
    for cut in [12, good.len() / 2, good.len() - 1] {
        let e = decode(&good[..cut]);
        assert!(
            matches!(
                e,
                CheckpointError::Truncated { .. } | CheckpointError::Corrupt { .. }
            ),
            "cut at {cut}: {e}"
        );
        assert!(e.to_string().contains("x.ckpt"));
    }
    let mut flipped = good.clone();
    let mid = good.len() / 2;
    flipped[mid] ^= 0x10;
    assert!(matches!(decode(&flipped), CheckpointError::Corrupt { .. }));

    // A checkpoint of another task: wrong parameter count.
    let path = temp_path("mismatch");
    checkpoint::save(&path, &c, None, &[&state]).unwrap();
    let other = CartPole::new(&[8], 50);
    let e = checkpoint::load_es(&path, &other).unwrap_err().to_string();
    assert!(e.contains("theta") && e.contains("parameters"), "{e}");
    let e = checkpoint::load_es(&path.with_file_name("missing.ckpt"), &task)
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.ckpt"), "{e}");
}

/// A save killed before its rename leaves only a stray temporary file: the
/// last good checkpoint still loads, and the next save replaces it whole.
#[test]
fn an_interrupted_save_keeps_the_last_good_checkpoint() {
    let task = Sphere::new(10);
    let config = small_config();
    let state = start(&task, &config);
    let path = temp_path("atomic");
    let c = toml::to_string(&config).unwrap();
    checkpoint::save(&path, &c, None, &[&state]).unwrap();
    let before = std::fs::read(&path).unwrap();
    // What a kill mid-write leaves behind: half a temporary file.
    let stray = path.with_file_name(format!(".latest.ckpt.tmp{}", std::process::id()));
    std::fs::write(&stray, &before[..before.len() / 2]).unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), before);
    assert!(checkpoint::load_es(&path, &task).is_ok());
    let mut later = state.clone();
    later.generation = 9;
    checkpoint::save(&path, &c, None, &[&later]).unwrap();
    assert_eq!(checkpoint::load_es(&path, &task).unwrap().1.generation, 9);
    // A save that cannot even create its temporary file changes nothing.
    assert!(
        checkpoint::save(
            &path.with_file_name("no-such-folder").join("x.ckpt"),
            &c,
            None,
            &[&state]
        )
        .is_err()
    );
    assert_eq!(checkpoint::load_es(&path, &task).unwrap().1.generation, 9);
}

/// Returns params[0] (fitness of a pair then straddles θ0 symmetrically) and
/// fails every rollout whose first parameter is above θ0 + σ/2.
struct Probe {
    fail_above: f32,
}

impl Task for Probe {
    fn num_params(&self) -> usize {
        3
    }
    fn obs_dim(&self) -> usize {
        0
    }
    fn initial_params(&self, _seed: u64) -> Vec<f32> {
        vec![1.0, 2.0, 3.0]
    }
    fn episode(
        &self,
        params: &[f32],
        _ctx: &EpisodeContext,
        _obs: Option<&mut ObsStats>,
    ) -> Result<Episode, EpisodeFailure> {
        if params[0] > self.fail_above {
            return Err(EpisodeFailure {
                steps: 7,
                reason: "probe".into(),
            });
        }
        Ok(Episode {
            ret: f64::from(params[0]),
            steps: 1,
            tally: Default::default(),
        })
    }
}

#[test]
fn mirrored_pairs_and_failed_rollouts() {
    let config = EsConfig {
        population: 200,
        episodes: 1,
        noise_table_size: 10_000,
        obs_fraction: 0.0,
        ..EsConfig::default()
    };
    let noise = NoiseTable::new(config.noise_table_size, 3);
    let never = AtomicBool::new(false);
    let task = Probe {
        fail_above: f32::INFINITY,
    };
    let method = flat(&task, &config);
    let state = method.initial_state();
    let items = method.work(&state, &noise);
    assert_eq!(items.len(), 200, "one work item per rollout");
    let run = |method: &dyn Method| {
        Threads::default()
            .evaluate(method, &Generation::new(&state, &noise), &items, &never)
            .expect("not cancelled")
    };
    let outcomes = run(&method);
    for p in 0..items.len() / 2 {
        let (plus, minus) = (outcomes[2 * p].fitness[0], outcomes[2 * p + 1].fitness[0]);
        assert!(
            ((plus + minus) / 2.0 - 1.0).abs() < 1e-6,
            "pair {p}: {plus} {minus}"
        );
        let index = items[2 * p].perturbations[0].index;
        assert_eq!(index, items[2 * p + 1].perturbations[0].index);
        let eps0 = f64::from(noise.slice(index, 3)[0]);
        assert!((plus - 1.0 - 0.02 * eps0).abs() < 1e-6);
    }
    // A linear objective: the step raises θ0 and leaves the rest near.
    let (next, m) = method.fold(&state, &noise, &items, &outcomes);
    assert!(next[0].theta[0] > state[0].theta[0]);
    assert_eq!(m.failed_rollouts, 0);

    let task = Probe { fail_above: 1.01 };
    let method = flat(&task, &config);
    let outcomes = run(&method);
    let failed = outcomes.iter().filter(|r| r.failed).count() as u64;
    assert!(failed > 0);
    assert!(
        outcomes
            .iter()
            .filter(|r| r.failed)
            .all(|r| r.fitness[0].is_nan() && r.steps == 7)
    );
    let (next, m) = method.fold(&state, &noise, &items, &outcomes);
    assert_eq!(m.failed_rollouts, failed);
    assert_eq!(next[0].failed_rollouts, failed);
    // Failures rank lowest: the update now pushes θ0 down, away from them.
    assert!(next[0].theta[0] < state[0].theta[0]);
    assert!(m.networks[0].fitness_max <= 1.01);
}

/// A raised cancel flag stops a generation: no outcomes, no new state.
#[test]
fn a_cancelled_generation_gives_nothing() {
    let task = CartPole::new(&[16], 200);
    let method = flat(&task, &small_config());
    let noise = method.strategy.noise_table();
    let state = method.initial_state();
    let cancelled = AtomicBool::new(true);
    assert!(step(&method, &Threads::default(), &state, &noise, &cancelled).is_none());
}

#[test]
fn config_errors_name_the_field() {
    let bad = |c: EsConfig| Strategy::new(c).unwrap_err().field;
    let d = EsConfig::default;
    assert_eq!(
        bad(EsConfig {
            population: 7,
            ..d()
        }),
        "population"
    );
    assert_eq!(bad(EsConfig { sigma: 0.0, ..d() }), "sigma");
    assert_eq!(bad(EsConfig { beta2: 1.0, ..d() }), "beta2");
    assert_eq!(
        bad(EsConfig {
            obs_fraction: 2.0,
            ..d()
        }),
        "obs_fraction"
    );
    let e = toml::from_str::<EsConfig>("sigmaa = 0.1")
        .unwrap_err()
        .to_string();
    assert!(e.contains("sigmaa"), "{e}");
}

/// FNV-1a over the exact bits of some f32s.
fn bits_hash(values: &[f32]) -> u64 {
    shes::hash::Fnv1a::new().f32s(values).finish()
}

/// Pins the exact bits of the noise table and of three generations of
/// cart-pole training (MLP, tanh, ranks, Adam, observation statistics), so
/// that a platform, dependency or code change that alters them shows here.
/// Regenerate only for an intended change, and say so in the commit.
#[test]
fn training_matches_golden_hashes() {
    let noise = NoiseTable::new(3_000_000, 123);
    let table_hash = bits_hash(noise.slice(0, noise.len()));
    let task = CartPole::new(&[16], 200);
    let state = run(&task, &small_config(), 3, 2);
    let theta_hash = bits_hash(&state.theta);
    assert_eq!(
        (table_hash, theta_hash),
        (0xc63d_227e_6f10_13a7, 0x3784_f4b9_b215_4405),
        "new hashes: ({table_hash:#018x}, {theta_hash:#018x})"
    );
}
