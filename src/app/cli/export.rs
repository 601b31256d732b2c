//! `shes export`: a checkpoint's trained policies as a `shes-policy` JSON file.

use std::path::PathBuf;

use anyhow::{Context, Result};

use super::RobotArgs;
use crate::train::Trained;

/// `shes export`'s flags.
#[derive(clap::Args, Debug)]
pub struct ExportArgs {
    /// A checkpoint: RUN/checkpoints/latest.ckpt or gen-NNNNNN.ckpt.
    #[arg(long)]
    checkpoint: PathBuf,
    /// Output JSON file.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    robot: RobotArgs,
}

/// `shes export`: a checkpoint's policies as a `shes-policy` JSON file.
pub fn export(args: ExportArgs) -> Result<()> {
    let trained = Trained::open(&args.checkpoint, args.robot.given()?)?;
    let doc = trained
        .learner
        .export(&trained.config.scene, &trained.state);
    crate::fsutil::write_atomically(&args.out, doc.to_string().as_bytes())
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    eprintln!(
        "{} (generation {}) -> {}",
        args.checkpoint.display(),
        trained.state[0].generation,
        args.out.display()
    );
    Ok(())
}
