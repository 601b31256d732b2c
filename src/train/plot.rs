//! The learning curve of a run, as SVG (in the manner of the paper's
//! figure 3: score against env steps), with the diagnostics beside it:
//! the evaluation score with its spread over episodes, both networks'
//! fitness, goals reached and progress, goal distance, falls and controller
//! saturation, episode length, and the parameter norms. `shes compare`
//! draws one metric of several runs as mean ± spread.

use std::path::Path;

use anyhow::{Context, Result, bail};

use super::chart::{self, COLOURS, Frame, Mark, Series};

/// A run's metrics.jsonl lines.
pub struct Metrics {
    lines: Vec<serde_json::Value>,
}

impl Metrics {
    pub fn read(run: &Path) -> Result<Metrics> {
        let path = run.join("metrics.jsonl");
        let text = crate::fsutil::read_text(&path)?;
        let mut lines = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let v: serde_json::Value = serde_json::from_str(line)
                .with_context(|| format!("{}:{}: not JSON", path.display(), i + 1))?;
            lines.push(v);
        }
        Ok(Metrics { lines })
    }

    /// (M env steps, value of `key`) wherever it is a finite number.
    pub fn series(&self, key: &str) -> Vec<(f64, f64)> {
        self.lines
            .iter()
            .filter_map(|v| Some((v["env_steps"].as_f64()? / 1e6, v[key].as_f64()?)))
            .filter(|(_, y)| y.is_finite())
            .collect()
    }

    /// As [`Metrics::series`], with `spread_key`'s value beside (0 if absent).
    fn with_spread(&self, key: &str, spread_key: &str) -> Vec<(f64, f64, f64)> {
        self.lines
            .iter()
            .filter_map(|v| {
                let y = v[key].as_f64()?;
                Some((
                    v["env_steps"].as_f64()? / 1e6,
                    y,
                    v[spread_key].as_f64().unwrap_or(0.0),
                ))
            })
            .filter(|(_, y, _)| y.is_finite())
            .collect()
    }
}

/// Reads `RUN/metrics.jsonl` and writes `RUN/learning_curve.svg`.
pub fn write(run: &Path) -> Result<()> {
    let m = match Metrics::read(run) {
        Ok(m) => m,
        // A run stopped before its first generation: an empty curve.
        Err(_) if !run.join("metrics.jsonl").exists() => Metrics { lines: Vec::new() },
        Err(e) => return Err(e),
    };
    let line = |name: &str, colour, key: &str| Series::line(name, colour, m.series(key));
    let panels: Vec<(&str, Vec<Series>)> = vec![
        (
            "evaluation score (± std over episodes)",
            vec![
                Series {
                    name: "at the end".into(),
                    colour: COLOURS[1],
                    mark: Mark::Points(m.with_spread("eval_score", "eval_score_std")),
                },
                line("best running total", COLOURS[3], "eval_score_best"),
            ],
        ),
        (
            "controller (or policy) fitness",
            vec![
                line("mean", COLOURS[0], "controller_fitness_mean"),
                line("max", "#9ecae1", "controller_fitness_max"),
            ],
        ),
        (
            "primitive fitness",
            vec![
                line("mean", COLOURS[2], "primitive_fitness_mean"),
                line("max", "#a1d99b", "primitive_fitness_max"),
            ],
        ),
        (
            "goals: reached, and progress 1 - d/d_c",
            vec![
                line("reach rate", COLOURS[2], "goal_reach_rate"),
                line("progress", COLOURS[4], "mean_goal_progress"),
                line("eval reach rate", COLOURS[1], "eval_goal_reach_rate"),
                line("eval progress", COLOURS[3], "eval_mean_progress"),
            ],
        ),
        (
            "goal distance d_c (m)",
            vec![line("mean", COLOURS[0], "mean_goal_distance")],
        ),
        (
            "falls and saturation (share)",
            vec![
                line("episodes ended early", COLOURS[1], "termination_rate"),
                line(
                    "controller |tanh| > 0.99",
                    COLOURS[4],
                    "controller_saturation",
                ),
            ],
        ),
        (
            "mean episode length (steps)",
            vec![line("mean", COLOURS[5], "mean_episode_steps")],
        ),
        (
            "parameter norm |θ|",
            vec![
                line("controller (policy)", COLOURS[0], "controller_theta_norm"),
                line("primitive", COLOURS[2], "primitive_theta_norm"),
            ],
        ),
        (
            "update norm |Δθ| per generation",
            vec![
                line("controller (policy)", COLOURS[0], "controller_step_norm"),
                line("primitive", COLOURS[2], "primitive_step_norm"),
            ],
        ),
    ];
    let title = run
        .file_name()
        .map_or(String::new(), |n| n.to_string_lossy().into_owned());
    let (w, h) = (330.0, 220.0);
    let mut svg = chart::page(
        3.0 * w + 20.0,
        3.0 * h + 30.0,
        &format!("{title}: {} generations", m.lines.len()),
    );
    for (i, (name, series)) in panels.iter().enumerate() {
        let frame = Frame {
            x: 10.0 + w * (i % 3) as f64,
            y: 24.0 + h * (i / 3) as f64,
            width: w,
            height: h,
        };
        chart::panel(&mut svg, &frame, name, "M env steps", series);
    }
    svg.push_str("</svg>\n");
    crate::fsutil::write_atomically(&run.join("learning_curve.svg"), svg.as_bytes())?;
    Ok(())
}

