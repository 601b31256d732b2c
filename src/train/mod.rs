//! Training as a product: a run folder, one generation after another, with
//! progress, metrics, checkpoints, evaluations and a learning curve.
//!
//! A run folder holds:
//! - `config.toml`: the resolved [`TrainConfig`];
//! - `scene.toml`: the scene file the run uses (resuming reads this copy);
//! - `robot.urdf`, `robot.toml`: the robot's files (resuming, evaluating
//!   and drawing use these; another robot given is an error);
//! - `provenance.toml`: the shes version, the creation time and the bits
//!   fingerprint the run trains on ([`provenance`], [`bits`]);
//! - `metrics.jsonl`: one JSON object per generation ([`MetricsLine`]);
//! - `checkpoints/gen-NNNNNN.ckpt` every `checkpoint_every` generations and
//!   at the end, `checkpoints/latest.ckpt` always the newest. A checkpoint's
//!   bytes depend only on the config, seed and generation (never the clock or
//!   the thread count), so two identical runs write identical files;
//! - `learning_curve.svg` at the end (`shes plot RUN` redraws it);
//! - `tb/events.out.tfevents.<time>.shes`: the metrics for TensorBoard
//!   ([`tensorboard`]), rebuilt from `metrics.jsonl` by each session.
//!
//! Ctrl-C (SIGINT) or SIGTERM stops the generation in flight, writes
//! `latest.ckpt` of the last completed one and exits with 130 (143);
//! `--resume RUN` continues bit-identically, on the same bits: a build
//! whose bits fingerprint differs from the run's is refused unless it is
//! told to go on ([`NewBits::Accept`]), and the switch is recorded.

pub mod bits;
pub mod chart;
pub mod config;
pub mod export;
pub mod flat;
pub mod learner;
pub mod new_run;
pub mod plot;
pub mod provenance;
pub mod session;
pub mod sweep;
pub mod tensorboard;
pub mod trained;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde::Serialize;

pub use config::{MethodKind, MethodSettings, Resolved, Schedule, ShesSettings, TrainConfig};
pub use learner::{EvalReport, GenerationMetrics, Learner};
pub use new_run::NewRun;
pub use trained::Trained;

use crate::env::Scenario;
use crate::es::evaluator::{self, Evaluator};
use crate::es::{EsState, NoiseTable, checkpoint};
use crate::hash::Fingerprint;
use crate::sim::robot::RobotFiles;
use provenance::{BitsSwitch, Provenance};

/// One line of `metrics.jsonl`.
#[derive(Debug, Serialize)]
pub struct MetricsLine {
    #[serde(flatten)]
    pub generation: GenerationMetrics,
    /// Seconds this generation took, and env steps per second in it.
    pub wall_s: f64,
    pub env_steps_per_s: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eval_score: Option<f64>,
    /// Standard deviation of the evaluation's episode scores.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eval_score_std: Option<f64>,
    /// The authors' score (Gather: best running total), see `EvalReport`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eval_score_best: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eval_goal_reach_rate: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eval_mean_progress: Option<f64>,
    /// On the first generation after a resume on other bits: the switch.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bits_switch: Option<BitsSwitch>,
}

/// What a resume does when this build's bits differ from the run's.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum NewBits {
    /// An error naming both fingerprints.
    #[default]
    Refuse,
    /// Go on, and record the switch (`train --accept-new-bits`).
    Accept,
}

impl NewBits {
    /// What a command's `--accept-new-bits` flag asks for.
    pub fn accepted_if(flag: bool) -> NewBits {
        if flag {
            NewBits::Accept
        } else {
            NewBits::Refuse
        }
    }
}

/// How a training session ended.
#[derive(Debug, PartialEq, Eq)]
pub enum Outcome {
    Finished,
    /// Ctrl-C: the last completed generation is checkpointed.
    Interrupted,
}

