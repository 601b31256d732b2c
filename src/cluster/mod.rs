//! Training over several processes (MPI ranks, the `mpi` feature).
//!
//! Every rank holds the same run: rank 0 opens or creates the folder and
//! sends the others a [`Bundle`] (config, scene, robot, state as checkpoint
//! bytes); they build the same learner from it and never write. Each
//! generation, every rank derives the same work items from the state, runs
//! its contiguous [`share`] of them on its own threads, and the outcomes
//! are gathered, in item order, to every rank, which folds them into the
//! same next state. Only the outcomes travel: about 120 bytes per
//! rollout (31 kB per paper-setting generation), whatever the network
//! size. So the bytes written are those of a single process for any number
//! of ranks and threads.

#[cfg(feature = "mpi")]
pub mod mpi;

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::Result;

use crate::es::checkpoint::{CheckpointError, Reader, Writer};
use crate::sim::robot::RobotFiles;
use crate::train::Run;

/// The items rank `rank` of `ranks` runs out of `items`: contiguous
/// blocks in rank order, the first `items % ranks` ranks one item more.
pub fn share(items: usize, ranks: usize, rank: usize) -> Range<usize> {
    let (base, extra) = (items / ranks, items % ranks);
    let start = rank * base + rank.min(extra);
    start..start + base + usize::from(rank < extra)
}

/// What rank 0 sends every other rank so that it can build the same run.
#[derive(Clone, Debug, PartialEq)]
pub struct Bundle {
    pub dir: PathBuf,
    pub config: String,
    pub scene: String,
    pub robot: RobotFiles,
    pub checkpoint: Vec<u8>,
}

impl Bundle {
    pub fn of(run: &Run) -> Bundle {
        Bundle {
            dir: run.dir.clone(),
            config: run.config.to_toml(),
            scene: run.scene_text.clone(),
            robot: run.robot.clone(),
            checkpoint: run.checkpoint_bytes(),
        }
    }

    pub fn encode(&self) -> Vec<u8> {
        let mut w = Writer::default();
        let r = &self.robot;
        for s in [
            &self.dir.display().to_string(),
            &self.config,
            &self.scene,
            &r.urdf,
            &r.urdf_name,
            &r.params,
            &r.params_name,
        ] {
            w.str(s);
        }
        w.u64(self.checkpoint.len() as u64);
        w.bytes.extend_from_slice(&self.checkpoint);
        w.bytes
    }

    pub fn decode(bytes: &[u8]) -> Result<Bundle, CheckpointError> {
        let mut r = Reader::new(bytes, "the run sent by rank 0");
        let dir = PathBuf::from(r.str("dir")?);
        let config = r.str("config")?;
        let scene = r.str("scene")?;
        let robot = RobotFiles {
            urdf: r.str("robot.urdf")?,
            urdf_name: r.str("robot.urdf_name")?,
            params: r.str("robot.params")?,
            params_name: r.str("robot.params_name")?,
        };
        let n = r.u64("checkpoint")? as usize;
        let checkpoint = r.rest();
        if checkpoint.len() != n {
            return Err(CheckpointError::Truncated {
                path: "the run sent by rank 0".into(),
                field: "checkpoint",
            });
        }
        Ok(Bundle {
            dir,
            config,
            scene,
            robot,
            checkpoint: checkpoint.to_vec(),
        })
    }

    /// The same run, in step with rank 0's and writing nothing.
    pub fn into_run(self, cancel: Arc<AtomicBool>) -> Result<Run> {
        Run::follower(
            Path::new(&self.dir),
            &self.config,
            self.scene,
            self.robot,
            &self.checkpoint,
            cancel,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shares_cover_every_item_once_in_rank_order() {
        for items in [0, 1, 7, 256, 1000] {
            for ranks in 1..=9 {
                let mut next = 0;
                for rank in 0..ranks {
                    let s = share(items, ranks, rank);
                    assert_eq!(s.start, next, "{items} items, {ranks} ranks");
                    assert!(s.len() == items / ranks || s.len() == items / ranks + 1);
                    next = s.end;
                }
                assert_eq!(next, items);
            }
        }
    }

    #[test]
    fn a_bundle_travels_whole_and_a_cut_one_is_an_error() {
        let b = Bundle {
            dir: "runs/x".into(),
            config: "seed = 3\n".into(),
            scene: "[arena]\n".into(),
            robot: RobotFiles::ant(),
            checkpoint: vec![1, 2, 3, 250],
        };
        let bytes = b.encode();
        assert_eq!(Bundle::decode(&bytes).unwrap(), b);
        for cut in [0, 10, bytes.len() - 1] {
            assert!(Bundle::decode(&bytes[..cut]).is_err(), "cut at {cut}");
        }
    }
}
