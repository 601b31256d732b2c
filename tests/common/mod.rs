//! What several test targets share.

/// A configuration small enough for CI: 8 rollouts of one 50-step episode.
#[allow(dead_code)] // not every test target uses it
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

/// Checkpoint bytes of format 2 rewritten as format 1 (written before
/// checkpoints recorded the bits): no fingerprint field, a new checksum.
#[allow(dead_code)] // not every test target uses it
pub fn as_format_1(v2: &[u8]) -> Vec<u8> {
    let marker = u32::from_le_bytes(v2[12..16].try_into().unwrap());
    let body_start = if marker == 1 { 24 } else { 16 };
    let mut v1 = [&v2[..8], &1u32.to_le_bytes(), &v2[body_start..v2.len() - 8]].concat();
    let sum = shes::hash::fnv1a(&v1);
    v1.extend_from_slice(&sum.to_le_bytes());
    v1
}