/// A run: its folder, configuration, what it trains and where it stands.
pub struct Run {
    pub dir: PathBuf,
    /// The config as `config.toml` records it, and resolved.
    pub config: TrainConfig,
    pub resolved: Resolved,
    pub world: Scenario,
    pub learner: Box<dyn Learner>,
    /// One state per network (SHES: controller, primitive).
    pub state: Vec<EsState>,
    pub cancel: Arc<AtomicBool>,
    /// Whether this process writes the folder (every process but MPI's
    /// ranks other than 0, which train the same state in step).
    pub writes: bool,
    /// The scene file's text and the robot's files, as the folder holds
    /// them (what another process needs to build the same run).
    pub scene_text: String,
    pub robot: RobotFiles,
    /// The bits this process trains on (its checkpoints record them).
    pub bits: Fingerprint,
    /// What opening the run found worth saying (an old run without a
    /// fingerprint, an accepted switch), for the caller to show.
    pub notice: Option<String>,
    /// The accepted switch, until a metrics line has recorded it.
    bits_switch: Option<BitsSwitch>,
    /// What `provenance.toml` is to say once this session has trained a
    /// generation on these bits: written with the first checkpoint, so a
    /// session that trains nothing records nothing.
    pending_provenance: std::sync::Mutex<Option<Provenance>>,
    /// The generations whose checkpoints are kept as `gen-NNNNNN.ckpt`
    /// (a sweep's marks); `None`: every `checkpoint_every` and the last.
    pub marks: Option<Vec<u64>>,
    /// The generation the run trains to in the end when its sessions stop
    /// short of it (a sweep's one generation at a time): the closing
    /// evaluation is there, not at every session's end. `None`: each
    /// session's target.
    pub last_generation: Option<u64>,
}

/// The robot of the run in `dir`: the files it recorded, or for a run made
/// before runs recorded them, `given` or the built-in Ant. A `given` robot
/// that differs from the recorded one is an error naming both.
pub fn run_robot(dir: &Path, given: Option<&RobotFiles>) -> Result<RobotFiles> {
    let (urdf, params) = (dir.join("robot.urdf"), dir.join("robot.toml"));
    if !(urdf.exists() && params.exists()) {
        return Ok(given.cloned().unwrap_or_else(RobotFiles::ant));
    }
    let recorded = RobotFiles::read(&urdf, &params)?;
    if let Some(g) = given.filter(|g| !g.same_robot(&recorded)) {
        bail!(
            "{} was trained with the robot of {} and {}, not that of {} and {}",
            dir.display(),
            urdf.display(),
            params.display(),
            g.urdf_name,
            g.params_name
        );
    }
    Ok(recorded)
}

impl Run {
    /// A new run in `dir` (created; must not hold a run already): nothing
    /// is written unless every check passes.
    pub fn create(
        dir: &Path,
        config: TrainConfig,
        robot: &RobotFiles,
        cancel: Arc<AtomicBool>,
    ) -> Result<Run> {
        // Before the build: the folder is the cheaper check.
        new_run::check_free(dir)?;
        NewRun::prepare(config, robot)?.write(dir, cancel)
    }

    /// The run in `dir`, at its latest checkpoint (or its start if it has
    /// none yet), on this build's bits if they are the run's or `new_bits`
    /// accepts them.
    pub fn open(
        dir: &Path,
        robot: Option<&RobotFiles>,
        cancel: Arc<AtomicBool>,
        new_bits: NewBits,
    ) -> Result<Run> {
        let config_path = dir.join("config.toml");
        let text = std::fs::read_to_string(&config_path)
            .with_context(|| format!("{} is not a run folder (no config.toml)", dir.display()))?;
        let config = TrainConfig::from_stored(&text, &config_path.display().to_string())?;
        let scene_path = dir.join("scene.toml");
        let scene_text = crate::fsutil::read_text(&scene_path)?;
        let robot = run_robot(dir, robot)?;
        let mut run = Run::assemble(dir, config, scene_text, robot, cancel, true)?;
        let latest = dir.join("checkpoints/latest.ckpt");
        let mut trained_on = None;
        if latest.exists() {
            let checkpoint::Checkpoint {
                config: saved_config,
                bits,
                states,
            } = checkpoint::load(&latest)?;
            trained_on = bits;
            // Compared as settings, not text: a key added since the run
            // began takes its default on both sides.
            let saved = TrainConfig::from_stored(&saved_config, &latest.display().to_string())?;
            if saved != run.config {
                bail!(
                    "{}: its config differs from {}",
                    latest.display(),
                    config_path.display()
                );
            }
            run.state = learner::state_from(run.learner.as_ref(), states)
                .map_err(|m| anyhow::anyhow!("{}: {m}", latest.display()))?;
        }
        run.check_bits(trained_on, new_bits)?;
        Ok(run)
    }

