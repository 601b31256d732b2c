//! The optimiser's hot spots: the policy forward pass, a generation's
//! update (ask + tell, excluding rollouts), and building the noise table.
//! The same fixtures as `shes bench mlp|es|noise`.
//!
//!     cargo bench --bench es

use criterion::{Criterion, criterion_group, criterion_main};
use shes::bench::{EsFixture, mlp_fixture};
use shes::es::NoiseTable;

fn mlp_forward(c: &mut Criterion) {
    let (mlp, params, input) = mlp_fixture();
    let mut scratch = mlp.scratch();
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
    let fixture = EsFixture::new();
    c.bench_function("es_ask_tell_256_rollouts_75k_params", |b| {
        b.iter(|| fixture.update())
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
