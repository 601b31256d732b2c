//! Contacts as MuJoCo makes them for the robot's spheres and capsules
//! against the floor (the plane z = 0) and axis-aligned wall boxes: the same
//! points, normals, distances and tangent frames as MuJoCo 4.0.1's pair
//! functions. (Written from a description of them checked pair by pair
//! against MuJoCo on 1.1 M random poses; the floor pairs are pinned by
//! `tests/soft_constraints.rs`, the wall pairs only by Gather episodes
//! scoring as in MuJoCo.)
//!
//! A pair makes a contact when its surface distance is at most `threshold`
//! (the two geoms' margins summed); a contact's point is halfway between the
//! surfaces. Against the floor the normal is +z, pointing into the robot;
//! against a box it points from the robot into the box, as MuJoCo orders the
//! pair (lower geom type first).

use nalgebra::Vector3;

/// MuJoCo's `mjMINVAL`.
const MIN_VALUE: f64 = 1e-15;

/// One contact. `frame` holds the normal, then the two tangents.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    pub dist: f64,
    pub pos: Vector3<f64>,
    pub frame: [Vector3<f64>; 3],
}

/// An axis-aligned box: centre and half extents (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AaBox {
    pub center: Vector3<f64>,
    pub half: Vector3<f64>,
}

/// A unit vector and the length it had; a vector shorter than `MIN_VALUE`
/// becomes +x.
fn normalized(v: Vector3<f64>) -> (Vector3<f64>, f64) {
    let n = v.norm();
    if n < MIN_VALUE {
        (Vector3::x(), n)
    } else {
        (v * (1.0 / n), n)
    }
}

/// MuJoCo's contact frame: the normal, then a tangent from `hint` (or, with
/// none, +y unless the normal is near it, then +z) made orthogonal to it,
/// then their cross product.
pub fn contact_frame(normal: Vector3<f64>, hint: Option<Vector3<f64>>) -> [Vector3<f64>; 3] {
    let (x, _) = normalized(normal);
    let t = hint.unwrap_or(if -0.5 < x.y && x.y < 0.5 {
        Vector3::y()
    } else {
        Vector3::z()
    });
    let (y, _) = normalized(t - x * x.dot(&t));
    [x, y, x.cross(&y)]
}

impl AaBox {
    /// Whether a shape within `bound` of `center` may come within
    /// `threshold` of the box: the pair tests' conservative screen (a
    /// little slack, so that rounding never drops a contact they make).
    pub fn may_touch(&self, center: Vector3<f64>, bound: f64, threshold: f64) -> bool {
        let outside = (center - self.center).abs() - self.half;
        let gap2: f64 = outside.iter().map(|d| d.max(0.0) * d.max(0.0)).sum();
        let reach = bound + threshold + 1e-9;
        gap2 <= reach * reach
    }
}

/// A sphere against the floor.
pub fn floor_sphere(center: Vector3<f64>, radius: f64, threshold: f64, out: &mut Vec<Contact>) {
    floor_sphere_with_hint(center, radius, threshold, None, out);
}

fn floor_sphere_with_hint(
    center: Vector3<f64>,
    radius: f64,
    threshold: f64,
    hint: Option<Vector3<f64>>,
    out: &mut Vec<Contact>,
) {
    let height = center.z;
    if height > threshold + radius {
        return;
    }
    let dist = height - radius;
    let normal = Vector3::z();
    out.push(Contact {
        dist,
        pos: center + normal * (-dist / 2.0 - radius),
        frame: contact_frame(normal, hint),
    });
}

/// A capsule (centre, unit axis, half length, radius) against the floor: a
/// sphere test at each end, the +axis end first, the axis as tangent hint.
pub fn floor_capsule(
    center: Vector3<f64>,
    axis: Vector3<f64>,
    half_length: f64,
    radius: f64,
    threshold: f64,
    out: &mut Vec<Contact>,
) {
    let half = axis * half_length;
    for end in [center + half, center - half] {
        floor_sphere_with_hint(end, radius, threshold, Some(axis), out);
    }
}

/// A sphere against a box.
pub fn sphere_box(
    center: Vector3<f64>,
    radius: f64,
    b: &AaBox,
    threshold: f64,
    out: &mut Vec<Contact>,
) {
    let c = center - b.center;
    let h = b.half;
    let q = Vector3::from_fn(|i, _| {
        if h[i] > 0.0 {
            c[i].clamp(-h[i], h[i])
        } else {
            c[i]
        }
    });
    let (direction, distance) = normalized(q - c);
    if distance - radius > threshold {
        return;
    }
    let (local_pos, normal, dist) = if distance <= MIN_VALUE {
        // The centre is inside: out through the nearest face, the first of
        // −x, +x, −y, +y, −z, +z on a tie.
        let mut best = 2.0 * (h.x + h.y + h.z);
        let mut face = 0;
        for k in 0..6 {
            let bound = if k % 2 == 1 { h[k / 2] } else { -h[k / 2] };
            let gap = (bound - c[k / 2]).abs();
            if best > gap {
                best = gap;
                face = k;
            }
        }
        let mut e = Vector3::zeros();
        e[face / 2] = if face % 2 == 1 { -1.0 } else { 1.0 };
        (c + e * ((radius - best) / 2.0), e, -best - radius)
    } else {
        let deepest = c + direction * radius;
        (q * 0.5 + deepest * 0.5, direction, distance - radius)
    };
    out.push(Contact {
        dist,
        pos: local_pos + b.center,
        frame: contact_frame(normal, None),
    });
}

