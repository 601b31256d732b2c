//! Multi-seed experiments (`shes sweep`): a sweep file names settings (a
//! config file plus overrides) and seeds; [`run`] trains each (setting,
//! seed) in its own run folder, `DIR/SETTING/seed-S/`, always advancing the
//! run furthest behind by one generation, so that the runs stay level
//! whenever the sweep stops; [`report`] evaluates every mark checkpoint
//! reached and summarises the settings over seeds.
//!
//! A sweep file:
//!
//! ```toml
//! name = "table1-100m"
//! generations = 157          # 157 x 640,000 = 100.5 M env steps
//! marks = [50, 100, 157]     # generations kept as checkpoints and evaluated
//! seeds = [1, 2, 3]
//! eval_episodes = 50         # default 50
//! eval_seed = 1000           # default 1000
//! [setting.shes-gather]
//! config = "../paper/shes-gather.toml"   # relative to this file's folder
//! set = { lr = 0.02 }        # optional overrides, typed TOML values
//! [setting.one-episode]      # a setting may train to its own generation,
//! set = { episodes = 1 }     # with its own marks: at 128,000 env steps a
//! generations = 785          # generation, 785 are the same 100.5 M
//! marks = [250, 500]
//! ```
//!
//! Runs stay level by their share done (generation / generations), so
//! settings of different lengths finish together.

use std::collections::{BTreeMap, HashMap};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use serde::Deserialize;

mod report;

pub use report::{MarkResult, SeedResult, eval_file, mark_checkpoint, mean_stderr, report};

use super::{NewBits, NewRun, Outcome, Run, TrainConfig};
use crate::es::{NoiseTable, Threads};
use crate::sim::robot::RobotFiles;

/// The file as written; [`Sweep::load`] checks and resolves it.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    name: String,
    generations: u64,
    #[serde(default)]
    marks: Vec<u64>,
    seeds: Vec<u64>,
    #[serde(default = "default_eval_episodes")]
    eval_episodes: usize,
    #[serde(default = "default_eval_seed")]
    eval_seed: u64,
    #[serde(default)]
    setting: BTreeMap<String, SettingFile>,
}

fn default_eval_episodes() -> usize {
    50
}

fn default_eval_seed() -> u64 {
    1000
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SettingFile {
    /// A config file, relative to the sweep file's folder (default: the
    /// paper's defaults).
    config: Option<PathBuf>,
    #[serde(default)]
    set: toml::Table,
    /// This setting's own last generation and marks (default: the
    /// sweep's; its own generations without its own marks keep none but
    /// the last).
    generations: Option<u64>,
    marks: Option<Vec<u64>>,
}

/// A checked sweep: every setting's config resolved.
#[derive(Debug)]
pub struct Sweep {
    /// The sweep file, as named.
    pub file: PathBuf,
    pub name: String,
    pub seeds: Vec<u64>,
    pub eval_episodes: usize,
    pub eval_seed: u64,
    /// In name order.
    pub settings: Vec<Setting>,
}

/// One setting: its name (its folder), its config (the seed aside) and how
/// far its runs go.
#[derive(Debug)]
pub struct Setting {
    pub name: String,
    pub config: TrainConfig,
    /// The generation its runs train to.
    pub generations: u64,
    /// Generations whose checkpoints are kept (`gen-NNNNNN.ckpt`) and
    /// evaluated, ascending; always ends with `generations`.
    pub marks: Vec<u64>,
}

/// One run of a sweep: a setting at a seed, in its folder.
pub struct Planned<'a> {
    pub setting: &'a Setting,
    pub seed: u64,
    pub dir: PathBuf,
}

impl Planned<'_> {
    /// The run's config: the setting's, at this seed.
    pub fn config(&self) -> TrainConfig {
        TrainConfig {
            seed: self.seed,
            ..self.setting.config.clone()
        }
    }

    /// `SETTING/seed-S`, as the run is shown.
    pub fn label(&self) -> String {
        format!("{}/seed-{}", self.setting.name, self.seed)
    }
}

