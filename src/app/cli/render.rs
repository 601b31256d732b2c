//! `shes render`: an episode drawn top-down (SVG) or replayed in 3D (HTML).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use super::{RobotArgs, scene_help};
use crate::app::{episode, replay};
use crate::env::{Mode, Scenario};
use crate::train::{Trained, learner};

/// `shes render`'s flags.
#[derive(clap::Args, Debug)]
pub struct RenderArgs {
    #[arg(long, help = scene_help("gather, or the checkpoint's"))]
    scene: Option<String>,
    /// A trained checkpoint to run.
    #[arg(long, conflicts_with = "controls")]
    checkpoint: Option<PathBuf>,
    /// Episode seed (targets, objects).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Open-loop controls CSV (as for trace); zeros after its last row.
    #[arg(long)]
    controls: Option<PathBuf>,
    /// Draw a training episode (the maze's random target) instead of the
    /// evaluation protocol.
    #[arg(long)]
    training: bool,
    /// Output file: .svg draws the episode top-down, .html writes a
    /// self-contained 3D replay (open it in a browser; works offline).
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    robot: RobotArgs,
}

/// What `shes render` writes, by the output's extension.
enum Picture {
    /// A top-down SVG.
    Svg,
    /// A 3D replay page.
    Html,
}

impl Picture {
    fn of(out: &Path) -> Result<Picture> {
        let ext = out.extension().and_then(|e| e.to_str()).unwrap_or("");
        match ext.to_ascii_lowercase().as_str() {
            "svg" => Ok(Picture::Svg),
            "html" | "htm" => Ok(Picture::Html),
            _ => anyhow::bail!(
                "--out {}: the extension chooses the picture, .svg (top-down) or .html (3D replay)",
                out.display()
            ),
        }
    }
}

/// `shes render`: one episode, drawn top-down (SVG) or replayed in 3D
/// (HTML).
pub fn render_episode(args: RenderArgs) -> Result<()> {
    let RenderArgs {
        scene,
        checkpoint,
        seed,
        controls,
        training,
        out,
        robot,
    } = args;
    let picture = Picture::of(&out)?;
    let mode = if training {
        Mode::Training
    } else {
        Mode::Evaluation
    };
    let record = match checkpoint {
        Some(path) => {
            let Trained {
                resolved,
                mut world,
                mut learner,
                mut state,
                ..
            } = Trained::open(&path, robot.given()?)?;
            if let Some(s) = scene {
                // Another scene: its networks must fit the checkpoint's.
                world = resolved.scenario(crate::env::scenes::load(&s)?, world.robot);
                learner = learner::build(&resolved, &world)?;
                state = learner::state_from(learner.as_ref(), state).map_err(|m| {
                    anyhow::anyhow!("{} does not fit --scene {s}: {m}", path.display())
                })?;
            }
            episode::record_episode(
                &world,
                seed,
                mode,
                episode::trained(learner.as_ref(), &state),
            )
        }
        None => {
            let model = robot.load()?;
            let scene = crate::env::scenes::load(scene.as_deref().unwrap_or("gather"))?;
            let rows = match controls {
                Some(path) => super::trace::read_controls(&path, &model)?,
                None => Vec::new(),
            };
            episode::record_episode(
                &Scenario::new(scene, model),
                seed,
                mode,
                episode::open_loop(&rows),
            )
        }
    };
    let page = match picture {
        Picture::Svg => crate::app::render::svg(&record),
        Picture::Html => replay::html(&record),
    };
    crate::fsutil::write_atomically(&out, page.as_bytes())
        .with_context(|| format!("cannot write {}", out.display()))?;
    eprintln!(
        "{} -> {} ({} bytes)",
        record.title,
        out.display(),
        page.len()
    );
    Ok(())
}