    /// Compares this build's bits with those the run was trained on (its
    /// latest checkpoint's, else those its provenance file records), and
    /// keeps what `provenance.toml` is to say for the first checkpoint.
    fn check_bits(
        &mut self,
        checkpoint_bits: Option<Fingerprint>,
        new_bits: NewBits,
    ) -> Result<()> {
        let g = self.generation();
        let (dir, bits) = (self.dir.display(), self.bits);
        let recorded = Provenance::read(&self.dir)?;
        let trained_on = checkpoint_bits.or(recorded.as_ref().map(|p| p.bits_fingerprint));
        let Some(old) = trained_on else {
            self.notice = Some(format!(
                "note: {dir} records no bits fingerprint (made before runs recorded one); \
                 generations after {g} train on bits {bits}, recorded in {} with its next \
                 checkpoint",
                provenance::FILE
            ));
            let solver = self.world.physics.solver;
            let mut p = recorded.unwrap_or_else(|| Provenance::new(bits, solver));
            p.bits_fingerprint = bits;
            p.unfingerprinted_until_generation = Some(g);
            self.pending_provenance = std::sync::Mutex::new(Some(p));
            return Ok(());
        };
        if old == bits {
            return Ok(());
        }
        if new_bits == NewBits::Refuse {
            bail!(
                "{dir} records bits {old}, and this build computes {bits}: its physics or \
                 arithmetic differ, so resuming would make the run two experiments in one. Start a \
                 new run, resume with the build that made it, or pass --accept-new-bits to go on \
                 here (the switch is recorded in {} and metrics.jsonl)",
                provenance::FILE
            );
        }
        let solver = self.world.physics.solver;
        let mut p = recorded.unwrap_or_else(|| Provenance::new(old, solver));
        p.bits_fingerprint = old;
        let switch = p.switch(g, bits);
        self.pending_provenance = std::sync::Mutex::new(Some(p));
        self.notice = Some(format!(
            "note: {dir} was trained on bits {old} up to generation {g}; it goes on on bits \
             {bits} (recorded in {} with its next checkpoint)",
            provenance::FILE
        ));
        self.bits_switch = Some(switch);
        Ok(())
    }

    /// The run another process holds, to train in step with it without
    /// writing anything: its config, scene and robot files and its state
    /// as checkpoint bytes.
    pub fn follower(
        dir: &Path,
        config_text: &str,
        scene_text: String,
        robot: RobotFiles,
        checkpoint_bytes: &[u8],
        cancel: Arc<AtomicBool>,
    ) -> Result<Run> {
        let origin = format!("{} (from the writing process)", dir.display());
        let config = TrainConfig::from_stored(config_text, &origin)?;
        let mut run = Run::assemble(dir, config, scene_text, robot, cancel, false)?;
        let checkpoint::Checkpoint { bits, states, .. } =
            checkpoint::decode(checkpoint_bytes, &origin)?;
        // The writing process encodes with its own bits: every process
        // must compute the same ones, or the generations are no one's.
        if bits != Some(run.bits) {
            bail!(
                "{origin}: the writing process trains on bits {}, this one computes {}: \
                 run every process with the same build on the same kind of machine",
                bits.map_or("(none)".into(), |b| b.to_string()),
                run.bits
            );
        }
        run.state = learner::state_from(run.learner.as_ref(), states)
            .map_err(|m| anyhow::anyhow!("{origin}: {m}"))?;
        Ok(run)
    }

    /// A run of `config` on the scene in `scene_text` (as `dir`'s
    /// scene.toml) and `robot`, at its start.
    fn assemble(
        dir: &Path,
        config: TrainConfig,
        scene_text: String,
        robot: RobotFiles,
        cancel: Arc<AtomicBool>,
        writes: bool,
    ) -> Result<Run> {
        let resolved = config.resolve()?;
        let scene_file = dir.join("scene.toml").display().to_string();
        let scene = crate::env::scenes::parse(&scene_text, &scene_file)?;
        let world = resolved.scenario(scene, robot.model()?);
        let bits = bits::current(world.physics.solver)?;
        let learner = learner::build(&resolved, &world)?;
        Ok(Run {
            dir: dir.to_path_buf(),
            state: learner.initial_state(),
            config,
            resolved,
            world,
            learner,
            cancel,
            writes,
            scene_text,
            robot,
            bits,
            notice: None,
            bits_switch: None,
            pending_provenance: Default::default(),
            marks: None,
            last_generation: None,
        })
    }

