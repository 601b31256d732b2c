//! `shes sweep report`: every mark checkpoint a sweep's runs reached,
//! evaluated once by the sweep's protocol (cached beside the run), then
//! summarised over seeds in `report.md` and drawn as curves.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use super::Sweep;
use crate::train::Trained;

/// One evaluation of a mark checkpoint, as cached in
/// `RUN/eval-gen-NNNNNN.json`: `shes eval --json`'s object plus the
/// protocol and the checkpoint's hash, so that a cache made otherwise is
/// made again.
pub fn eval_file(dir: &Path, generation: u64) -> PathBuf {
    dir.join(format!("eval-gen-{generation:06}.json"))
}

/// A mark checkpoint's path.
pub fn mark_checkpoint(dir: &Path, generation: u64) -> PathBuf {
    dir.join(format!("checkpoints/gen-{generation:06}.ckpt"))
}

/// The evaluation of `checkpoint` by the sweep's protocol, from the cache
/// in `cache` when it was made by the same protocol of the same bytes.
fn evaluation(sweep: &Sweep, checkpoint: &Path, cache: &Path) -> Result<serde_json::Value> {
    let bytes = crate::fsutil::read_bytes(checkpoint)?;
    let hash = crate::hash::Fingerprint(crate::hash::fnv1a(&bytes)).to_string();
    let trained = Trained::open(checkpoint, None)?;
    let bits = crate::train::bits::current(trained.world.physics.solver)?.to_string();
    if let Ok(text) = std::fs::read_to_string(cache)
        && let Ok(v) = serde_json::from_str::<serde_json::Value>(&text)
        && v["eval_episodes"] == sweep.eval_episodes
        && v["eval_seed"] == sweep.eval_seed
        && v["checkpoint_hash"] == hash.as_str()
        && v["bits_fingerprint"] == bits.as_str()
    {
        return Ok(v);
    }
    let report = trained.evaluate(sweep.eval_episodes, Some(sweep.eval_seed), None)?;
    let mut v = trained.eval_json(&report)?;
    v["eval_episodes"] = sweep.eval_episodes.into();
    v["eval_seed"] = sweep.eval_seed.into();
    v["checkpoint_hash"] = hash.into();
    crate::fsutil::write_atomically(cache, format!("{v:#}\n").as_bytes())?;
    Ok(v)
}

/// One seed's evaluation at one mark.
#[derive(Clone, Debug)]
pub struct SeedResult {
    pub seed: u64,
    pub env_steps: u64,
    /// `eval --json`'s `score`, and `score_best` where the scene has one.
    pub score: f64,
    pub score_best: Option<f64>,
    /// Episodes ended early, of `eval_episodes`.
    pub falls: u64,
    /// MuJoCo's score_best (else score) of the same episodes, where
    /// `RUN/mujoco-gen-NNNNNN.json` holds one (`tools/sweep_mujoco.py`).
    pub mujoco: Option<f64>,
}

/// A setting at a mark: the seeds that reached it.
#[derive(Clone, Debug)]
pub struct MarkResult {
    pub setting: String,
    pub generation: u64,
    pub seeds: Vec<SeedResult>,
}

