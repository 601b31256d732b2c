//! The training configuration: one flat table of keys, as `--set key=value`
//! takes them and as `RUN/config.toml` records them.
//!
//! Layers, later ones winning: the paper's defaults ([`TrainConfig::default`]),
//! `--config FILE.toml`, the named flags (`--scene`, `--method`,
//! `--controller`, `--seed`), then each `--set`. Unknown keys and bad values
//! are errors naming the key.

use serde::{Deserialize, Serialize};

use crate::es::EsConfig;
use crate::hrl::{ControllerKind, GoalEncoding, PrimitiveObs};
use crate::policy::Init;
use crate::sim::physics::Solver;
use crate::sim::randomize::Randomization;

/// What is trained: the config's `method`. (The ES seam that a method
/// implements is the trait [`crate::es::Method`].)
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum MethodKind {
    /// The hierarchy: controller and primitive co-evolved.
    Shes,
    /// One flat policy by S-ES (the baseline).
    Es,
}

impl MethodKind {
    /// The config's spelling (`method = "shes"`), also in run folder names
    /// and exported policies.
    pub fn name(self) -> &'static str {
        match self {
            MethodKind::Shes => "shes",
            MethodKind::Es => "es",
        }
    }

    /// The paper's name, for people.
    pub fn title(self) -> &'static str {
        match self {
            MethodKind::Shes => "SHES",
            MethodKind::Es => "S-ES",
        }
    }
}

/// Every setting of a run. Defaults: the paper's (appendix A.2.2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// A built-in scene (`maze`, `gather`, `flagrun`, `ant`) or a scene file
    /// (copied into the run folder).
    pub scene: String,
    pub method: MethodKind,
    pub controller: ControllerKind,
    pub goal_encoding: GoalEncoding,
    /// Directions of the one-hot controller; 0: the scene's sensor bins
    /// (Gather) or 8 (Maze).
    pub onehot_directions: usize,
    /// What the primitive reads after its goal inputs: `full` (the whole
    /// env observation) or `robot` (the robot's qpos and qvel only, as the
    /// authors' pre-trained runs; what `init_primitive` from a Flagrun
    /// walker needs).
    pub primitive_obs: PrimitiveObs,
    /// A checkpoint whose primitive (a Flagrun ES walker, or a SHES run's
    /// primitive) a new run starts from, with its observation statistics
    /// (`--init-primitive`): SHES seeds its primitive, flat ES its policy
    /// (to fine-tune a walker).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub init_primitive: Option<String>,
    /// Rollouts per generation.
    pub policies: usize,
    /// Episodes per rollout.
    pub episodes: usize,
    /// Env steps per episode (overrides the scene's).
    pub episode_steps: u64,
    pub noise_table_size: usize,
    pub noise_seed: u64,
    pub seed: u64,
    pub sigma: f32,
    pub lr: f32,
    /// SHES: each network's learning rate (default: `lr`); a primitive_lr
    /// of 0 freezes the primitive, its statistics too.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub controller_lr: Option<f32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub primitive_lr: Option<f32>,
    pub beta1: f32,
    pub beta2: f32,
    pub adam_epsilon: f32,
    pub l2: f32,
    pub action_noise: f32,
    /// Fraction of rollouts whose observations update the statistics.
    pub obs_fraction: f64,
    /// Env steps between controller steps (c).
    pub controller_interval: u64,
    /// Largest goal distance (k, metres).
    pub controller_distance: f64,
    /// Hidden layer sizes of every network.
    pub hidden: Vec<usize>,
    /// How every network's first parameters are drawn: `glorot` (the
    /// authors') or `normc` (OpenAI's starter, outputs near 0).
    pub init: Init,
    /// Generations between evaluations (0: never) and their episodes.
    pub eval_every: u64,
    pub eval_episodes: usize,
    /// Generations between checkpoints (the last one is always written).
    pub checkpoint_every: u64,
    /// Domain randomisation of training episodes (0: off; evaluation is
    /// always nominal): friction × U(1 ± f), contact stiffness and damping
    /// each × exp(U(±c)), link masses × U(1 ± m). See `sim::randomize`.
    #[serde(skip_serializing_if = "is_zero")]
    pub randomize_friction: f64,
    #[serde(skip_serializing_if = "is_zero")]
    pub randomize_contact: f64,
    #[serde(skip_serializing_if = "is_zero")]
    pub randomize_mass: f64,
    /// Each training episode's solver iterations uniform in 1..=this (0:
    /// off).
    #[serde(skip_serializing_if = "is_zero_count")]
    pub randomize_solver_iterations: usize,
    /// Each training episode's physics steps split into k substeps, k
    /// uniform in 1..=this (0: off).
    #[serde(skip_serializing_if = "is_zero_count")]
    pub randomize_substeps: usize,
    /// The physics' contact and limit model: `mujoco` (MuJoCo's soft
    /// constraints and Euler step, the paper's task) or `rapier` (Rapier's
    /// solver, closer to the continuous-time dynamics). A run recorded
    /// before the key existed was on `rapier` ([`TrainConfig::from_stored`]).
    pub solver: Solver,
}