    /// The state as checkpoint bytes (what [`checkpoint::save`] writes).
    pub fn checkpoint_bytes(&self) -> Vec<u8> {
        let states: Vec<&EsState> = self.state.iter().collect();
        checkpoint::encode(&self.config.to_toml(), Some(self.bits), &states)
    }

    /// Generations completed.
    pub fn generation(&self) -> u64 {
        self.state[0].generation
    }

    fn checkpoint(&self) -> Result<()> {
        if !self.writes {
            return Ok(());
        }
        let bytes_config = self.config.to_toml();
        let states: Vec<&EsState> = self.state.iter().collect();
        let g = self.generation();
        let pending = self
            .pending_provenance
            .lock()
            .map_or(None, |mut p| p.take());
        if let Some(p) = pending {
            p.write(&self.dir)?;
        }
        let dir = self.dir.join("checkpoints");
        if self.marks.as_ref().is_none_or(|m| m.contains(&g)) {
            checkpoint::save(
                &dir.join(format!("gen-{g:06}.ckpt")),
                &bytes_config,
                Some(self.bits),
                &states,
            )?;
        }
        checkpoint::save(
            &dir.join("latest.ckpt"),
            &bytes_config,
            Some(self.bits),
            &states,
        )?;
        Ok(())
    }

    /// Drops metrics lines past the state's generation (written after the
    /// last checkpoint by a session that was then killed).
    fn trim_metrics(&self) -> Result<()> {
        let path = self.dir.join("metrics.jsonl");
        let Ok(text) = std::fs::read_to_string(&path) else {
            return Ok(());
        };
        let g = self.generation();
        let kept: Vec<&str> = text
            .lines()
            .filter(|l| {
                serde_json::from_str::<serde_json::Value>(l)
                    .ok()
                    .and_then(|v| v["generation"].as_u64())
                    .is_some_and(|n| n <= g)
            })
            .collect();
        let mut out = kept.join("\n");
        if !out.is_empty() {
            out.push('\n');
        }
        crate::fsutil::write_atomically(&path, out.as_bytes())?;
        Ok(())
    }

    /// Trains until generation `generations` (a total, not a count), or until
    /// Ctrl-C, evaluating each generation's work items on `evaluator`.
    /// `noise` must be the table the config names.
    pub fn train_until(
        &mut self,
        generations: u64,
        noise: &NoiseTable,
        evaluator: &dyn Evaluator,
        quiet: bool,
    ) -> Result<Outcome> {
        let quiet = quiet || !self.writes;
        let mut tb = None;
        if self.writes {
            self.trim_metrics()?;
            tb = Some(tensorboard::Writer::rebuild(&self.dir)?);
        }
        let start_generation = self.generation();
        if start_generation >= generations {
            return self.already_there(generations, quiet);
        }
        let metrics = self.writes.then(|| self.dir.join("metrics.jsonl"));
        let per_item = self.learner.episodes_per_item() as u64;
        let per_generation = self.resolved.es.population as u64 * per_item;
        let progress = Progress::new(generations, start_generation, per_generation, quiet);
        let mut last_saved = start_generation;
        let session = Instant::now();
        while self.generation() < generations {
            let t0 = Instant::now();
            let under_way = self.generation() + 1;
            let (learner, state, cancel) = (self.learner.as_ref(), &self.state, &self.cancel);
            let items_done = evaluator.items_done();
            let stepped = std::thread::scope(|scope| {
                // The bar follows the work items until the step ends (the
                // channel closes, waking the ticker at once).
                let (done, finished) = std::sync::mpsc::channel::<()>();
                let progress = &progress;
                if progress.bar.is_some() {
                    scope.spawn(move || {
                        let tick = std::time::Duration::from_millis(200);
                        while finished.recv_timeout(tick)
                            == Err(std::sync::mpsc::RecvTimeoutError::Timeout)
                        {
                            let episodes = items_done.load(Ordering::Relaxed) * per_item;
                            progress.within(under_way, episodes, &t0);
                        }
                    });
                }
                let stepped = evaluator::step(learner, evaluator, state, noise, cancel);
                drop(done);
                stepped
            });
            let Some((next, m)) = stepped else {
                break;
            };
            self.state = next;
            let Some(metrics) = metrics.as_deref() else {
                continue;
            };
            let mut line = self.metrics_line(GenerationMetrics::new(&m), &t0, generations);
            line.bits_switch = self.bits_switch.take();
            // Opened for each line (see `fsutil::append`).
            crate::fsutil::append(
                metrics,
                format!("{}\n", serde_json::to_string(&line)?).as_bytes(),
            )?;
            if let Some(tb) = tb.as_mut() {
                tb.append(&serde_json::to_value(&line)?)?;
            }
            let g = self.generation();
            if g.is_multiple_of(self.resolved.schedule.checkpoint_every.max(1)) || g == generations
            {
                self.checkpoint()?;
                last_saved = g;
            }
            progress.generation(&line, session.elapsed().as_secs_f64(), start_generation);
        }
        progress.finish();
        self.stop(generations, last_saved, quiet)
    }