impl Sweep {
    /// Reads and checks the sweep file at `path`: unknown keys, no settings,
    /// an empty or repeated seed list, a mark of 0 or above `generations`
    /// (the sweep's, or a setting's own with its own `marks`; a setting's
    /// own `generations` without its own `marks` keeps only its last), a
    /// setting whose config file does not parse or whose values are bad:
    /// each an error naming the file and the key.
    pub fn load(path: &Path) -> Result<Sweep> {
        let text = crate::fsutil::read_text(path)?;
        Sweep::parse(&text, path)
    }

    /// [`Sweep::load`] of `text`, the contents of `path`.
    pub fn parse(text: &str, path: &Path) -> Result<Sweep> {
        let file = path.display();
        let raw: SweepFile = toml::from_str(text).map_err(|e| anyhow::anyhow!("{file}: {e}"))?;
        folder_name(&raw.name).map_err(|m| anyhow::anyhow!("{file}: name: {m}"))?;
        if raw.generations == 0 {
            bail!("{file}: generations: must be at least 1");
        }
        if raw.seeds.is_empty() {
            bail!("{file}: seeds: the list is empty; give at least one seed");
        }
        let mut seen = std::collections::BTreeSet::new();
        if let Some(s) = raw.seeds.iter().find(|s| !seen.insert(**s)) {
            bail!("{file}: seeds: {s} is listed twice");
        }
        let marks = checked_marks(raw.marks.clone(), raw.generations)
            .map_err(|m| anyhow::anyhow!("{file}: marks: {m}"))?;
        if raw.eval_episodes == 0 {
            bail!("{file}: eval_episodes: must be at least 1");
        }
        if raw.setting.is_empty() {
            bail!(
                "{file}: no settings: add at least one [setting.NAME] table (config = \"FILE.toml\", set = {{ ... }})"
            );
        }
        let folder = path.parent().unwrap_or(Path::new(""));
        let settings = raw
            .setting
            .into_iter()
            .map(|(name, s)| {
                let length = (raw.generations, &marks);
                Setting::resolve(name, s, length, folder, &file.to_string())
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Sweep {
            file: path.to_path_buf(),
            name: raw.name,
            seeds: raw.seeds,
            eval_episodes: raw.eval_episodes,
            eval_seed: raw.eval_seed,
            settings,
        })
    }

    /// Where the runs go unless told: `runs/<name>`.
    pub fn default_out(&self) -> PathBuf {
        Path::new("runs").join(&self.name)
    }

    /// Every run, setting by setting, seed by seed, under `out`.
    pub fn planned(&self, out: &Path) -> Vec<Planned<'_>> {
        self.settings
            .iter()
            .flat_map(|setting| {
                self.seeds.iter().map(move |&seed| Planned {
                    setting,
                    seed,
                    dir: out.join(&setting.name).join(format!("seed-{seed}")),
                })
            })
            .collect()
    }
}

/// `marks` with `generations` added, ascending, each in 1..=generations.
fn checked_marks(mut marks: Vec<u64>, generations: u64) -> Result<Vec<u64>, String> {
    if let Some(m) = marks.iter().find(|&&m| m == 0 || m > generations) {
        return Err(format!(
            "{m} is not a generation the runs reach (1 to generations = {generations})"
        ));
    }
    marks.push(generations);
    marks.sort_unstable();
    marks.dedup();
    Ok(marks)
}

