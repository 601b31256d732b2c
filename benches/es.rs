//! The optimiser's hot spots: the policy forward pass, a generation's
//! update (work items + fold, excluding rollouts), and building the noise table.
//! The same fixtures as `shes bench mlp|es|noise` (the figures of record);
//! a plain harness, as criterion builds C.
//!
//!     cargo bench --bench es

use shes::app::bench::{EsFixture, mlp_fixture, time_per_call};
use shes::es::NoiseTable;

fn main() {
    let (mlp, params, input) = mlp_fixture();
    let params = mlp.pack(&params);
    let mut scratch = mlp.scratch();
    let mut out = [0.0f32; 8];
    time_per_call("mlp_forward_30_256_256_8", 20, || {
        mlp.forward(
            std::hint::black_box(&params),
            std::hint::black_box(&input),
            &mut scratch,
            &mut out,
        );
        std::hint::black_box(out[0]);
    });
    let fixture = EsFixture::new();
    time_per_call("es_work_fold_256_rollouts_75k_params", 10, || {
        std::hint::black_box(fixture.update());
    });
    time_per_call("noise_table_build_25M", 5, || {
        std::hint::black_box(NoiseTable::new(25_000_000, 1).len());
    });
}