/// `shes compare`: `key` of several groups of runs against env steps. Each
/// group (runs of one setting, e.g. seeds) is drawn as its runs' mean with
/// a band of ± one standard deviation across them, on the env steps all of
/// its runs reached; a group of one run is its line.
pub fn compare(groups: &[Vec<std::path::PathBuf>], key: &str, out: &Path) -> Result<()> {
    let named: Vec<(String, Vec<std::path::PathBuf>)> = groups
        .iter()
        .map(|runs| {
            let name = runs
                .iter()
                .map(|r| {
                    r.file_name()
                        .map_or(String::new(), |n| n.to_string_lossy().into_owned())
                })
                .collect::<Vec<_>>()
                .join(", ");
            (name, runs.clone())
        })
        .collect();
    compare_named(&named, key, out)
}

/// [`compare`] of groups with names (a sweep's settings).
pub fn compare_named(
    groups: &[(String, Vec<std::path::PathBuf>)],
    key: &str,
    out: &Path,
) -> Result<()> {
    let mut series = Vec::new();
    let mut summary = Vec::new();
    for (g, (name, runs)) in groups.iter().enumerate() {
        let colour = COLOURS[g % COLOURS.len()];
        let mut curves = Vec::new();
        for run in runs {
            let s = Metrics::read(run)?.series(key);
            if s.is_empty() {
                bail!("{}: its metrics.jsonl has no '{key}'", run.display());
            }
            curves.push(s);
        }
        let (mean, band) = mean_and_band(&curves);
        if let Some(&(x, y)) = mean.last() {
            summary.push(format!("{name}: {y:.3} at {x:.1} M"));
        }
        if curves.len() > 1 {
            series.push(Series {
                name: String::new(),
                colour,
                mark: Mark::Band(band),
            });
        }
        let label = if curves.len() > 1 {
            format!("{name} (mean ± std of {})", curves.len())
        } else {
            name.clone()
        };
        series.push(Series::line(&label, colour, mean));
    }
    let mut svg = chart::page(720.0, 470.0, &format!("{key} against env steps"));
    let frame = Frame {
        x: 10.0,
        y: 24.0,
        width: 700.0,
        height: 440.0,
    };
    chart::panel(
        &mut svg,
        &frame,
        &summary.join("; "),
        "M env steps",
        &series,
    );
    svg.push_str("</svg>\n");
    crate::fsutil::write_atomically(out, svg.as_bytes())?;
    Ok(())
}

/// (x, y) points sorted by x.
type Curve = Vec<(f64, f64)>;

/// The mean over curves, and mean ± std, at the first curve's x values up
/// to where the shortest curve ends (each curve linearly interpolated).
fn mean_and_band(curves: &[Curve]) -> (Curve, Vec<(f64, f64, f64)>) {
    let end = curves
        .iter()
        .map(|c| c.last().map_or(0.0, |p| p.0))
        .fold(f64::INFINITY, f64::min);
    let xs: Vec<f64> = curves[0]
        .iter()
        .map(|p| p.0)
        .filter(|&x| x <= end + 1e-12)
        .collect();
    let mut mean = Vec::new();
    let mut band = Vec::new();
    for x in xs {
        let ys: Vec<f64> = curves.iter().map(|c| interpolate(c, x)).collect();
        let n = ys.len() as f64;
        let m = ys.iter().sum::<f64>() / n;
        let sd = (ys.iter().map(|y| (y - m) * (y - m)).sum::<f64>() / n).sqrt();
        mean.push((x, m));
        band.push((x, m - sd, m + sd));
    }
    (mean, band)
}

/// `curve` (sorted by x) at `x`, linearly interpolated, clamped at its ends.
fn interpolate(curve: &[(f64, f64)], x: f64) -> f64 {
    match curve.iter().position(|p| p.0 >= x) {
        None => curve.last().map_or(f64::NAN, |p| p.1),
        Some(0) => curve[0].1,
        Some(i) => {
            let (a, b) = (curve[i - 1], curve[i]);
            a.1 + (b.1 - a.1) * (x - a.0) / (b.0 - a.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn groups_average_on_the_steps_all_runs_reached() {
        let a = vec![(1.0, 0.0), (2.0, 2.0), (3.0, 4.0)];
        let b = vec![(1.5, 2.0), (2.5, 4.0)];
        let (mean, band) = mean_and_band(&[a, b]);
        // x = 1: b clamps to 2 → mean 1; x = 2: b interpolates to 3 → 2.5.
        assert_eq!(mean, vec![(1.0, 1.0), (2.0, 2.5)]);
        assert_eq!(band[0], (1.0, 0.0, 2.0));
    }
}