/// What the nearest-feature search of [`capsule_box`] found.
struct Nearest {
    /// Position along the segment, in half lengths (−1..1).
    segment: f64,
    /// Position along the edge, in its half length.
    along_edge: f64,
    /// −3 / −1: the −/+ end over a face; 0..8: an edge, `3 s₁ + s₂` with
    /// each `s` 0, 1, 2 for clamped low, interior, clamped high.
    kind: i32,
    /// The face the end is over (−1: the end is inside the box).
    face: i32,
    corner: usize,
    edge: usize,
}

/// A capsule against a box: sphere–box tests at up to two points of the
/// segment, the nearest-feature point and MuJoCo's heuristic second point.
pub fn capsule_box(
    center: Vector3<f64>,
    axis: Vector3<f64>,
    half_length: f64,
    radius: f64,
    b: &AaBox,
    threshold: f64,
    out: &mut Vec<Contact>,
) {
    let p = center - b.center;
    let s = axis * half_length;
    let Some(near) = nearest_feature(p, s, half_length, b.half) else {
        return;
    };
    let second = second_point(&near, axis, s, p, b.half);
    let at = |t: f64| b.center + p + s * t;
    sphere_box(at(near.segment), radius, b, threshold, out);
    if let Some(t2) = second {
        sphere_box(at(t2 + near.segment), radius, b, threshold, out);
    }
}

/// The segment's point nearest the box, over its two ends (when at most one
/// coordinate is outside the box) and the box's 12 edges.
fn nearest_feature(
    p: Vector3<f64>,
    s: Vector3<f64>,
    half_length: f64,
    h: Vector3<f64>,
) -> Option<Nearest> {
    let mut best = f64::INFINITY;
    let mut near: Option<Nearest> = None;
    for sign in [-1.0, 1.0] {
        let end = p + s * sign;
        let mut clamped = end;
        let (mut outside, mut face) = (0, -1);
        for j in 0..3 {
            if clamped[j] < -h[j] || clamped[j] > h[j] {
                outside += 1;
                face = j as i32;
                clamped[j] = clamped[j].clamp(-h[j], h[j]);
            }
        }
        if outside > 1 {
            continue;
        }
        let d2 = (clamped - end).norm_squared();
        if d2 < best {
            best = d2;
            near = Some(Nearest {
                segment: sign,
                along_edge: 0.0,
                kind: sign as i32 - 2,
                face,
                corner: 0,
                edge: 0,
            });
        }
    }
    for j in 0..3 {
        for i in (0..8usize).filter(|i| i & (1 << j) == 0) {
            let mut mid = Vector3::from_fn(|k, _| if i & (1 << k) != 0 { h[k] } else { -h[k] });
            mid[j] = 0.0;
            let delta = mid - p;
            let (a, bc, c) = (h[j] * h[j], -h[j] * s[j], half_length * half_length);
            let (u, v) = (-h[j] * delta[j], s.dot(&delta));
            let det = a * c - bc * bc;
            if det.abs() < MIN_VALUE {
                continue;
            }
            let inv = 1.0 / det;
            let (mut x1, mut x2) = ((c * u - bc * v) * inv, (a * v - bc * u) * inv);
            let (mut s1, mut s2) = (1, 1);
            if x1 > 1.0 {
                (x1, s1, x2) = (1.0, 2, (v - bc) * (1.0 / c));
            } else if x1 < -1.0 {
                (x1, s1, x2) = (-1.0, 0, (v + bc) * (1.0 / c));
            }
            let clamp_x1 = |x1: f64, s1: &mut i32| {
                if x1 > 1.0 {
                    *s1 = 2;
                    1.0
                } else if x1 < -1.0 {
                    *s1 = 0;
                    -1.0
                } else {
                    x1
                }
            };
            if x2 > 1.0 {
                (x2, s2) = (1.0, 2);
                x1 = clamp_x1((u - bc) * (1.0 / a), &mut s1);
            } else if x2 < -1.0 {
                (x2, s2) = (-1.0, 0);
                x1 = clamp_x1((u + bc) * (1.0 / a), &mut s1);
            }
            let mut gap = delta + s * -x2;
            gap[j] += h[j] * x1;
            let d2 = gap.norm_squared();
            if d2 < best - MIN_VALUE {
                best = d2;
                let kind = s1 * 3 + s2;
                near = Some(Nearest {
                    segment: x2,
                    along_edge: x1,
                    kind,
                    face: -1,
                    corner: i + (1 << j) * usize::from(s1 == 2),
                    edge: j,
                });
            }
        }
    }
    near
}