impl Setting {
    /// The setting `name` of the sweep file `file` (in `folder`), whose
    /// runs go to the sweep's (generations, marks) unless it says.
    fn resolve(
        name: String,
        raw: SettingFile,
        (sweep_generations, sweep_marks): (u64, &Vec<u64>),
        folder: &Path,
        file: &str,
    ) -> Result<Setting> {
        let key = format!("setting.{name}");
        folder_name(&name).map_err(|m| anyhow::anyhow!("{file}: {key}: {m}"))?;
        let generations = raw.generations.unwrap_or(sweep_generations);
        if generations == 0 {
            bail!("{file}: {key}.generations: must be at least 1");
        }
        let marks = match (raw.marks, raw.generations) {
            (Some(own), _) => checked_marks(own, generations),
            (None, Some(_)) => checked_marks(Vec::new(), generations),
            (None, None) => Ok(sweep_marks.clone()),
        }
        .map_err(|m| anyhow::anyhow!("{file}: {key}.marks: {m}"))?;
        let mut config = match &raw.config {
            Some(c) => {
                let path = folder.join(c);
                let text = crate::fsutil::read_text(&path)
                    .with_context(|| format!("{file}: {key}.config"))?;
                TrainConfig::from_file(&text, &path.display().to_string())
                    .with_context(|| format!("{file}: {key}.config"))?
            }
            None => TrainConfig::default(),
        };
        for (k, v) in raw.set {
            if k == "seed" {
                bail!("{file}: {key}.set.seed: each run's seed comes from the sweep's seeds");
            }
            config
                .set_value(&k, v)
                .map_err(|e| anyhow::anyhow!("{file}: {key}.set: {e}"))?;
        }
        config
            .resolve()
            .map_err(|e| anyhow::anyhow!("{file}: {key}: {e}"))?;
        // The scene is read now, so that a bad one stops the sweep before
        // any run folder is made.
        let (text, scene_file) = crate::env::scenes::text(&config.scene)
            .with_context(|| format!("{file}: {key}: scene"))?;
        crate::env::scenes::parse(&text, &scene_file)
            .with_context(|| format!("{file}: {key}: scene"))?;
        Ok(Setting {
            name,
            config,
            generations,
            marks,
        })
    }
}

/// A name that is safe as one folder name.
fn folder_name(name: &str) -> Result<(), String> {
    let ok = !name.is_empty()
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    match ok {
        true => Ok(()),
        false => Err(format!(
            "{name:?} must be a folder name: letters, digits, '-', '_' and '.', not starting with '.'"
        )),
    }
}

/// How far [`run`] goes.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Stop at the first generation boundary after this many minutes.
    pub minutes: Option<f64>,
    /// No progress output.
    pub quiet: bool,
    /// What resuming a run trained on other bits does (every run alike).
    pub new_bits: NewBits,
}

/// How a sweep session ended.
#[derive(Debug, PartialEq, Eq)]
pub enum SweepOutcome {
    /// Every run is at `generations`.
    Finished,
    /// `minutes` have passed.
    OutOfTime,
    /// Ctrl-C or SIGTERM: every run holds its last completed generation.
    Interrupted,
}

/// Trains the sweep's runs under `out` on the current thread pool, until
/// all reach `generations`, the time is up or `cancel` is raised.
///
/// Existing runs must hold the config the sweep resolves for them (an error
/// names the first key that differs) and this build's bits; both are
/// checked for every run before any run folder is made.
pub fn run(
    sweep: &Sweep,
    out: &Path,
    options: &RunOptions,
    cancel: Arc<AtomicBool>,
) -> Result<SweepOutcome> {
    let started = Instant::now();
    let planned = sweep.planned(out);
    let mut runs = Vec::new();
    for p in &planned {
        let setting = || format!("{}: setting.{}", sweep.file.display(), p.setting.name);
        runs.push(match open_existing(sweep, p, &cancel, options.new_bits)? {
            Some(run) => Slot::Opened(run),
            None => Slot::ToWrite(
                NewRun::prepare(p.config(), &RobotFiles::ant()).with_context(setting)?,
            ),
        });
    }
    // Every check has passed: only now is anything written.
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    crate::fsutil::write_atomically(
        &out.join("sweep.toml"),
        crate::fsutil::read_text(&sweep.file)?.as_bytes(),
    )?;
    let mut runs: Vec<Run> = runs
        .into_iter()
        .zip(&planned)
        .map(|(run, p)| match run {
            Slot::Opened(run) => {
                // Said once every run has passed its checks, so that
                // nothing is announced for a sweep that does not start.
                if let Some(notice) = run.notice.as_ref().filter(|_| !options.quiet) {
                    eprintln!("{notice}");
                }
                Ok(run)
            }
            Slot::ToWrite(new) => new.write(&p.dir, cancel.clone()),
        })
        .collect::<Result<_>>()?;
    for (run, p) in runs.iter_mut().zip(&planned) {
        run.marks = Some(p.setting.marks.clone());
        run.last_generation = Some(p.setting.generations);
    }
    let mut progress = SweepProgress::new(sweep, &planned, &runs, options.quiet);
    // A time too far off to represent is no deadline.
    let deadline = options
        .minutes
        .and_then(|m| started.checked_add(Duration::try_from_secs_f64((m * 60.0).max(0.0)).ok()?));
    let mut noise: HashMap<(usize, u64), NoiseTable> = HashMap::new();
    let evaluator = Threads::default();
    loop {
        if cancel.load(Ordering::SeqCst) {
            progress.finish();
            return Ok(SweepOutcome::Interrupted);
        }
        if deadline.is_some_and(|d| Instant::now() >= d) {
            progress.finish();
            return Ok(SweepOutcome::OutOfTime);
        }
        let reached: Vec<(u64, u64)> = runs
            .iter()
            .zip(&planned)
            .map(|(r, p)| (r.generation(), p.setting.generations))
            .collect();
        let Some(i) = furthest_behind(&reached) else {
            progress.finish();
            return Ok(SweepOutcome::Finished);
        };
        let run = &mut runs[i];
        let key = (run.resolved.es.noise_table_size, run.resolved.es.noise_seed);
        let table = noise
            .entry(key)
            .or_insert_with(|| NoiseTable::new(key.0, key.1));
        progress.starting(&planned[i], run.generation() + 1);
        let next = run.generation() + 1;
        if run.train_until(next, table, &evaluator, true)? == Outcome::Interrupted {
            progress.finish();
            return Ok(SweepOutcome::Interrupted);
        }
        progress.done(&planned[i], run);
    }
}