fn is_zero_count(n: &usize) -> bool {
    *n == 0
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

impl Default for TrainConfig {
    fn default() -> Self {
        let es = EsConfig::default();
        TrainConfig {
            scene: "gather".into(),
            method: MethodKind::Shes,
            controller: ControllerKind::Direct,
            goal_encoding: GoalEncoding::Angle,
            onehot_directions: 0,
            primitive_obs: PrimitiveObs::default(),
            init_primitive: None,
            policies: es.population,
            episodes: es.episodes,
            episode_steps: 500,
            noise_table_size: es.noise_table_size,
            noise_seed: es.noise_seed,
            seed: 0,
            sigma: es.sigma,
            lr: es.lr,
            controller_lr: None,
            primitive_lr: None,
            beta1: es.beta1,
            beta2: es.beta2,
            adam_epsilon: es.adam_epsilon,
            l2: es.l2,
            action_noise: es.action_noise,
            obs_fraction: es.obs_fraction,
            controller_interval: 25,
            controller_distance: 5.0,
            hidden: crate::policy::DEFAULT_HIDDEN.to_vec(),
            init: Init::default(),
            eval_every: 10,
            eval_episodes: 10,
            checkpoint_every: 10,
            randomize_friction: 0.0,
            randomize_contact: 0.0,
            randomize_mass: 0.0,
            randomize_solver_iterations: 0,
            randomize_substeps: 0,
            solver: Solver::Mujoco,
        }
    }
}

/// Bounds that keep a typo from asking for all memory.
const MAX_LAYER: usize = 16_384;
const MAX_NOISE_TABLE: usize = 4_000_000_000;

/// Keys without a value by default (absent from a config that does not set
/// them).
const OPTIONAL_KEYS: [&str; 8] = [
    "controller_lr",
    "primitive_lr",
    "init_primitive",
    "randomize_friction",
    "randomize_contact",
    "randomize_mass",
    "randomize_solver_iterations",
    "randomize_substeps",
];

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{file}: {message}")]
    File { file: String, message: String },
    #[error("--set {key}: {message}")]
    Set { key: String, message: String },
    #[error("config: {key}: {message}")]
    Invalid { key: String, message: String },
}

/// A checked config in the typed parts each layer takes, made once by
/// [`TrainConfig::resolve`] and handed down: no layer below reads the flat
/// table.
#[derive(Clone, Debug, PartialEq)]
pub struct Resolved {
    /// The ES settings both networks share (SHES: the controller's
    /// learning rate is in [`ShesSettings`]).
    pub es: EsConfig,
    /// Domain randomisation of training episodes.
    pub randomize: Randomization,
    /// The physics' contact and limit model.
    pub solver: Solver,
    /// Env steps per episode (overrides the scene's).
    pub episode_steps: u64,
    /// Every network's hidden layers and first parameters.
    pub hidden: Vec<usize>,
    pub init: Init,
    pub method: MethodSettings,
    pub schedule: Schedule,
    /// A checkpoint whose primitive a new run starts from.
    pub init_primitive: Option<String>,
}

/// What is trained, with its own settings.
#[derive(Clone, Debug, PartialEq)]
pub enum MethodSettings {
    Shes(ShesSettings),
    /// Flat S-ES: [`Resolved::es`] says everything.
    Es,
}

