//! `shes trace`: open-loop controls in, the MuJoCo-layout state trace out.

use std::path::{Path, PathBuf};

use anyhow::Result;

use super::RobotArgs;
use crate::app::episode;
use crate::sim::physics::{Base, PhysicsConfig};
use crate::sim::robot::RobotModel;

/// `shes trace`'s flags.
#[derive(clap::Args, Debug)]
pub struct TraceArgs {
    /// Controls CSV: one row per env step, one column per actuator.
    #[arg(long)]
    controls: PathBuf,
    /// Output trace CSV.
    #[arg(long)]
    out: PathBuf,
    /// Weld the root at its start pose.
    #[arg(long)]
    fixed_base: bool,
    /// Start qpos: nq comma-separated numbers (default: the reference reset).
    #[arg(long, allow_hyphen_values = true)]
    init_qpos: Option<String>,
    /// Trace on other physics: a TOML file of physics keys, as `shes eval
    /// --physics` reads (default: the nominal physics).
    #[arg(long, value_name = "FILE.toml")]
    physics: Option<PathBuf>,
    #[command(flatten)]
    robot: RobotArgs,
}

pub(super) fn read_controls(path: &Path, model: &RobotModel) -> Result<Vec<Vec<f64>>> {
    let text = crate::fsutil::read_text(path)?;
    crate::app::trace::parse_controls(&text, &path.display().to_string(), model.actuators.len())
}

/// `shes trace`: open-loop controls in, the MuJoCo-layout state trace out.
pub fn trace_controls(args: TraceArgs) -> Result<()> {
    let TraceArgs {
        controls,
        out,
        fixed_base,
        init_qpos,
        physics,
        robot,
    } = args;
    let model = robot.load()?;
    let rows = read_controls(&controls, &model)?;
    let qpos0 = match init_qpos {
        Some(q) => crate::app::trace::parse_qpos(&q, model.nq())?,
        None => model.reference_qpos(),
    };
    let physics = match physics {
        Some(path) => super::read_physics(&path, &PhysicsConfig::default())?,
        None => PhysicsConfig::default(),
    };
    let base = if fixed_base { Base::Fixed } else { Base::Free };
    let trace_rows = crate::app::trace::run(&model, &physics, base, &qpos0, &rows)?;
    crate::app::trace::write_csv(&out, model.nq(), model.nv(), &trace_rows)?;
    eprintln!(
        "wrote {} to {}",
        episode::plural(trace_rows.len(), "row"),
        out.display()
    );
    Ok(())
}
