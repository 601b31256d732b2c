//! A checkpoint opened with what it needs to act: its config, scene, robot,
//! learner and state, built once here for `shes eval`, `render`, `export`,
//! `sweep report` and the Python package.

use std::path::Path;

use anyhow::{Result, bail};

use super::{EvalReport, Learner, Resolved, TrainConfig, learner};
use crate::env::Scenario;
use crate::es::{EsState, checkpoint};
use crate::hash::Fingerprint;
use crate::sim::robot::RobotFiles;
use crate::sim::scene::Scene;

/// A trained policy with what it needs to act.
pub struct Trained {
    /// The config as the checkpoint records it, and resolved.
    pub config: TrainConfig,
    pub resolved: Resolved,
    pub world: Scenario,
    pub learner: Box<dyn Learner>,
    pub state: Vec<EsState>,
    /// The bits it was trained on (`None`: a checkpoint from before
    /// checkpoints recorded them).
    pub bits: Option<Fingerprint>,
}

impl Trained {
    /// The checkpoint at `path` with its config (from the checkpoint) and
    /// its scene and robot: the run folder's files when `path` lies in a run
    /// folder's `checkpoints/`, else the config's scene and `robot` (default
    /// the built-in Ant).
    pub fn open(path: &Path, robot: Option<RobotFiles>) -> Result<Trained> {
        let checkpoint::Checkpoint {
            config: config_text,
            bits,
            states,
        } = checkpoint::load(path)?;
        let config =
            TrainConfig::from_stored(&config_text, &format!("{} (its config)", path.display()))?;
        let resolved = config.resolve()?;
        let run = path
            .parent()
            .and_then(Path::parent)
            .filter(|run| run.join("config.toml").exists());
        let run_scene = run.map(|r| r.join("scene.toml")).filter(|p| p.exists());
        let scene = match run_scene {
            Some(p) => {
                crate::env::scenes::parse(&crate::fsutil::read_text(&p)?, &p.display().to_string())?
            }
            None => crate::env::scenes::load(&config.scene)?,
        };
        let robot = match run {
            Some(r) => super::run_robot(r, robot.as_ref())?,
            None => robot.unwrap_or_else(RobotFiles::ant),
        };
        let world = resolved.scenario(scene, robot.model()?);
        let learner = learner::build(&resolved, &world)?;
        let state = learner::state_from(learner.as_ref(), states)
            .map_err(|m| anyhow::anyhow!("{}: {m}", path.display()))?;
        Ok(Trained {
            config,
            resolved,
            world,
            learner,
            state,
            bits,
        })
    }

    /// A warning when this build's bits are not the checkpoint's (at
    /// `path`): what it does here is not quite what it did in training.
    pub fn bits_warning(&self, path: &Path) -> Result<Option<String>> {
        let now = super::bits::current(self.world.physics.solver)?;
        Ok(match self.bits {
            Some(b) if b == now => None,
            Some(b) => Some(format!(
                "warning: {} was trained on bits {b}, this build computes {now} (its physics or \
                 arithmetic differ): results may differ from training's",
                path.display()
            )),
            None => Some(format!(
                "note: {} records no bits fingerprint (written before checkpoints recorded one); \
                 this build computes {now}",
                path.display()
            )),
        })
    }

    /// The evaluation protocol ([`learner::evaluate`]): `episodes` episodes
    /// from `seed` (default: the run's), on the current thread pool; on
    /// Flagrun with `flags` when given.
    pub fn evaluate(
        &self,
        episodes: usize,
        seed: Option<u64>,
        flags: Option<&learner::FixedFlags>,
    ) -> Result<EvalReport> {
        anyhow::ensure!(episodes >= 1, "--episodes must be at least 1");
        if flags.is_some() && !matches!(self.world.scene, Scene::Flagrun(_)) {
            bail!("--flags: only a Flagrun checkpoint walks to flags");
        }
        Ok(learner::evaluate(
            self.learner.as_ref(),
            &self.world,
            &self.state,
            episodes,
            seed.unwrap_or(self.resolved.es.seed),
            flags,
        ))
    }

    /// `shes eval --json`'s object: the report, the generation, env steps,
    /// scene, the bits it was evaluated on (`bits_fingerprint`) and those
    /// the checkpoint was trained on (`checkpoint_bits_fingerprint`, null
    /// if it records none).
    pub fn eval_json(&self, report: &EvalReport) -> Result<serde_json::Value> {
        let mut v = serde_json::to_value(report)?;
        v["generation"] = self.state[0].generation.into();
        v["env_steps"] = self.state[0].env_steps.into();
        v["scene"] = self.config.scene.clone().into();
        v["bits_fingerprint"] = super::bits::current(self.world.physics.solver)?
            .to_string()
            .into();
        v["checkpoint_bits_fingerprint"] = serde_json::to_value(self.bits)?;
        Ok(v)
    }
}