/// The hierarchy's settings (the config's SHES-only keys).
#[derive(Clone, Debug, PartialEq)]
pub struct ShesSettings {
    pub controller: ControllerKind,
    pub goal_encoding: GoalEncoding,
    /// Directions of a one-hot controller; 0: the scene's.
    pub onehot_directions: usize,
    pub primitive_obs: PrimitiveObs,
    /// Env steps between controller steps (c) and the largest goal
    /// distance (k, metres).
    pub controller_interval: u64,
    pub controller_distance: f64,
    pub controller_lr: f32,
    /// 0 freezes the primitive.
    pub primitive_lr: f32,
}

/// When a run evaluates and checkpoints, in generations (0: never).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Schedule {
    pub eval_every: u64,
    pub eval_episodes: usize,
    pub checkpoint_every: u64,
}

impl Resolved {
    /// `scene` with this config's episode length and `robot`, on the
    /// default physics with this config's solver and randomisation: what the run's
    /// envs are made of.
    pub fn scenario(
        &self,
        scene: crate::sim::scene::Scene,
        robot: crate::sim::robot::RobotModel,
    ) -> crate::env::Scenario {
        let mut scenario =
            crate::env::Scenario::new(scene.with_episode_steps(self.episode_steps), robot);
        scenario.randomize = self.randomize;
        scenario.physics.solver = self.solver;
        scenario
    }
}

impl TrainConfig {
    /// Checks the values (the error names the key) and splits them into
    /// their typed parts.
    pub fn resolve(&self) -> Result<Resolved, ConfigError> {
        self.validate()?;
        let method = match self.method {
            MethodKind::Shes => MethodSettings::Shes(ShesSettings {
                controller: self.controller,
                goal_encoding: self.goal_encoding,
                onehot_directions: self.onehot_directions,
                primitive_obs: self.primitive_obs,
                controller_interval: self.controller_interval,
                controller_distance: self.controller_distance,
                controller_lr: self.controller_lr(),
                primitive_lr: self.primitive_lr(),
            }),
            MethodKind::Es => MethodSettings::Es,
        };
        Ok(Resolved {
            es: self.es(),
            randomize: self.randomization(),
            solver: self.solver,
            episode_steps: self.episode_steps,
            hidden: self.hidden.clone(),
            init: self.init,
            method,
            schedule: Schedule {
                eval_every: self.eval_every,
                eval_episodes: self.eval_episodes,
                checkpoint_every: self.checkpoint_every,
            },
            init_primitive: self.init_primitive.clone(),
        })
    }

    fn randomization(&self) -> Randomization {
        Randomization {
            friction: self.randomize_friction,
            contact: self.randomize_contact,
            mass: self.randomize_mass,
            solver_iterations: self.randomize_solver_iterations,
            substeps: self.randomize_substeps,
        }
    }

    fn es(&self) -> EsConfig {
        EsConfig {
            population: self.policies,
            episodes: self.episodes,
            sigma: self.sigma,
            lr: self.lr,
            beta1: self.beta1,
            beta2: self.beta2,
            adam_epsilon: self.adam_epsilon,
            l2: self.l2,
            action_noise: self.action_noise,
            obs_fraction: self.obs_fraction,
            noise_table_size: self.noise_table_size,
            noise_seed: self.noise_seed,
            seed: self.seed,
        }
    }

    fn controller_lr(&self) -> f32 {
        self.controller_lr.unwrap_or(self.lr)
    }

    fn primitive_lr(&self) -> f32 {
        self.primitive_lr.unwrap_or(self.lr)
    }

    /// Reads a config file (any subset of the keys).
    pub fn from_file(text: &str, file: &str) -> Result<TrainConfig, ConfigError> {
        toml::from_str(text).map_err(|e| ConfigError::File {
            file: file.into(),
            message: e.to_string(),
        })
    }

    /// Reads a config a run stored (its `config.toml`, a checkpoint's): as
    /// [`TrainConfig::from_file`], but one without `solver` was written
    /// before the key existed, when every run was on `rapier`.
    pub fn from_stored(text: &str, file: &str) -> Result<TrainConfig, ConfigError> {
        let bad = |e: toml::de::Error| ConfigError::File {
            file: file.into(),
            message: e.to_string(),
        };
        let mut table: toml::Table = toml::from_str(text).map_err(bad)?;
        table
            .entry("solver")
            .or_insert_with(|| Solver::Rapier.name().into());
        toml::Value::Table(table).try_into().map_err(bad)
    }

