//! A new run: checked and built before anything is written
//! ([`NewRun::prepare`]), then written ([`NewRun::write`]).

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result, bail};

use super::provenance::Provenance;
use super::{Learner, Resolved, Run, TrainConfig, bits, learner};
use crate::env::Scenario;
use crate::es::{EsState, checkpoint};
use crate::hash::Fingerprint;
use crate::sim::robot::RobotFiles;

/// `state` with its primitive (the flat policy of a flat run; parameters
/// and observation statistics, Adam starts afresh) taken from the
/// checkpoint at `path`: a flat ES run's policy (a Flagrun walker) or a
/// SHES run's primitive.
fn with_primitive_from(
    learner: &dyn Learner,
    mut state: Vec<EsState>,
    path: &Path,
) -> Result<Vec<EsState>> {
    let primitive = learner.primitive();
    let states = checkpoint::load(path)
        .with_context(|| format!("init_primitive: cannot load {}", path.display()))?
        .states;
    let Some(source) = (match states.len() {
        1 => states.into_iter().next(),
        2 => states.into_iter().nth(1),
        _ => None,
    }) else {
        bail!("{}: neither an ES nor a SHES checkpoint", path.display());
    };
    let have = (source.theta.len(), source.obs.dim());
    let want = learner.shapes()[primitive];
    if have != want {
        bail!(
            "{}: its primitive has (parameters, inputs) {have:?}, this run's primitive {want:?} \
             (hidden, primitive_obs and the scene must give the same shape)",
            path.display()
        );
    }
    state[primitive].theta = source.theta;
    state[primitive].obs = source.obs;
    Ok(state)
}

/// A run checked and built, not yet written: every check a new run needs
/// but that of its folder, so that a caller making several (a sweep) can
/// check all of them before it writes any.
pub struct NewRun {
    config: TrainConfig,
    resolved: Resolved,
    scene_text: String,
    world: Scenario,
    learner: Box<dyn Learner>,
    state: Vec<EsState>,
    robot: RobotFiles,
    bits: Fingerprint,
}

impl NewRun {
    /// Resolves `config`, loads its scene, builds its learner and seeds its
    /// primitive (`init_primitive`); writes nothing.
    pub fn prepare(config: TrainConfig, robot: &RobotFiles) -> Result<NewRun> {
        let resolved = config.resolve()?;
        let (scene_text, file) = crate::env::scenes::text(&config.scene)?;
        let scene = crate::env::scenes::parse(&scene_text, &file)?;
        let world = resolved.scenario(scene, robot.model()?);
        let bits = bits::current(world.physics.solver)?;
        let learner = learner::build(&resolved, &world)?;
        let mut state = learner.initial_state();
        if let Some(path) = &resolved.init_primitive {
            state = with_primitive_from(learner.as_ref(), state, Path::new(path))?;
        }
        Ok(NewRun {
            config,
            resolved,
            scene_text,
            world,
            learner,
            state,
            robot: robot.clone(),
            bits,
        })
    }

    /// Writes the run into `dir` (created; must not hold a run already).
    pub fn write(self, dir: &Path, cancel: Arc<AtomicBool>) -> Result<Run> {
        check_free(dir)?;
        let write =
            |name: &str, bytes: &[u8]| crate::fsutil::write_atomically(&dir.join(name), bytes);
        std::fs::create_dir_all(dir.join("checkpoints"))
            .with_context(|| format!("cannot create {}", dir.display()))?;
        write("scene.toml", self.scene_text.as_bytes())?;
        write("robot.urdf", self.robot.urdf.as_bytes())?;
        write("robot.toml", self.robot.params.as_bytes())?;
        write("config.toml", self.config.to_toml().as_bytes())?;
        Provenance::new(self.bits, self.world.physics.solver).write(dir)?;
        let run = Run {
            dir: dir.to_path_buf(),
            config: self.config,
            resolved: self.resolved,
            world: self.world,
            learner: self.learner,
            state: self.state,
            cancel,
            writes: true,
            scene_text: self.scene_text,
            robot: self.robot,
            bits: self.bits,
            notice: None,
            bits_switch: None,
            pending_provenance: Default::default(),
            marks: None,
            last_generation: None,
        };
        if run.resolved.init_primitive.is_some() {
            // The seeded start, so that resuming never needs the seed file.
            run.checkpoint()?;
        }
        Ok(run)
    }
}

/// An error if `dir` holds a run already.
pub(super) fn check_free(dir: &Path) -> Result<()> {
    if dir.join("config.toml").exists() {
        bail!(
            "{} already holds a run: resume it with --resume, or choose another --out",
            dir.display()
        );
    }
    Ok(())
}