    /// A run already at (or past) `generations`: `--generations 0` on a new
    /// run writes its untrained start, to evaluate or draw (and an empty
    /// metrics file to plot).
    fn already_there(&self, generations: u64, quiet: bool) -> Result<Outcome> {
        if self.writes && !self.dir.join("checkpoints/latest.ckpt").exists() {
            self.checkpoint()?;
            crate::fsutil::append(&self.dir.join("metrics.jsonl"), b"")?;
            plot::write(&self.dir)?;
        }
        if !quiet {
            eprintln!(
                "{}: already at generation {} (asked for {generations})",
                self.dir.display(),
                self.generation()
            );
        }
        Ok(Outcome::Finished)
    }

    /// The metrics line of the generation just completed (started at
    /// `t0`), with the evaluation protocol's result when one is due.
    fn metrics_line(&self, m: GenerationMetrics, t0: &Instant, generations: u64) -> MetricsLine {
        let g = self.generation();
        let every = self.resolved.schedule.eval_every;
        let last = self.last_generation.unwrap_or(generations);
        let eval = (every > 0 && (g.is_multiple_of(every) || g == last)).then(|| {
            learner::evaluate(
                self.learner.as_ref(),
                &self.world,
                &self.state,
                self.resolved.schedule.eval_episodes,
                self.resolved.es.seed,
                None,
            )
        });
        let wall_s = t0.elapsed().as_secs_f64();
        MetricsLine {
            env_steps_per_s: m.generation_env_steps as f64 / wall_s,
            wall_s,
            eval_score: eval.as_ref().map(|e| e.score),
            eval_score_std: eval.as_ref().map(|e| e.score_std),
            eval_mean_progress: eval.as_ref().and_then(|e| e.mean_progress),
            eval_score_best: eval.as_ref().and_then(|e| e.score_best),
            eval_goal_reach_rate: eval.as_ref().and_then(|e| e.goal_reach_rate),
            generation: m,
            bits_switch: None,
        }
    }

    /// After the loop: the last generation checkpointed and the curve drawn
    /// (by the writer); interrupted if it stopped short of `generations`.
    fn stop(&self, generations: u64, last_saved: u64, quiet: bool) -> Result<Outcome> {
        let interrupted = self.generation() < generations;
        if self.writes {
            if self.generation() != last_saved || !self.dir.join("checkpoints/latest.ckpt").exists()
            {
                self.checkpoint()?;
            }
            plot::write(&self.dir).with_context(|| {
                format!("cannot draw the learning curve of {}", self.dir.display())
            })?;
        }
        if !interrupted {
            if !quiet {
                eprintln!(
                    "done: {} at generation {}; learning curve in {}",
                    self.dir.display(),
                    self.generation(),
                    self.dir.join("learning_curve.svg").display()
                );
            }
            return Ok(Outcome::Finished);
        }
        if !quiet {
            eprintln!(
                "interrupted: {} holds generation {}",
                self.dir.join("checkpoints/latest.ckpt").display(),
                self.generation()
            );
        }
        Ok(Outcome::Interrupted)
    }
}