    /// The TOML text written to `RUN/config.toml` and into checkpoints.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a config always serialises")
    }

    /// Applies `key=value`; the value is a TOML literal (`0.05`, `[64, 64]`,
    /// `"maze"`), a bare word counting as a string.
    pub fn set(&mut self, assignment: &str) -> Result<(), ConfigError> {
        let (key, value) = assignment.split_once('=').ok_or_else(|| ConfigError::Set {
            key: assignment.into(),
            message: "expected key=value".into(),
        })?;
        let (key, value) = (key.trim(), value.trim());
        let parsed = toml::from_str::<toml::Table>(&format!("v = {value}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value.to_string()));
        self.set_value(key, parsed)
    }

    /// Sets `key` to a typed TOML value (a sweep file's `set` table).
    pub fn set_value(&mut self, key: &str, value: toml::Value) -> Result<(), ConfigError> {
        let err = |message: String| ConfigError::Set {
            key: key.into(),
            message,
        };
        let mut table = self.to_table();
        if !table.contains_key(key) && !OPTIONAL_KEYS.contains(&key) {
            let mut keys: Vec<&str> = table.keys().map(String::as_str).collect();
            keys.extend(OPTIONAL_KEYS.iter().filter(|k| !table.contains_key(**k)));
            keys.sort();
            return Err(err(format!(
                "unknown key; the keys are {}",
                keys.join(", ")
            )));
        }
        table.insert(key.to_string(), value);
        *self = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| err(e.message().to_string()))?;
        Ok(())
    }

    /// Sets every key of the TOML table `text` (`source` names it in
    /// errors), each as [`TrainConfig::set_value`] would.
    pub fn set_all(&mut self, text: &str, source: &str) -> Result<(), ConfigError> {
        let table: toml::Table = toml::from_str(text).map_err(|e| ConfigError::File {
            file: source.into(),
            message: e.to_string(),
        })?;
        for (key, value) in table {
            self.set_value(&key, value)?;
        }
        Ok(())
    }

    /// The config as a TOML table (its keys as `config.toml` writes them).
    pub fn to_table(&self) -> toml::Table {
        toml::from_str(&self.to_toml()).expect("round trip")
    }

    /// The first key, in name order, whose value differs between `self` and
    /// `other` (`None`: the same settings).
    pub fn first_difference(&self, other: &TrainConfig) -> Option<String> {
        let (a, b) = (self.to_table(), other.to_table());
        let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
        keys.sort();
        keys.into_iter().find(|k| a.get(*k) != b.get(*k)).cloned()
    }

    /// Checks the values; the error names the key.
    fn validate(&self) -> Result<(), ConfigError> {
        let bad = |key: &str, message: &str| {
            Err(ConfigError::Invalid {
                key: key.into(),
                message: message.into(),
            })
        };
        if self.solver == Solver::Mujoco {
            for (key, on) in [
                ("randomize_contact", self.randomize_contact != 0.0),
                (
                    "randomize_solver_iterations",
                    self.randomize_solver_iterations != 0,
                ),
            ] {
                if on {
                    return bad(
                        key,
                        "randomises a setting of the rapier solver, which solver = \"mujoco\" \
                         does not have (set solver = \"rapier\" to use it)",
                    );
                }
            }
        }
        // Before the ES checks, so that an odd count hears the whole rule.
        if self.method == MethodKind::Shes
            && (self.policies < 4 || !self.policies.is_multiple_of(4))
        {
            return bad(
                "policies",
                "SHES runs groups of four rollouts: must be a positive multiple of 4",
            );
        }
        self.es().validate().map_err(|e| ConfigError::Invalid {
            key: match e.field {
                "population" => "policies".into(),
                f => f.to_string(),
            },
            message: e.message,
        })?;
        if self.episode_steps == 0 {
            return bad("episode_steps", "must be at least 1");
        }
        self.randomization()
            .validate()
            .map_err(|e| ConfigError::Invalid {
                key: e.field.replace('.', "_"),
                message: e.message,
            })?;
        if self.controller_interval == 0 {
            return bad("controller_interval", "must be at least 1");
        }
        if !(self.controller_distance.is_finite() && self.controller_distance > 0.0) {
            return bad("controller_distance", "must be > 0");
        }
        if self.hidden.iter().any(|&n| n == 0 || n > MAX_LAYER) {
            return bad("hidden", &format!("layer sizes must be in 1..={MAX_LAYER}"));
        }
        if self.noise_table_size > MAX_NOISE_TABLE {
            return bad(
                "noise_table_size",
                &format!("at most {MAX_NOISE_TABLE} values (16 GB)"),
            );
        }
        if !(self.controller_lr().is_finite() && self.controller_lr() > 0.0) {
            return bad("controller_lr", "must be a finite number > 0");
        }
        if !(self.primitive_lr().is_finite() && self.primitive_lr() >= 0.0) {
            return bad(
                "primitive_lr",
                "must be a finite number >= 0 (0 freezes the primitive)",
            );
        }
        if self.method == MethodKind::Es {
            for (key, given) in [
                ("controller_lr", self.controller_lr.is_some()),
                ("primitive_lr", self.primitive_lr.is_some()),
            ] {
                if given {
                    return bad(key, "SHES only (the flat policy learns at lr)");
                }
            }
        }
        if self.eval_episodes == 0 && self.eval_every > 0 {
            return bad("eval_episodes", "must be at least 1 when evaluating");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rapier_solvers_randomisation_is_refused_on_the_mujoco_one() {
        for key in ["randomize_contact=0.5", "randomize_solver_iterations=4"] {
            let mut c = TrainConfig::default();
            c.set(key).unwrap();
            let e = c.resolve().unwrap_err().to_string();
            assert!(
                e.contains(key.split('=').next().unwrap()) && e.contains("rapier"),
                "{e}"
            );
            c.set("solver=\"rapier\"").unwrap();
            assert!(c.resolve().is_ok());
        }
        // A stored config without the key is a rapier run's; a user's, mujoco.
        let stored = TrainConfig::from_stored("policies = 16\n", "run/config.toml").unwrap();
        assert_eq!(stored.solver, Solver::Rapier);
        let user = TrainConfig::from_file("policies = 16\n", "mine.toml").unwrap();
        assert_eq!(user.solver, Solver::Mujoco);
    }

    #[test]
    fn every_key_is_documented_in_docs_config_md() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/config.md");
        let doc = std::fs::read_to_string(&path).unwrap();
        let table = TrainConfig::default().to_table();
        let keys = table
            .keys()
            .map(String::as_str)
            .chain(OPTIONAL_KEYS.iter().copied());
        let missing: Vec<&str> = keys
            .filter(|k| !doc.contains(&format!("| `{k}` |")))
            .collect();
        assert!(
            missing.is_empty(),
            "{} has no row for {missing:?}",
            path.display()
        );
    }

    #[test]
    fn defaults_are_the_papers() {
        let c = TrainConfig::default();
        assert_eq!(
            (
                c.policies,
                c.episodes,
                c.episode_steps,
                c.controller_interval
            ),
            (256, 5, 500, 25)
        );
        assert_eq!(
            (c.sigma, c.lr, c.l2, c.action_noise),
            (0.02, 0.01, 0.005, 0.01)
        );
        assert_eq!(
            (c.controller_distance, c.noise_table_size),
            (5.0, 250_000_000)
        );
        assert!(c.resolve().is_ok());
    }

    #[test]
    fn resolves_into_the_parts_each_layer_takes() {
        let mut c = TrainConfig::default();
        c.set("lr=0.03").unwrap();
        c.set("primitive_lr=0").unwrap();
        c.set("randomize_mass=0.1").unwrap();
        c.set("eval_every=7").unwrap();
        let r = c.resolve().unwrap();
        assert_eq!((r.es.population, r.es.lr), (c.policies, 0.03));
        assert_eq!((r.randomize.mass, r.schedule.eval_every), (0.1, 7));
        let MethodSettings::Shes(shes) = &r.method else {
            panic!("{:?}", r.method)
        };
        // The controller's rate falls back on lr; the primitive's is its own.
        assert_eq!((shes.controller_lr, shes.primitive_lr), (0.03, 0.0));
        c.primitive_lr = None;
        c.set("method=es").unwrap();
        assert_eq!(c.resolve().unwrap().method, MethodSettings::Es);
    }

    #[test]
    fn set_parses_by_key_and_names_bad_keys() {
        let mut c = TrainConfig::default();
        c.set("lr=0.05").unwrap();
        c.set("hidden = [64, 32]").unwrap();
        c.set("scene=maze").unwrap();
        c.set("method=es").unwrap();
        assert_eq!(
            (c.lr, c.hidden.clone(), c.scene.as_str(), c.method),
            (0.05, vec![64, 32], "maze", MethodKind::Es)
        );
        // The earlier defaults stay a key away.
        assert_eq!(
            (c.init, c.goal_encoding),
            (Init::Glorot, GoalEncoding::Angle)
        );
        c.set("init=normc").unwrap();
        c.set("goal_encoding=angle_dc").unwrap();
        assert_eq!(
            (c.init, c.goal_encoding),
            (Init::Normc, GoalEncoding::AngleDc)
        );
        let e = c.set("init=xavier").unwrap_err().to_string();
        assert!(e.contains("init"), "{e}");
        let e = c.set("learning_rate=0.1").unwrap_err().to_string();
        assert!(
            e.contains("learning_rate") && e.contains("unknown key"),
            "{e}"
        );
        let e = c.set("policies=lots").unwrap_err().to_string();
        assert!(e.contains("policies"), "{e}");
        let e = c.set("lr").unwrap_err().to_string();
        assert!(e.contains("key=value"), "{e}");
        c.set("policies=30").unwrap();
        c.method = MethodKind::Shes;
        let e = c.resolve().unwrap_err().to_string();
        assert!(e.contains("policies"), "{e}");
    }

    #[test]
    fn files_round_trip_and_reject_unknown_keys() {
        let c = TrainConfig {
            seed: 7,
            ..TrainConfig::default()
        };
        assert_eq!(TrainConfig::from_file(&c.to_toml(), "x").unwrap(), c);
        let partial = TrainConfig::from_file("policies = 16\n", "p.toml").unwrap();
        assert_eq!(partial.policies, 16);
        let e = TrainConfig::from_file("polices = 16\n", "p.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("p.toml") && e.contains("polices"), "{e}");
    }

    #[test]
    fn randomisation_is_off_unless_set_and_reaches_training_envs_only() {
        let mut c = TrainConfig::default();
        assert!(!c.to_toml().contains("randomize"), "off leaves no key");
        // Contact softness is the rapier solver's.
        c.set("solver=\"rapier\"").unwrap();
        c.set("randomize_contact=0.7").unwrap();
        c.set("randomize_friction=0.2").unwrap();
        assert_eq!(TrainConfig::from_file(&c.to_toml(), "x").unwrap(), c);
        let robot = crate::sim::robot::RobotModel::ant().unwrap();
        let scene = crate::env::scenes::load("flagrun").unwrap();
        let scenario = c.resolve().unwrap().scenario(scene, robot);
        assert_eq!(scenario.randomize.contact, 0.7);
        assert_eq!(scenario.randomize.friction, 0.2);

        // A training episode's physics differs from the nominal one; an
        // evaluation episode's does not.
        use crate::env::Mode;
        let mut nominal = crate::env::Scenario::new(scenario.scene.clone(), scenario.robot.clone());
        nominal.physics = scenario.physics.clone();
        let run = |s: &crate::env::Scenario, mode: Mode| {
            let mut env = s.env(mode);
            env.reset(11);
            for _ in 0..20 {
                env.step(&[0.4, -0.6, 0.4, 0.6, -0.4, 0.6, -0.4, -0.6]);
            }
            env.torso_pose().0
        };
        assert_ne!(
            run(&scenario, Mode::Training),
            run(&nominal, Mode::Training)
        );
        assert_eq!(
            run(&scenario, Mode::Evaluation),
            run(&nominal, Mode::Evaluation)
        );

        c.randomize_mass = 1.5;
        let e = c.resolve().unwrap_err().to_string();
        assert!(e.contains("randomize_mass"), "{e}");
    }
}
