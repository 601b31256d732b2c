//! One env step (5 physics steps of 0.02 s) of the bare Ant under random
//! controls, the figure `shes bench physics` reports as env steps/s (the
//! figure of record); a plain harness, as criterion builds C.
//!
//!     cargo bench --bench physics

use shes::app::bench::time_per_call;
use shes::sim::physics::{Base, PhysicsConfig, World};
use shes::sim::reference::random_controls;
use shes::sim::robot::RobotModel;

fn main() {
    let model = RobotModel::ant().expect("built-in ant");
    let config = PhysicsConfig::default();
    let controls = random_controls(&model, 500, 1);
    let mut world = World::new(&model, &config, Base::Free);
    let mut k = 0;
    time_per_call("ant_env_step", 20, || {
        if k == controls.len() {
            // A new episode, as an env reset.
            world = World::new(&model, &config, Base::Free);
            k = 0;
        }
        let _ = world.step(&controls[k]);
        k += 1;
    });
}
