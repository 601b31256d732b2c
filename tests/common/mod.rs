//! What several test targets share.

/// A configuration small enough for CI: 8 rollouts of one 50-step episode.
pub const TINY: &[&str] = &[
    "--set",
    "policies=8",
    "--set",
    "episodes=1",
    "--set",
    "episode_steps=50",
    "--set",
    "noise_table_size=2000000",
    "--set",
    "hidden=[16]",
    "--set",
    "eval_every=2",
    "--set",
    "eval_episodes=2",
    "--set",
    "checkpoint_every=1",
    "--set",
    "obs_fraction=0.5",
    "--quiet",
];
