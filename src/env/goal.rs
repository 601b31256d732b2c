//! Walking to a goal: the inputs that tell a walker where its goal lies and
//! the reward for closing in on it. Flagrun's flags and the SHES
//! controller's goals are both such goals, so a primitive trained on one
//! reads the other.

use crate::sim::sensors::wrap_angle;

/// Distance (m) within which a goal counts as reached.
pub const REACH_RADIUS: f64 = 1.0;

/// The authors' goal inputs: sin θ, cos θ and `d` / 1000, where θ is the
/// bearing of `target` from `torso` minus the torso's `yaw`.
pub fn bearing_inputs(torso: [f64; 2], yaw: f64, target: [f64; 2], d: f64) -> [f32; 3] {
    let theta = wrap_angle(libm::atan2(target[1] - torso[1], target[0] - torso[0]) - yaw);
    [
        libm::sin(theta) as f32,
        libm::cos(theta) as f32,
        (d / 1000.0) as f32,
    ]
}

/// The reward for being `d_t` from a goal set `d_c` away:
/// 1 − d_t/d_c, plus 1 within [`REACH_RADIUS`].
pub fn walk_reward(d_t: f64, d_c: f64) -> f64 {
    1.0 - d_t / d_c + if d_t < REACH_RADIUS { 1.0 } else { 0.0 }
}

/// Progress towards one goal: 1 − d/d_c at its last step (1: reached its
/// centre, 0: no closer than where it was set, < 0: walked away).
pub fn progress(d_last: f64, d_c: f64) -> f64 {
    1.0 - d_last / d_c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn walk_reward_terms() {
        assert_eq!(walk_reward(5.0, 5.0), 0.0);
        assert_eq!(walk_reward(2.5, 5.0), 0.5);
        assert_eq!(walk_reward(0.5, 5.0), 1.9);
        assert_eq!(walk_reward(10.0, 5.0), -1.0);
        assert_eq!(progress(1.0, 4.0), 0.75);
    }

    #[test]
    fn bearing_is_relative_to_the_torso_heading() {
        // Straight to the left of a robot facing +x.
        let b = bearing_inputs([1.0, 1.0], 0.0, [1.0, 3.0], 2.0);
        assert!((b[0] - 1.0).abs() < 1e-6 && b[1].abs() < 1e-6 && (b[2] - 0.002).abs() < 1e-9);
        // Facing +y it is straight ahead.
        let b = bearing_inputs([1.0, 1.0], std::f64::consts::FRAC_PI_2, [1.0, 3.0], 2.0);
        assert!(b[0].abs() < 1e-6 && (b[1] - 1.0).abs() < 1e-6);
    }
}