/// Of runs at (generation, last generation), the unfinished one furthest
/// behind by its share done, the first of those in sweep order.
fn furthest_behind(reached: &[(u64, u64)]) -> Option<usize> {
    (0..reached.len())
        .filter(|&i| reached[i].0 < reached[i].1)
        .min_by(|&i, &j| {
            let ((gi, ni), (gj, nj)) = (reached[i], reached[j]);
            (u128::from(gi) * u128::from(nj))
                .cmp(&(u128::from(gj) * u128::from(ni)))
                .then(i.cmp(&j))
        })
}

/// A planned run before training: opened from its folder, or checked and
/// built, to be written once every run has passed its checks.
// Both variants are some 1.2-1.5 KB and a sweep builds a few, once.
#[allow(clippy::large_enum_variant)]
enum Slot {
    Opened(Run),
    ToWrite(NewRun),
}

/// The run `p` if its folder holds one (checked against the sweep), else
/// `None` (to be created).
fn open_existing(
    sweep: &Sweep,
    p: &Planned,
    cancel: &Arc<AtomicBool>,
    new_bits: NewBits,
) -> Result<Option<Run>> {
    let config_path = p.dir.join("config.toml");
    if !config_path.exists() {
        if p.dir.join("checkpoints").exists() {
            bail!(
                "{} has checkpoints but no config.toml: not a run folder the sweep can resume",
                p.dir.display()
            );
        }
        return Ok(None);
    }
    let text = crate::fsutil::read_text(&config_path)?;
    let recorded = TrainConfig::from_stored(&text, &config_path.display().to_string())?;
    let wanted = p.config();
    if let Some(key) = recorded.first_difference(&wanted) {
        let (a, b) = (recorded.to_table(), wanted.to_table());
        let show = |t: &toml::Table| t.get(&key).map_or("(unset)".into(), |v| v.to_string());
        bail!(
            "{}: key {key} is {} there, but {} resolves it to {} for setting {} (settings are \
             never mixed: give the sweep another --out, or the setting another name)",
            config_path.display(),
            show(&a),
            sweep.file.display(),
            show(&b),
            p.setting.name
        );
    }
    Run::open(&p.dir, None, cancel.clone(), new_bits).map(Some)
}

/// One progress display for the whole sweep: a bar on a terminal, a line
/// per generation otherwise, nothing if quiet. Its share done and ETA
/// count planned env steps (policies × episodes × episode steps a
/// generation), so settings of different costs weigh what they cost.
struct SweepProgress {
    bar: Option<indicatif::ProgressBar>,
    plain: bool,
    name: String,
    /// Planned env steps: the sweep's, those done, those done this session
    /// and since when.
    total: u64,
    done: u64,
    session: (u64, Instant),
}

