//! Range sensors for the Gather objects.
//!
//! Per kind of object, `bins` bins split `span` radians centred on the
//! torso's heading (angles measured counter-clockwise from it, wrapped to
//! [−π, π)). Bin b covers [−span/2 + b·w, −span/2 + (b+1)·w), w = span/bins.
//! Each bin reads the intensity of the nearest object in it within `range`
//! R: 1 − d²/R² (quadratic, the authors') or 1 − d/R (linear, rllab's); 0 if
//! the bin sees nothing. With `occlusion`, an object hidden by a wall (a
//! parry3d ray cast against the scene's boxes) is not seen. Angles use
//! `libm::atan2`, so readings are the same bits on every machine.

use std::f64::consts::PI;

use crate::sim::scene::{Falloff, SensorConfig};

/// Wraps an angle to [−π, π).
pub fn wrap_angle(a: f64) -> f64 {
    (a + PI).rem_euclid(2.0 * PI) - PI
}

/// Fills `out` (`config.bins` values) with the readings of `objects` (x, y)
/// seen from `origin` facing `yaw`. `visible(object)` says whether a wall
/// hides it (only asked when `config.occlusion` is on).
pub fn sense(
    config: &SensorConfig,
    origin: [f64; 2],
    yaw: f64,
    objects: impl Iterator<Item = [f64; 2]>,
    visible: impl Fn([f64; 2]) -> bool,
    out: &mut [f32],
) {
    out.fill(0.0);
    let width = config.span / config.bins as f64;
    let half = config.span / 2.0;
    let range2 = config.range * config.range;
    for object in objects {
        let (dx, dy) = (object[0] - origin[0], object[1] - origin[1]);
        let d2 = dx * dx + dy * dy;
        if d2 > range2 {
            continue;
        }
        let angle = wrap_angle(libm::atan2(dy, dx) - yaw);
        if angle < -half || angle >= half {
            continue;
        }
        let bin = (((angle + half) / width) as usize).min(config.bins - 1);
        let intensity = match config.falloff {
            Falloff::Quadratic => 1.0 - d2 / range2,
            Falloff::Linear => 1.0 - d2.sqrt() / config.range,
        } as f32;
        // The nearest object has the highest intensity.
        if intensity > out[bin] && (!config.occlusion || visible(object)) {
            out[bin] = intensity;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(bins: usize, span: f64, falloff: Falloff) -> SensorConfig {
        SensorConfig {
            bins,
            span,
            range: 8.0,
            falloff,
            occlusion: false,
        }
    }

    fn read(c: &SensorConfig, yaw: f64, objects: &[[f64; 2]]) -> Vec<f32> {
        let mut out = vec![9.0; c.bins];
        sense(
            c,
            [1.0, 2.0],
            yaw,
            objects.iter().map(|o| [o[0] + 1.0, o[1] + 2.0]),
            |_| true,
            &mut out,
        );
        out
    }

    #[test]
    fn bins_at_hand_computed_angles() {
        // 10 bins over 2π: bin b covers [-π + b·36°, -π + (b+1)·36°); straight
        // ahead (0°) starts bin 5.
        let c = config(10, 2.0 * PI, Falloff::Quadratic);
        let r = read(&c, 0.0, &[[4.0, 0.0]]);
        assert_eq!(r[5], 1.0 - 16.0 / 64.0);
        assert_eq!(r.iter().filter(|&&v| v != 0.0).count(), 1);
        // 90° to the left: (90 + 180) / 36 = 7.5 -> bin 7.
        let r = read(&c, 0.0, &[[0.0, 2.0]]);
        assert_eq!(r[7], 1.0 - 4.0 / 64.0);
        // Heading matters: facing +y, the same object is straight ahead.
        let r = read(&c, PI / 2.0, &[[0.0, 2.0]]);
        assert_eq!(r[5], 1.0 - 4.0 / 64.0);
    }

    #[test]
    fn bin_edges_and_wrap_around() {
        let c = config(10, 2.0 * PI, Falloff::Quadratic);
        // Just left of -144° is bin 1, just right bin 0 (edge at -180 + 36).
        let at = |deg: f64| {
            [
                3.0 * libm::cos(deg.to_radians()),
                3.0 * libm::sin(deg.to_radians()),
            ]
        };
        assert!(read(&c, 0.0, &[at(-143.9)])[1] > 0.0);
        assert!(read(&c, 0.0, &[at(-144.1)])[0] > 0.0);
        // Straight behind (±180°) is bin 0 from both sides; a hair left of
        // +180° is the last bin.
        assert!(read(&c, 0.0, &[at(180.0)])[0] > 0.0);
        assert!(read(&c, 0.0, &[at(179.9)])[9] > 0.0);
        assert!(read(&c, 0.0, &[at(-179.9)])[0] > 0.0);
        // Yaw past π wraps: facing 350° (= -10°), an object at +5° is 15°
        // to the left of the heading: bin 5.
        assert!(read(&c, 350f64.to_radians(), &[at(5.0)])[5] > 0.0);
        assert_eq!(wrap_angle(PI), -PI);
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
    }

    #[test]
    fn range_span_and_nearest() {
        let c = config(10, 2.0 * PI, Falloff::Quadratic);
        assert!(
            read(&c, 0.0, &[[8.5, 0.0]]).iter().all(|&v| v == 0.0),
            "out of range"
        );
        // Two objects in one bin: the nearer wins.
        let r = read(&c, 0.0, &[[6.0, 0.1], [2.0, 0.0]]);
        assert_eq!(r[5], 1.0 - 4.0 / 64.0);
        let r = read(&c, 0.0, &[[2.0, 0.0], [6.0, 0.1]]);
        assert_eq!(r[5], 1.0 - 4.0 / 64.0);
        // Linear falloff.
        let l = config(10, 2.0 * PI, Falloff::Linear);
        assert_eq!(read(&l, 0.0, &[[4.0, 0.0]])[5], 0.5);
        // A span of π sees nothing behind.
        let front = config(4, PI, Falloff::Quadratic);
        assert!(read(&front, 0.0, &[[-3.0, 0.0]]).iter().all(|&v| v == 0.0));
        assert!(read(&front, 0.0, &[[3.0, 0.1]])[2] > 0.0);
    }

    #[test]
    fn occlusion_hides_what_the_test_says() {
        let mut c = config(10, 2.0 * PI, Falloff::Quadratic);
        c.occlusion = true;
        let mut out = vec![0.0; 10];
        sense(
            &c,
            [0.0, 0.0],
            0.0,
            [[3.0, 0.0], [0.0, 3.0]].into_iter(),
            |o| o[1] == 0.0,
            &mut out,
        );
        assert!(out[5] > 0.0 && out[7] == 0.0);
    }
}