/// MuJoCo's second contact point along the segment, as an offset from the
/// nearest one (in half lengths), by the kind of the nearest feature.
/// Divisions by a zero axis component are meant: ±∞ or NaN never wins.
fn second_point(
    near: &Nearest,
    axis: Vector3<f64>,
    s: Vector3<f64>,
    p: Vector3<f64>,
    h: Vector3<f64>,
) -> Option<f64> {
    let direction =
        usize::from(s.x > 0.0) + 2 * usize::from(s.y > 0.0) + 4 * usize::from(s.z > 0.0);
    let t = near.segment;
    let min = |a: f64, b: f64| if b < a { b } else { a };
    if near.kind >= 0 && near.kind / 3 != 1 {
        // A corner.
        let mut x = direction ^ near.corner;
        if x == 0 || x == 7 {
            return None;
        }
        let (sign, de, dp) = if matches!(x, 1 | 2 | 4) {
            (1.0, 1.0 - t, 1.0 + t)
        } else {
            x = 7 - x;
            (-1.0, 1.0 + t, 1.0 - t)
        };
        let (ax, ax1, ax2) = match x {
            1 => (0, 1, 2),
            2 => (1, 2, 0),
            _ => (2, 0, 1),
        };
        if axis[ax] * axis[ax] > 0.5 {
            Some(sign * min(de, 2.0 * h[ax] / s[ax].abs()))
        } else {
            let t2 = min(
                min(dp, 2.0 * h[ax1] / s[ax1].abs()),
                2.0 * h[ax2] / s[ax2].abs(),
            );
            Some(-sign * t2)
        }
    } else if near.kind >= 0 {
        // The interior of an edge.
        let e = near.edge;
        let x = (direction ^ near.corner) & (7 - (1 << e));
        if !matches!(x, 1 | 2 | 4) {
            return None;
        }
        let (mut ax1, ax2) = match e {
            0 => (1, 2),
            1 => (2, 0),
            _ => (0, 1),
        };
        if axis[ax1].abs() > axis[ax2].abs() {
            ax1 = ax2;
        }
        let ax2 = 3 - e - ax1;
        let (sign, mut t2) = if x & (1 << ax2) != 0 {
            (1.0, 1.0 - t)
        } else {
            (-1.0, 1.0 + t)
        };
        t2 = min(t2, 2.0 * h[ax2] / s[ax2].abs());
        let eps = if (direction & (1 << e) != 0) == (x & (1 << ax2) != 0) {
            1.0 - near.along_edge
        } else {
            1.0 + near.along_edge
        };
        t2 = min(t2, h[e] * eps / s[e].abs());
        Some(sign * t2)
    } else {
        // An end over a face: where the segment leaves the slabs of the
        // other axes, walking from that end, or the other end.
        if near.face == -1 {
            return None;
        }
        let sign = if near.kind == -3 { 1.0 } else { -1.0 };
        let end = p + s * -sign;
        let mut t2 = 2.0;
        for i in (0..3).filter(|&i| i as i32 != near.face) {
            for bound in [h[i], -h[i]] {
                let tau = (bound - end[i]) / s[i] * sign;
                if tau > 0.0 && tau < t2 {
                    t2 = tau;
                }
            }
        }
        Some(sign * t2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The screen never drops a contact the pair tests make: capsules and
    /// spheres in random poses near a box, screened and not.
    #[test]
    fn the_box_screen_keeps_every_contact() {
        let b = AaBox {
            center: Vector3::new(1.0, -2.0, 0.5),
            half: Vector3::new(0.5, 2.0, 0.5),
        };
        let mut state = 7u64;
        let mut next = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let (mut found, mut touching) = (Vec::new(), 0);
        for _ in 0..20_000 {
            let center = b.center + Vector3::new(next() * 1.2, next() * 2.7, next() * 1.2);
            let axis = Vector3::new(next(), next(), next()).normalize();
            let (half_length, radius, threshold) = (0.2 * (1.0 + next()), 0.08, 0.02);
            found.clear();
            capsule_box(center, axis, half_length, radius, &b, threshold, &mut found);
            sphere_box(center, 0.25, &b, threshold, &mut found);
            let capsule_kept = b.may_touch(center, half_length + radius, threshold);
            let sphere_kept = b.may_touch(center, 0.25, threshold);
            let mut screened = Vec::new();
            if capsule_kept {
                capsule_box(
                    center,
                    axis,
                    half_length,
                    radius,
                    &b,
                    threshold,
                    &mut screened,
                );
            }
            if sphere_kept {
                sphere_box(center, 0.25, &b, threshold, &mut screened);
            }
            assert_eq!(found, screened, "at {center:?}");
            touching += usize::from(!found.is_empty());
        }
        // The poses do touch.
        assert!(touching > 2_000, "{touching}");
    }
}
