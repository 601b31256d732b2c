//! One env step (5 physics steps of 0.02 s) of the bare Ant under random
//! controls, the figure `shes bench physics` reports as env steps/s.
//!
//!     cargo bench --bench physics

use criterion::{Criterion, criterion_group, criterion_main};
use shes::bench::random_controls;
use shes::physics::{Base, PhysicsConfig, World};
use shes::robot::RobotModel;

fn env_step(c: &mut Criterion) {
    let model = RobotModel::ant().expect("built-in ant");
    let config = PhysicsConfig::default();
    let controls = random_controls(&model, 500, 1);
    let mut world = World::new(&model, &config, Base::Free);
    let mut k = 0;
    c.bench_function("ant_env_step", |b| {
        b.iter(|| {
            if k == controls.len() {
                // A new episode, as an env reset.
                world = World::new(&model, &config, Base::Free);
                k = 0;
            }
            let _ = world.step(&controls[k]);
            k += 1;
        })
    });
}

criterion_group!(benches, env_step);
criterion_main!(benches);