/// Mean and standard error of the mean (0 for one value).
pub fn mean_stderr(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    if v.len() < 2 {
        return (mean, 0.0);
    }
    let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// Evaluates every mark checkpoint the runs under `out` have reached (on
/// the current thread pool, cached per checkpoint), writes
/// `out/report.md` and one SVG per eval metric, and returns the report's
/// text with its results.
pub fn report(sweep: &Sweep, out: &Path) -> Result<(String, Vec<MarkResult>)> {
    let planned = sweep.planned(out);
    let mut results = Vec::new();
    for setting in &sweep.settings {
        for &generation in &setting.marks {
            let mut seeds = Vec::new();
            for p in planned.iter().filter(|p| p.setting.name == setting.name) {
                let ckpt = mark_checkpoint(&p.dir, generation);
                if !ckpt.exists() {
                    continue;
                }
                let v = evaluation(sweep, &ckpt, &eval_file(&p.dir, generation))?;
                seeds.push(SeedResult {
                    seed: p.seed,
                    env_steps: v["env_steps"].as_u64().unwrap_or(0),
                    score: v["score"].as_f64().unwrap_or(f64::NAN),
                    score_best: v["score_best"].as_f64(),
                    falls: v["terminated"].as_u64().unwrap_or(0),
                    mujoco: mujoco_score(sweep, &p.dir, generation, &v)?,
                });
            }
            results.push(MarkResult {
                setting: setting.name.clone(),
                generation,
                seeds,
            });
        }
    }
    let text = report_text(sweep, out, &results);
    crate::fsutil::write_atomically(&out.join("report.md"), text.as_bytes())?;
    curves(sweep, out)?;
    Ok((text, results))
}

/// MuJoCo's score of a mark's episodes, where the run folder holds one made
/// by the sweep's protocol of the checkpoint that shes evaluated (`eval`,
/// its cached evaluation); a stale one is left out, with a warning.
fn mujoco_score(
    sweep: &Sweep,
    dir: &Path,
    generation: u64,
    eval: &serde_json::Value,
) -> Result<Option<f64>> {
    let path = dir.join(format!("mujoco-gen-{generation:06}.json"));
    if !path.exists() {
        return Ok(None);
    }
    let v: serde_json::Value = serde_json::from_str(&crate::fsutil::read_text(&path)?)
        .with_context(|| format!("{} is not JSON", path.display()))?;
    let current = v["checkpoint_hash"] == eval["checkpoint_hash"]
        && v["eval_episodes"] == sweep.eval_episodes
        && v["eval_seed"] == sweep.eval_seed;
    if !current {
        eprintln!(
            "warning: {} is not of this checkpoint or this sweep's protocol: left out of the \
             MuJoCo column (run tools/sweep_mujoco.py again)",
            path.display()
        );
        return Ok(None);
    }
    let score = v["score_best"].as_f64().or(v["score"].as_f64());
    match score {
        Some(s) => Ok(Some(s)),
        None => bail!("{}: no score_best or score", path.display()),
    }
}

/// `report.md`: per setting and mark, the mean ± standard error over the
/// seeds that reached it, then each seed's values.
fn report_text(sweep: &Sweep, out: &Path, results: &[MarkResult]) -> String {
    let has_best = results
        .iter()
        .any(|r| r.seeds.iter().any(|s| s.score_best.is_some()));
    let has_mujoco = results
        .iter()
        .any(|r| r.seeds.iter().any(|s| s.mujoco.is_some()));
    let mut t = format!(
        "# Sweep `{}`\n\n`shes sweep report {} --out {}`: every mark checkpoint evaluated on {} \
         episodes from evaluation seed {}, no action noise; mean ± standard error over the seeds \
         that reached the mark.\n\n",
        sweep.name,
        sweep.file.display(),
        out.display(),
        sweep.eval_episodes,
        sweep.eval_seed
    );
    let scores = |first: [&'static str; 4]| {
        let mut head = first.to_vec();
        if has_best {
            head.push("score_best");
        }
        head.push(if has_best { "final score" } else { "score" });
        head.push("falls");
        if has_mujoco {
            head.push(if has_best {
                "MuJoCo score_best"
            } else {
                "MuJoCo score"
            });
        }
        head
    };
    table_head(
        &mut t,
        &scores(["setting", "generation", "M env steps", "seeds"]),
    );
    for r in results {
        let mut row = vec![
            r.setting.clone(),
            r.generation.to_string(),
            r.seeds
                .first()
                .map_or("—".into(), |s| format!("{:.1}", s.env_steps as f64 / 1e6)),
            format!("{}/{}", r.seeds.len(), sweep.seeds.len()),
        ];
        if has_best {
            row.push(mean_of(&r.seeds, |s| s.score_best, 2));
        }
        row.push(mean_of(&r.seeds, |s| Some(s.score), 2));
        row.push(format!(
            "{} of {}",
            r.seeds.iter().map(|s| s.falls).sum::<u64>(),
            r.seeds.len() * sweep.eval_episodes
        ));
        if has_mujoco {
            row.push(mean_of(&r.seeds, |s| s.mujoco, 2));
        }
        table_row(&mut t, &row);
    }
    t.push_str("\n## Each seed\n\n");
    table_head(
        &mut t,
        &scores(["setting", "generation", "seed", "M env steps"]),
    );
    for r in results {
        for s in &r.seeds {
            let mut row = vec![
                r.setting.clone(),
                r.generation.to_string(),
                s.seed.to_string(),
                format!("{:.1}", s.env_steps as f64 / 1e6),
            ];
            if has_best {
                row.push(s.score_best.map_or("—".into(), |b| format!("{b:.2}")));
            }
            row.push(format!("{:.2}", s.score));
            row.push(s.falls.to_string());
            if has_mujoco {
                row.push(s.mujoco.map_or("—".into(), |m| format!("{m:.2}")));
            }
            table_row(&mut t, &row);
        }
    }
    t
}

fn table_head(t: &mut String, head: &[&str]) {
    t.push_str(&format!("| {} |\n", head.join(" | ")));
    t.push_str(&format!("|{}\n", "---|".repeat(head.len())));
}

fn table_row(t: &mut String, row: &[String]) {
    t.push_str(&format!("| {} |\n", row.join(" | ")));
}

/// `mean ± stderr` of `f` over the seeds that have it, to `digits`; `—`
/// where none has.
fn mean_of(seeds: &[SeedResult], f: impl Fn(&SeedResult) -> Option<f64>, digits: usize) -> String {
    let v: Vec<f64> = seeds.iter().filter_map(f).collect();
    if v.is_empty() {
        return "—".into();
    }
    let (m, se) = mean_stderr(&v);
    match v.len() {
        1 => format!("{m:.digits$}"),
        _ => format!("{m:.digits$} ± {se:.digits$}"),
    }
}

/// `out/<metric>.svg` for each eval metric the runs' metrics hold: the
/// training-time evaluations per setting, mean ± std across seeds.
fn curves(sweep: &Sweep, out: &Path) -> Result<()> {
    for key in ["eval_score_best", "eval_score"] {
        let groups: Vec<(String, Vec<PathBuf>)> = sweep
            .settings
            .iter()
            .map(|s| {
                let runs = sweep
                    .planned(out)
                    .into_iter()
                    .filter(|p| p.setting.name == s.name)
                    .map(|p| p.dir)
                    .filter(|d| {
                        crate::train::plot::Metrics::read(d)
                            .is_ok_and(|m| !m.series(key).is_empty())
                    })
                    .collect();
                (s.name.clone(), runs)
            })
            .filter(|(_, runs): &(String, Vec<PathBuf>)| !runs.is_empty())
            .collect();
        if !groups.is_empty() {
            crate::train::plot::compare_named(&groups, key, &out.join(format!("{key}.svg")))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standard_error_over_seeds() {
        let (m, se) = mean_stderr(&[1.0, 2.0, 3.0]);
        assert_eq!(m, 2.0);
        assert!((se - (1.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(mean_stderr(&[5.0]), (5.0, 0.0));
    }
}
