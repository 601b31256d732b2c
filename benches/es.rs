//! The optimiser's hot spots: the policy forward pass, a generation's
//! update (ask + tell, excluding rollouts), and building the noise table.
//!
//!     cargo bench --bench es

use criterion::{Criterion, criterion_group, criterion_main};
use shes::es::task::Rollout;
use shes::es::{EsConfig, EsState, NoiseTable, Strategy};
use shes::policy::Mlp;
use shes::toy::Sphere;

fn mlp_forward(c: &mut Criterion) {
    // The Ant Gather primitive's shape: 30 inputs, 256 × 256, 8 torques.
    let mlp = Mlp::new(30, &[256, 256], 8, 30.0);
    let params = mlp.init(1);
    let mut scratch = mlp.scratch();
    let input: Vec<f32> = (0..30).map(|i| (i as f32 * 0.1).sin()).collect();
    let mut out = [0.0f32; 8];
    c.bench_function("mlp_forward_30_256_256_8", |b| {
        b.iter(|| {
            mlp.forward(
                std::hint::black_box(&params),
                std::hint::black_box(&input),
                &mut scratch,
                &mut out,
            );
            out[0]
        })
    });
}

fn generation_update(c: &mut Criterion) {
    let n = Mlp::new(30, &[256, 256], 8, 30.0).num_params();
    let task = Sphere::new(n);
    let config = EsConfig {
        noise_table_size: 20_000_000,
        ..EsConfig::default()
    };
    let strategy = Strategy::new(config.clone()).unwrap();
    let noise = NoiseTable::new(config.noise_table_size, 1);
    let state = EsState::new(&task, &config);
    let rollouts: Vec<Rollout> = (0..config.population)
        .map(|k| Rollout {
            fitness: ((k * 7919) % 256) as f64,
            steps: 500,
            failed: false,
            obs: None,
        })
        .collect();
    c.bench_function("es_ask_tell_256_rollouts_75k_params", |b| {
        b.iter(|| {
            let indices = strategy.ask(&state, &noise);
            strategy
                .tell(&state, &noise, &indices, &rollouts)
                .1
                .grad_norm
        })
    });
}

fn noise_table(c: &mut Criterion) {
    let mut g = c.benchmark_group("noise_table");
    g.sample_size(10);
    g.bench_function("build_25M", |b| {
        b.iter(|| NoiseTable::new(25_000_000, 1).len())
    });
    g.finish();
}

criterion_group!(benches, mlp_forward, generation_update, noise_table);
criterion_main!(benches);
