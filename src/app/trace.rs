//! Open-loop traces: a control file in, one state row per env step out.
//!
//! The same file formats are read and written by `tools/mujoco_trace.py`, so
//! a Rapier trace and a MuJoCo trace of the same controls compare column by
//! column.
//!
//! - Controls CSV: one row per env step, one column per actuator in actuator
//!   order; an optional header row (any first row that is not all numbers).
//! - Trace CSV: header `t,qpos0,…,qpos{nq-1},qvel0,…,qvel{nv-1}`, the start
//!   state at t = 0 first, then one row after each control row.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result, bail};

use crate::sim::physics::{Base, PhysicsConfig, World};
use crate::sim::robot::RobotModel;

/// Parses a controls CSV; `name` is the file named in errors.
pub fn parse_controls(text: &str, name: &str, width: usize) -> Result<Vec<Vec<f64>>> {
    let mut rows = Vec::new();
    let mut first = true;
    for (line_no, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let parsed: Vec<Result<f64, _>> = fields.iter().map(|f| f.parse::<f64>()).collect();
        // Only the first line may be a header.
        if std::mem::take(&mut first) && parsed.iter().all(|p| p.is_err()) {
            continue;
        }
        if fields.len() != width {
            let hint = if fields.len() == 1
                && (line.contains(';') || line.contains(char::is_whitespace))
            {
                " (columns are separated by commas)"
            } else {
                ""
            };
            bail!(
                "{name}:{}: expected {width} controls, found {}{hint}",
                line_no + 1,
                fields.len()
            );
        }
        let mut row = Vec::with_capacity(width);
        for (col, p) in parsed.into_iter().enumerate() {
            match p {
                Ok(v) if v.is_finite() => row.push(v),
                _ => bail!(
                    "{name}:{}: column {}: '{}' is not a finite number",
                    line_no + 1,
                    col + 1,
                    fields[col]
                ),
            }
        }
        rows.push(row);
    }
    if rows.is_empty() {
        bail!("{name}: no rows of controls");
    }
    Ok(rows)
}

/// Parses `--init-qpos`: `nq` comma-separated numbers.
pub fn parse_qpos(text: &str, nq: usize) -> Result<Vec<f64>> {
    let values: Vec<f64> = text
        .split(',')
        .enumerate()
        .map(|(i, f)| {
            let v: f64 = f.trim().parse().with_context(|| {
                format!("--init-qpos: value {i} '{}' is not a number", f.trim())
            })?;
            if !v.is_finite() {
                bail!("--init-qpos: value {i} is not finite");
            }
            Ok(v)
        })
        .collect::<Result<_>>()?;
    if values.len() != nq {
        bail!(
            "--init-qpos: expected {nq} values (qpos layout), got {}",
            values.len()
        );
    }
    let norm = values[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
    if norm < 1e-9 {
        bail!("--init-qpos: the quaternion (values 3..7) must not be zero");
    }
    Ok(values)
}

/// Runs `controls` from `qpos0` (zero velocity) and returns the trace rows
/// `[t, qpos.., qvel..]`. A physics failure stops the trace with an error
/// naming the env step.
pub fn run(
    model: &RobotModel,
    config: &PhysicsConfig,
    base: Base,
    qpos0: &[f64],
    controls: &[Vec<f64>],
) -> Result<Vec<Vec<f64>>> {
    let mut world = World::new(model, config, base);
    world.set_state(qpos0, &vec![0.0; model.nv()])?;
    let env_dt = config.timestep * config.frame_skip as f64;
    let mut rows = Vec::with_capacity(controls.len() + 1);
    let row = |world: &World, t: f64| {
        let s = world.state();
        let mut r = Vec::with_capacity(1 + s.qpos.len() + s.qvel.len());
        r.push(t);
        r.extend(s.qpos);
        r.extend(s.qvel);
        r
    };
    rows.push(row(&world, 0.0));
    for (k, c) in controls.iter().enumerate() {
        world.step(c).with_context(|| format!("env step {k}"))?;
        // Rounded so that t reads 0.3, not 0.30000000000000004.
        let t = ((k + 1) as f64 * env_dt * 1e9).round() / 1e9;
        rows.push(row(&world, t));
    }
    Ok(rows)
}

/// Writes trace rows as CSV with the standard header.
pub fn write_csv(path: &Path, nq: usize, nv: usize, rows: &[Vec<f64>]) -> Result<()> {
    let mut out = String::from("t");
    for i in 0..nq {
        write!(out, ",qpos{i}")?;
    }
    for i in 0..nv {
        write!(out, ",qvel{i}")?;
    }
    out.push('\n');
    for r in rows {
        for (i, v) in r.iter().enumerate() {
            if i > 0 {
                out.push(',');
            }
            write_number(&mut out, *v);
        }
        out.push('\n');
    }
    crate::fsutil::write_atomically(path, out.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Shortest round-trip form, in exponent notation for tiny and huge values
/// (Rust's `{}` would spell 1e-20 with twenty zeros).
fn write_number(out: &mut String, v: f64) {
    let a = v.abs();
    if v == 0.0 || (1e-4..1e9).contains(&a) {
        let _ = write!(out, "{v}");
    } else {
        let _ = write!(out, "{v:e}");
    }
}

/// Reads a trace CSV (ours or MuJoCo's) into rows of numbers, header skipped.
pub fn read_csv(path: &Path) -> Result<Vec<Vec<f64>>> {
    let text = crate::fsutil::read_text(path)?;
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let row = line
            .split(',')
            .map(|f| f.trim().parse::<f64>())
            .collect::<Result<Vec<_>, _>>()
            .with_context(|| format!("{}:{}: not a row of numbers", path.display(), i + 1))?;
        rows.push(row);
    }
    Ok(rows)
}
