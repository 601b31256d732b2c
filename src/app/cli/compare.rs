//! `shes compare`: one metric of several groups of runs against env steps.

use std::path::PathBuf;

use anyhow::Result;

/// `shes compare`'s arguments.
#[derive(clap::Args, Debug)]
pub struct CompareArgs {
    /// Groups of runs: `a-seed1,a-seed2 b-seed1,b-seed2` (a folder alone
    /// is a group of one).
    #[arg(required = true, value_name = "RUN[,RUN...]")]
    groups: Vec<String>,
    /// The metrics.jsonl key to draw (eval_score, eval_score_best,
    /// controller_fitness_mean, primitive_fitness_mean, goal_reach_rate,
    /// eval_goal_reach_rate, eval_mean_progress, ...).
    #[arg(long, default_value = "eval_score")]
    metric: String,
    /// Output SVG file.
    #[arg(long)]
    out: PathBuf,
}

/// `shes compare`: one metric of groups of runs in one picture.
pub fn compare(args: CompareArgs) -> Result<()> {
    let CompareArgs {
        groups,
        metric,
        out,
    } = args;
    let groups: Vec<Vec<PathBuf>> = groups
        .iter()
        .map(|g| {
            g.split(',')
                .filter(|r| !r.is_empty())
                .map(PathBuf::from)
                .collect()
        })
        .collect();
    anyhow::ensure!(
        groups.iter().all(|g| !g.is_empty()),
        "every group needs a run folder"
    );
    crate::train::plot::compare(&groups, &metric, &out)?;
    eprintln!("wrote {}", out.display());
    Ok(())
}
