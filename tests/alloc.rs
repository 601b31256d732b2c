//! What a rollout step allocates (a global allocator counts): the networks
//! nothing, their scratch reused; the env step only Rapier's own per-step
//! scratch (its island and solver buffers), a bounded number per physics
//! step, none of it ours.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use shes::env::{Mode, Scenario};
use shes::sim::robot::RobotModel;
use shes::train::{MethodKind, TrainConfig, learner};

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations per step of the paper's networks (`method`) acting and of the
/// env stepping, on `scene`, over `steps` steps after a warm-up of
/// `warmup` (buffers grown to their sizes).
fn allocations_per_step(
    scene: &str,
    method: MethodKind,
    warmup: usize,
    steps: usize,
) -> (f64, f64) {
    let scenario = Scenario::new(
        shes::env::scenes::load(scene).unwrap(),
        RobotModel::ant().unwrap(),
    );
    let config = TrainConfig {
        scene: scene.into(),
        method,
        ..TrainConfig::default()
    };
    let learner = learner::build(&config.resolve().unwrap(), &scenario).unwrap();
    let mut actor = learner.actor(&learner.initial_state());
    let mut env = scenario.env(Mode::Training);
    let mut obs = env.reset(1).to_vec();
    let (t, mut yaw) = env.torso_pose();
    let mut torso = [t[0], t[1]];
    let mut torques = vec![0.0f32; env.action_size()];
    let mut action = vec![0.0f64; env.action_size()];
    let (mut acting, mut stepping) = (0, 0);
    let count = || ALLOCATIONS.load(Ordering::Relaxed);
    for k in 0..warmup + steps {
        let before = count();
        actor.act(&obs, torso, yaw, &mut torques);
        let acted = count();
        for (a, t) in action.iter_mut().zip(&torques) {
            *a = f64::from(*t);
        }
        let step = env.step(&action);
        if k >= warmup {
            acting += acted - before;
            stepping += count() - acted;
        }
        assert!(!step.info.failed && !step.truncated && !step.terminated);
        torso = [step.info.torso[0], step.info.torso[1]];
        yaw = step.info.yaw;
        obs.copy_from_slice(step.obs);
    }
    let per_step = |n: u64| n as f64 / steps as f64;
    (per_step(acting), per_step(stepping))
}

/// Allocations per env step of the bare robot under random controls:
/// Rapier's step alone.
fn rapier_allocations_per_step() -> f64 {
    use shes::sim::physics::{Base, PhysicsConfig, World};
    let model = RobotModel::ant().unwrap();
    let controls = shes::sim::reference::random_controls(&model, 400, 3);
    let mut world = World::new(&model, &PhysicsConfig::default(), Base::Free);
    let mut counted = 0;
    for (k, c) in controls.iter().enumerate() {
        if k == 100 {
            counted = ALLOCATIONS.load(Ordering::Relaxed);
        }
        world.step(c).unwrap();
    }
    (ALLOCATIONS.load(Ordering::Relaxed) - counted) as f64 / 300.0
}

/// One test, so that no other test's allocations are counted with these.
#[test]
fn a_rollout_step_allocates_only_rapiers_scratch() {
    let rapier = rapier_allocations_per_step();
    println!("bare robot: allocations per env step {rapier:.2}");
    // 1.6 with patch 0013 (Rapier's per-step buffers reused; 30.8 before
    // it): what is left is contact pairs made as the feet touch down
    // (before 0013, 45 without the floor contacts' own path in
    // sim/floor_contacts). A lost reuse shows here.
    assert!(rapier <= 3.0, "{rapier} allocations per env step");
    for (scene, method) in [
        ("gather", MethodKind::Shes),
        ("maze", MethodKind::Shes),
        ("flagrun", MethodKind::Es),
    ] {
        let (acting, stepping) = allocations_per_step(scene, method, 100, 300);
        println!("{scene}: allocations per env step: acting {acting:.2}, stepping {stepping:.2}");
        assert_eq!(acting, 0.0, "{scene}: the networks allocated while acting");
        // The env adds nothing per step of its own (measured with patch
        // 0013: 0.0 to 0.5 against the bare robot's 1.6).
        assert!(
            stepping <= rapier + 0.5,
            "{scene}: {stepping} against Rapier's {rapier}"
        );
    }
}