/// A run's planned env steps a generation (fewer where episodes end early).
fn planned_steps(config: &TrainConfig) -> u64 {
    (config.policies as u64)
        .saturating_mul(config.episodes as u64)
        .saturating_mul(config.episode_steps)
}

impl SweepProgress {
    fn new(sweep: &Sweep, planned: &[Planned], runs: &[Run], quiet: bool) -> SweepProgress {
        let steps = |p: &Planned, generations: u64| {
            generations.saturating_mul(planned_steps(&p.setting.config))
        };
        let total = planned
            .iter()
            .map(|p| steps(p, p.setting.generations))
            .fold(0, u64::saturating_add);
        let done = runs
            .iter()
            .zip(planned)
            .map(|(r, p)| steps(p, r.generation().min(p.setting.generations)))
            .fold(0, u64::saturating_add);
        let generations: u64 = planned.iter().map(|p| p.setting.generations).sum();
        let generations_done: u64 = runs
            .iter()
            .zip(planned)
            .map(|(r, p)| r.generation().min(p.setting.generations))
            .sum();
        let lengths: Vec<String> = sweep
            .settings
            .iter()
            .map(|s| {
                format!(
                    "{} to generation {}, marks {:?}",
                    s.name, s.generations, s.marks
                )
            })
            .collect();
        let tty = std::io::stderr().is_terminal();
        if !quiet {
            eprintln!(
                "sweep {}: {} runs ({} settings x {} seeds), {} of {} generations done; {}",
                sweep.name,
                runs.len(),
                sweep.settings.len(),
                sweep.seeds.len(),
                generations_done,
                generations,
                lengths.join("; ")
            );
        }
        let bar = (!quiet && tty).then(|| {
            let bar = indicatif::ProgressBar::new(total);
            bar.set_position(done);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:30} {percent}% of sweep {prefix} | {msg} | ETA {eta}",
                )
                .expect("a valid template"),
            );
            bar.set_prefix(sweep.name.clone());
            bar
        });
        SweepProgress {
            bar,
            plain: !quiet && !tty,
            name: sweep.name.clone(),
            total,
            done,
            session: (0, Instant::now()),
        }
    }

    fn starting(&self, p: &Planned, generation: u64) {
        if let Some(bar) = &self.bar {
            bar.set_message(format!("{} gen {generation} under way", p.label()));
        }
    }

    fn done(&mut self, p: &Planned, run: &Run) {
        let steps = planned_steps(&p.setting.config);
        self.done = self.done.saturating_add(steps).min(self.total);
        self.session.0 = self.session.0.saturating_add(steps);
        let per = self.session.1.elapsed().as_secs_f64() / self.session.0.max(1) as f64;
        let eta = per * (self.total - self.done) as f64;
        let what = format!(
            "{} gen {} ({:.1} M env steps)",
            p.label(),
            run.generation(),
            run.state[0].env_steps as f64 / 1e6
        );
        if let Some(bar) = &self.bar {
            bar.set_position(self.done);
            bar.set_message(what);
        } else if self.plain {
            eprintln!(
                "sweep {}: {what} | {:.1}% of the sweep | ETA {}",
                self.name,
                100.0 * self.done as f64 / self.total.max(1) as f64,
                duration(eta)
            );
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.abandon();
        }
    }
}