/// A progress bar on a terminal, plain lines otherwise, nothing if quiet.
/// The bar counts episodes (those of finished rollouts), so that it moves
/// within a generation and its ETA comes from the measured rate.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    plain: bool,
    total: u64,
    per_generation: u64,
}

impl Progress {
    fn new(total: u64, done: u64, per_generation: u64, quiet: bool) -> Progress {
        let tty = std::io::stderr().is_terminal();
        let bar = (!quiet && tty).then(|| {
            let bar = indicatif::ProgressBar::new(total * per_generation);
            bar.set_position(done * per_generation);
            bar.set_style(
                indicatif::ProgressStyle::with_template("{bar:30} {prefix} | {msg} | ETA {eta}")
                    .expect("a valid template"),
            );
            bar.set_prefix(format!("gen {done}/{total}"));
            bar.set_message("starting");
            bar
        });
        Progress {
            bar,
            plain: !quiet && !tty,
            total,
            per_generation,
        }
    }

    /// Generation `generation` is under way, `episodes` of its episodes
    /// done, since `start`.
    fn within(&self, generation: u64, episodes: u64, start: &Instant) {
        let Some(bar) = &self.bar else { return };
        let episodes = episodes.min(self.per_generation);
        bar.set_position((generation - 1) * self.per_generation + episodes);
        bar.set_prefix(format!(
            "gen {generation}/{} ({episodes}/{} episodes, {:.0} s)",
            self.total,
            self.per_generation,
            start.elapsed().as_secs_f64()
        ));
    }

    fn generation(&self, line: &MetricsLine, elapsed: f64, start_generation: u64) {
        let m = &line.generation;
        let mut msg = format!(
            "{:.2} M steps, {:.0} steps/s, fitness {:.3} (max {:.3})",
            m.env_steps as f64 / 1e6,
            line.env_steps_per_s,
            m.controller_fitness_mean,
            m.controller_fitness_max
        );
        if let Some(p) = m.primitive_fitness_mean {
            msg.push_str(&format!(", primitive {p:.1}"));
        }
        if let Some(e) = line.eval_score {
            msg.push_str(&format!(", eval {e:.2}"));
        }
        if let Some(bar) = &self.bar {
            bar.set_position(m.generation * self.per_generation);
            bar.set_prefix(format!("gen {}/{}", m.generation, self.total));
            bar.set_message(msg);
        } else if self.plain {
            let done = m.generation - start_generation;
            let eta = elapsed / done as f64 * (self.total - m.generation) as f64;
            eprintln!(
                "gen {}/{} | {msg} | ETA {:.0} s",
                m.generation, self.total, eta
            );
        }
    }

    /// Leaves the bar where training stopped (a full bar only if it ran to
    /// the end).
    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.abandon();
        }
    }
}

/// The default run folder: `runs/<scene>-<method>-<UTC time>`.
pub fn default_run_dir(config: &TrainConfig) -> PathBuf {
    let scene = Path::new(&config.scene)
        .file_stem()
        .map_or("scene".into(), |s| s.to_string_lossy().into_owned());
    let method = config.method.name();
    let [y, mo, d, h, mi, s] = utc_fields();
    PathBuf::from("runs").join(format!(
        "{scene}-{method}-{y:04}{mo:02}{d:02}-{h:02}{mi:02}{s:02}"
    ))
}

/// The time now, UTC, as `2026-12-16T07:40:12Z`.
pub fn utc_now() -> String {
    let [y, mo, d, h, mi, s] = utc_fields();
    format!("{y:04}-{mo:02}-{d:02}T{h:02}:{mi:02}:{s:02}Z")
}

/// Year, month, day, hour, minute, second now (UTC).
fn utc_fields() -> [u64; 6] {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let (y, mo, d) = civil_from_days(days as i64);
    [
        y as u64,
        u64::from(mo),
        u64::from(d),
        rem / 3600,
        rem % 3600 / 60,
        rem % 60,
    ]
}

/// Proleptic Gregorian date of a day count since 1970-01-01 (H. Hinnant's
/// algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

#[cfg(test)]
mod tests {
    #[test]
    fn civil_dates() {
        assert_eq!(super::civil_from_days(0), (1970, 1, 1));
        assert_eq!(super::civil_from_days(20_799), (2026, 12, 12));
        assert_eq!(super::civil_from_days(11_016), (2000, 2, 29));
    }
}
