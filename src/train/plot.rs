//! The learning curve of a run, as SVG (in the manner of the paper's
//! figure 3: score against env steps): evaluation score, controller (or
//! policy) fitness, primitive fitness, each against millions of env steps.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};

/// One series: name, colour, (x, y) points.
struct Series {
    name: &'static str,
    colour: &'static str,
    points: Vec<(f64, f64)>,
}

/// Reads `RUN/metrics.jsonl` and writes `RUN/learning_curve.svg`.
pub fn write(run: &Path) -> Result<()> {
    let path = run.join("metrics.jsonl");
    let text = std::fs::read_to_string(&path).unwrap_or_default();
    let mut lines = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let v: serde_json::Value = serde_json::from_str(line)
            .with_context(|| format!("{}:{}: not JSON", path.display(), i + 1))?;
        lines.push(v);
    }
    let series = |key: &str| -> Vec<(f64, f64)> {
        lines
            .iter()
            .filter_map(|v| Some((v["env_steps"].as_f64()? / 1e6, v[key].as_f64()?)))
            .filter(|(_, y)| y.is_finite())
            .collect()
    };
    let title = run
        .file_name()
        .map_or(String::new(), |n| n.to_string_lossy().into_owned());
    let panels = [
        (
            "evaluation score",
            vec![
                Series {
                    name: "at the end",
                    colour: "#d62728",
                    points: series("eval_score"),
                },
                Series {
                    name: "best running total",
                    colour: "#ff9896",
                    points: series("eval_score_best"),
                },
            ],
        ),
        (
            "controller fitness (env return)",
            vec![
                Series {
                    name: "mean",
                    colour: "#1f77b4",
                    points: series("controller_fitness_mean"),
                },
                Series {
                    name: "max",
                    colour: "#9ecae1",
                    points: series("controller_fitness_max"),
                },
            ],
        ),
        (
            "primitive fitness",
            vec![
                Series {
                    name: "mean",
                    colour: "#2ca02c",
                    points: series("primitive_fitness_mean"),
                },
                Series {
                    name: "max",
                    colour: "#a1d99b",
                    points: series("primitive_fitness_max"),
                },
            ],
        ),
    ];
    let mut svg = String::new();
    let _ = writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="990" height="260" font-family="sans-serif" font-size="11">"#
    );
    let _ = writeln!(svg, r##"<rect width="100%" height="100%" fill="white"/>"##);
    let _ = writeln!(
        svg,
        r#"<text x="10" y="16" font-size="13">{title}: {} generations</text>"#,
        lines.len()
    );
    for (i, (name, series)) in panels.iter().enumerate() {
        panel(&mut svg, 10.0 + 330.0 * i as f64, name, series);
    }
    svg.push_str("</svg>\n");
    crate::fsutil::write_atomically(&run.join("learning_curve.svg"), svg.as_bytes())?;
    Ok(())
}

fn panel(svg: &mut String, x0: f64, title: &str, series: &[Series]) {
    let (w, h, top) = (310.0, 190.0, 40.0);
    let (left, bottom) = (x0 + 45.0, top + h);
    let _ = writeln!(
        svg,
        r#"<text x="{}" y="{}" text-anchor="middle" font-size="12">{title}</text>"#,
        x0 + w / 2.0 + 20.0,
        top - 8.0
    );
    let _ = writeln!(
        svg,
        r##"<rect x="{left}" y="{top}" width="{}" height="{h}" fill="none" stroke="#999"/>"##,
        w - 45.0
    );
    let all: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .collect();
    if all.is_empty() {
        let _ = writeln!(
            svg,
            r##"<text x="{}" y="{}" text-anchor="middle" fill="#999">no data</text>"##,
            left + (w - 45.0) / 2.0,
            top + h / 2.0
        );
        return;
    }
    let (mut x_lo, mut x_hi) = (0.0f64, all.iter().map(|p| p.0).fold(f64::MIN, f64::max));
    let (mut y_lo, mut y_hi) = all
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
    if x_hi <= x_lo {
        x_hi = x_lo + 1.0;
        x_lo -= 0.0;
    }
    if y_hi - y_lo < 1e-9 {
        y_hi += 0.5;
        y_lo -= 0.5;
    }
    let pad = 0.05 * (y_hi - y_lo);
    let (y_lo, y_hi) = (y_lo - pad, y_hi + pad);
    let sx = |x: f64| left + (x - x_lo) / (x_hi - x_lo) * (w - 45.0);
    let sy = |y: f64| bottom - (y - y_lo) / (y_hi - y_lo) * h;
    let _ = writeln!(
        svg,
        r#"<text x="{}" y="{}" text-anchor="end">{y_hi:.2}</text>"#,
        left - 3.0,
        top + 9.0
    );
    let _ = writeln!(
        svg,
        r#"<text x="{}" y="{}" text-anchor="end">{y_lo:.2}</text>"#,
        left - 3.0,
        bottom
    );
    let _ = writeln!(svg, r#"<text x="{left}" y="{}">0</text>"#, bottom + 14.0);
    let _ = writeln!(
        svg,
        r#"<text x="{}" y="{}" text-anchor="end">{x_hi:.2} M env steps</text>"#,
        x0 + w,
        bottom + 14.0
    );
    for (k, s) in series.iter().enumerate() {
        if s.points.is_empty() {
            continue;
        }
        let pts: Vec<String> = s
            .points
            .iter()
            .map(|&(x, y)| format!("{:.1},{:.1}", sx(x), sy(y)))
            .collect();
        if pts.len() == 1 {
            let (x, y) = (sx(s.points[0].0), sy(s.points[0].1));
            let _ = writeln!(
                svg,
                r#"<circle cx="{x:.1}" cy="{y:.1}" r="3" fill="{}"/>"#,
                s.colour
            );
        } else {
            let _ = writeln!(
                svg,
                r#"<polyline points="{}" fill="none" stroke="{}" stroke-width="1.5"/>"#,
                pts.join(" "),
                s.colour
            );
        }
        let ly = top + 12.0 + 13.0 * k as f64;
        let _ = writeln!(
            svg,
            r#"<line x1="{}" y1="{ly}" x2="{}" y2="{ly}" stroke="{}" stroke-width="2"/>"#,
            left + 6.0,
            left + 22.0,
            s.colour
        );
        let _ = writeln!(
            svg,
            r#"<text x="{}" y="{}">{}</text>"#,
            left + 26.0,
            ly + 4.0,
            s.name
        );
    }
}