/// Seconds as `1 h 05 min` or `42 s`.
fn duration(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    match s {
        0..60 => format!("{s} s"),
        60..3600 => format!("{} min {:02} s", s / 60, s % 60),
        _ => format!("{} h {:02} min", s / 3600, s % 3600 / 60),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Sweep> {
        Sweep::parse(text, Path::new("configs/sweeps/test.toml"))
    }

    const GOOD: &str = r#"
name = "t"
generations = 4
marks = [2]
seeds = [1, 2]
[setting.a]
set = { policies = 8, hidden = [16] }
[setting.b]
config = "../paper/ses-gather.toml"
"#;

    #[test]
    fn a_sweep_resolves_each_setting_once() {
        let s = parse(GOOD).unwrap();
        assert_eq!(
            s.settings[0].marks,
            vec![2, 4],
            "the last generation is a mark"
        );
        assert_eq!(
            (s.settings[1].generations, s.settings[1].marks.len()),
            (4, 2)
        );
        assert_eq!((s.eval_episodes, s.eval_seed), (50, 1000));
        assert_eq!(s.settings[0].config.policies, 8);
        assert_eq!(s.settings[0].config.hidden, vec![16]);
        assert_eq!(s.settings[1].config.method, crate::train::MethodKind::Es);
        let planned = s.planned(Path::new("out"));
        let dirs: Vec<_> = planned.iter().map(|p| p.dir.clone()).collect();
        assert_eq!(dirs[1], Path::new("out/a/seed-2"));
        assert_eq!(dirs[2], Path::new("out/b/seed-1"));
        assert_eq!(planned[3].config().seed, 2);
    }

    #[test]
    fn bad_sweeps_name_the_file_and_key() {
        let cases = [
            (GOOD.replace("seeds = [1, 2]", "seeds = []"), "seeds"),
            (GOOD.replace("seeds = [1, 2]", "seeds = [1, 1]"), "seeds"),
            (GOOD.replace("marks = [2]", "marks = [5]"), "marks"),
            (GOOD.replace("marks = [2]", "mark = [2]"), "mark"),
            (GOOD.replace("policies = 8", "policy = 8"), "setting.a.set"),
            (
                GOOD.replace("policies = 8", "seed = 8"),
                "setting.a.set.seed",
            ),
            (GOOD.replace("policies = 8", "policies = 6"), "policies"),
            (GOOD.replace("ses-gather", "missing"), "setting.b.config"),
            (
                GOOD.replace("[setting.a]", "[setting.\"a/b\"]"),
                "setting.a/b",
            ),
            (GOOD.replace("name = \"t\"", "name = \"\""), "name"),
            (
                "name = \"t\"\ngenerations = 4\nseeds = [1]\n".to_string(),
                "no settings",
            ),
        ];
        for (text, key) in cases {
            let e = format!("{:#}", parse(&text).unwrap_err());
            assert!(e.contains("configs/sweeps/test.toml"), "{e}");
            assert!(e.contains(key), "{key}: {e}");
        }
    }

    #[test]
    fn a_setting_may_train_to_its_own_generation() {
        let text = GOOD.replace("[setting.b]", "[setting.b]\ngenerations = 12\nmarks = [6]");
        let s = parse(&text).unwrap();
        assert_eq!(
            (s.settings[1].generations, &s.settings[1].marks),
            (12, &vec![6, 12])
        );
        // Its own length without marks keeps only its last generation.
        let s = parse(&GOOD.replace("[setting.b]", "[setting.b]\ngenerations = 12")).unwrap();
        assert_eq!(s.settings[1].marks, vec![12]);
        for (text, key) in [
            ("generations = 12\nmarks = [13]", "setting.b.marks"),
            ("generations = 0", "setting.b.generations"),
        ] {
            let e = format!(
                "{:#}",
                parse(&GOOD.replace("[setting.b]", &format!("[setting.b]\n{text}"))).unwrap_err()
            );
            assert!(e.contains(key), "{key}: {e}");
        }
    }

    #[test]
    fn the_run_furthest_behind_by_share_goes_next() {
        // Equal lengths: the lowest generation, the first of equals.
        assert_eq!(furthest_behind(&[(3, 4), (2, 4), (2, 4)]), Some(1));
        // 2 of 4 is ahead of 3 of 12: by share, not by generation.
        assert_eq!(furthest_behind(&[(2, 4), (3, 12)]), Some(1));
        assert_eq!(furthest_behind(&[(2, 4), (6, 12)]), Some(0));
        assert_eq!(furthest_behind(&[(4, 4), (12, 12)]), None);
    }

    #[test]
    fn durations_read_plainly() {
        assert_eq!(duration(42.4), "42 s");
        assert_eq!(duration(125.0), "2 min 05 s");
        assert_eq!(duration(3900.0), "1 h 05 min");
    }
}
