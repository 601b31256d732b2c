//! Top-down pictures of an episode, as hand-written SVG (no C, no fonts to
//! load): walls, the objects (eaten ones crossed out), the torso's path,
//! the targets.

use std::fmt::Write as _;

use super::episode::EpisodeRecord;
use crate::train::chart::escape;

/// The SVG text of a record.
pub fn svg(record: &EpisodeRecord) -> String {
    let (lo, hi) = bounds(record);
    let (w, h) = (hi[0] - lo[0], hi[1] - lo[1]);
    let map = Map {
        lo,
        hi,
        px: 600.0 / w.max(h),
    };
    // 30 px of title on top, 44 px of scale and legend below.
    let (width, height) = (w * map.px, h * map.px + 30.0 + 44.0);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" font-family="sans-serif" font-size="13">"#
    );
    let _ = writeln!(s, r##"<rect width="100%" height="100%" fill="#fafaf7"/>"##);
    let _ = writeln!(s, r#"<text x="8" y="20">{}</text>"#, escape(&record.title));
    walls(&mut s, record, &map);
    objects(&mut s, record, &map);
    targets(&mut s, record, &map);
    goals(&mut s, record, &map);
    path(&mut s, record, &map);
    legend(&mut s, record, map.px, h * map.px + 30.0);
    s.push_str("</svg>\n");
    s
}

/// The world's (x, y) box a record shows: walls, path, objects, targets,
/// plus a margin.
fn bounds(record: &EpisodeRecord) -> ([f64; 2], [f64; 2]) {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    let mut grow = |p: [f64; 2], r: f64| {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k] - r);
            hi[k] = hi[k].max(p[k] + r);
        }
    };
    for w in &record.walls {
        grow(
            [
                w.center[0] - w.half_extents[0],
                w.center[1] - w.half_extents[1],
            ],
            0.0,
        );
        grow(
            [
                w.center[0] + w.half_extents[0],
                w.center[1] + w.half_extents[1],
            ],
            0.0,
        );
    }
    for &p in record
        .path
        .iter()
        .chain(&record.targets)
        .chain(record.goals.iter().map(|g| &g.target))
    {
        grow(p, 1.0);
    }
    for o in &record.objects {
        grow(o.position, 1.0);
    }
    if !lo[0].is_finite() {
        lo = [-1.0, -1.0];
        hi = [1.0, 1.0];
    }
    (lo, hi)
}

/// World metres to picture pixels: y up, 30 px of title on top.
struct Map {
    lo: [f64; 2],
    hi: [f64; 2],
    /// Pixels per metre.
    px: f64,
}

impl Map {
    fn to(&self, p: [f64; 2]) -> (f64, f64) {
        (
            (p[0] - self.lo[0]) * self.px,
            30.0 + (self.hi[1] - p[1]) * self.px,
        )
    }
}

fn walls(s: &mut String, record: &EpisodeRecord, map: &Map) {
    for wall in &record.walls {
        let (x, y) = map.to([
            wall.center[0] - wall.half_extents[0],
            wall.center[1] + wall.half_extents[1],
        ]);
        let _ = writeln!(
            s,
            r##"<rect x="{x:.1}" y="{y:.1}" width="{:.1}" height="{:.1}" fill="#6b6b6b" stroke="#4a4a4a"/>"##,
            2.0 * wall.half_extents[0] * map.px,
            2.0 * wall.half_extents[1] * map.px
        );
    }
}

/// Apples green, bombs red; eaten ones crossed out.
fn objects(s: &mut String, record: &EpisodeRecord, map: &Map) {
    for o in &record.objects {
        let (x, y) = map.to(o.position);
        let colour = if o.apple { "#2e9d3a" } else { "#d1342f" };
        let r = 0.35 * map.px;
        match o.eaten_at {
            None => {
                let _ = writeln!(
                    s,
                    r#"<circle cx="{x:.1}" cy="{y:.1}" r="{r:.1}" fill="{colour}"/>"#
                );
            }
            Some(_) => {
                let _ = writeln!(
                    s,
                    r#"<circle cx="{x:.1}" cy="{y:.1}" r="{r:.1}" fill="none" stroke="{colour}" stroke-width="2"/>"#
                );
                let _ = writeln!(
                    s,
                    r#"<path d="M{:.1},{:.1} L{:.1},{:.1} M{:.1},{:.1} L{:.1},{:.1}" stroke="{colour}" stroke-width="2"/>"#,
                    x - r,
                    y - r,
                    x + r,
                    y + r,
                    x - r,
                    y + r,
                    x + r,
                    y - r
                );
            }
        }
    }
}

/// The targets, each with its success radius when it has one.
fn targets(s: &mut String, record: &EpisodeRecord, map: &Map) {
    for &t in &record.targets {
        let (x, y) = map.to(t);
        if let Some(radius) = record.target_radius {
            let _ = writeln!(
                s,
                r##"<circle cx="{x:.1}" cy="{y:.1}" r="{:.1}" fill="#d1342f" fill-opacity="0.12" stroke="#d1342f" stroke-dasharray="4 3"/>"##,
                radius * map.px
            );
        }
        let _ = writeln!(
            s,
            r##"<circle cx="{x:.1}" cy="{y:.1}" r="5" fill="#d1342f"/>"##
        );
    }
}

/// Each goal the controller set, from where it was set.
fn goals(s: &mut String, record: &EpisodeRecord, map: &Map) {
    for goal in &record.goals {
        let (x1, y1) = map.to(goal.from);
        let (x2, y2) = map.to(goal.target);
        let _ = writeln!(
            s,
            r##"<line x1="{x1:.1}" y1="{y1:.1}" x2="{x2:.1}" y2="{y2:.1}" stroke="#e08a1e" stroke-width="1" stroke-dasharray="3 2"/>"##
        );
        let _ = writeln!(
            s,
            r##"<circle cx="{x2:.1}" cy="{y2:.1}" r="3.5" fill="#e08a1e"/>"##
        );
    }
}

/// The torso's path, its start filled and its end hollow.
fn path(s: &mut String, record: &EpisodeRecord, map: &Map) {
    if let Some(&start) = record.path.first() {
        let points: Vec<String> = record
            .path
            .iter()
            .map(|&p| {
                let (x, y) = map.to(p);
                format!("{x:.1},{y:.1}")
            })
            .collect();
        let _ = writeln!(
            s,
            r##"<polyline points="{}" fill="none" stroke="#1f5fbf" stroke-width="2"/>"##,
            points.join(" ")
        );
        let (x, y) = map.to(start);
        let _ = writeln!(
            s,
            r##"<circle cx="{x:.1}" cy="{y:.1}" r="5" fill="#1f5fbf"/>"##
        );
        let (x, y) = map.to(*record.path.last().expect("non-empty"));
        let _ = writeln!(
            s,
            r##"<circle cx="{x:.1}" cy="{y:.1}" r="4" fill="white" stroke="#1f5fbf" stroke-width="2"/>"##
        );
    }
}

/// A metre scale bar and a key to what the picture holds, below the map
/// (which ends at `top` px); `px` pixels per metre.
fn legend(s: &mut String, record: &EpisodeRecord, px: f64, top: f64) {
    // The longest 1, 2 or 5 × 10^k metres that fits in 120 px.
    let most = 120.0 / px;
    let magnitude = 10f64.powf(most.log10().floor());
    let metres = [5.0, 2.0, 1.0]
        .iter()
        .map(|m| m * magnitude)
        .find(|m| *m <= most)
        .unwrap_or(magnitude);
    let (y, bar) = (top + 16.0, metres * px);
    let _ = writeln!(
        s,
        r##"<path d="M8,{:.1} V{y:.1} H{:.1} V{:.1}" fill="none" stroke="#333" stroke-width="1.5"/><text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="11">{metres} m</text>"##,
        y - 4.0,
        8.0 + bar,
        y - 4.0,
        8.0 + bar / 2.0,
        y + 13.0
    );
    let mut x = 8.0 + bar.max(30.0) + 22.0;
    let mut key = |mark: String, label: &str| {
        let _ = writeln!(
            s,
            r#"<g transform="translate({x:.1},{y:.1})">{mark}</g><text x="{:.1}" y="{:.1}" font-size="11">{label}</text>"#,
            x + 14.0,
            y + 4.0
        );
        x += 22.0 + 6.5 * label.len() as f64;
    };
    if !record.path.is_empty() {
        key(
            r##"<line x1="-6" y1="0" x2="8" y2="0" stroke="#1f5fbf" stroke-width="2"/><circle r="4" fill="#1f5fbf"/>"##.into(),
            "torso path from its start",
        );
        key(
            r##"<circle r="4" fill="white" stroke="#1f5fbf" stroke-width="2"/>"##.into(),
            "end",
        );
    }
    if !record.targets.is_empty() {
        let label = match record.target_radius {
            Some(r) => format!("target, {r} m radius"),
            None => "target".into(),
        };
        key(r##"<circle r="5" fill="#d1342f"/>"##.into(), &label);
    }
    if !record.goals.is_empty() {
        key(
            r##"<line x1="-8" y1="0" x2="4" y2="0" stroke="#e08a1e" stroke-dasharray="3 2"/><circle r="3.5" fill="#e08a1e"/>"##.into(),
            "controller goals",
        );
    }
    if record.objects.iter().any(|o| o.apple) {
        key(r##"<circle r="5" fill="#2e9d3a"/>"##.into(), "apple");
    }
    if record.objects.iter().any(|o| !o.apple) {
        key(r##"<circle r="5" fill="#d1342f"/>"##.into(), "bomb");
    }
    if record.objects.iter().any(|o| o.eaten_at.is_some()) {
        key(
            r##"<circle r="5" fill="none" stroke="#777" stroke-width="2"/><path d="M-5,-5 L5,5 M-5,5 L5,-5" stroke="#777" stroke-width="2"/>"##.into(),
            "eaten",
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::episode::Film;
    use crate::env::gather::Object;
    use crate::hrl::GoalSet;
    use crate::sim::physics::StaticBox;

    #[test]
    fn draws_every_part() {
        let record = EpisodeRecord {
            title: "a <test>".into(),
            walls: vec![StaticBox {
                center: [0.0, 0.0, 1.0],
                half_extents: [1.0, 2.0, 1.0],
            }],
            path: vec![[3.0, 3.0], [4.0, 3.5]],
            targets: vec![[5.0, 5.0]],
            target_radius: Some(2.0),
            objects: vec![
                Object {
                    position: [-3.0, 1.0],
                    apple: true,
                    eaten_at: None,
                },
                Object {
                    position: [-3.0, -1.0],
                    apple: false,
                    eaten_at: Some(4),
                },
            ],
            goals: vec![GoalSet {
                step: 0,
                from: [3.0, 3.0],
                target: [6.0, 2.0],
            }],
            total_reward: 0.0,
            steps: 1,
            film: Film::default(),
        };
        let svg = svg(&record);
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>\n"));
        assert!(svg.contains("a &lt;test&gt;"));
        assert_eq!(svg.matches("<rect").count(), 2, "background and one wall");
        assert!(svg.contains("<polyline"));
        assert!(svg.contains("<path d="), "the eaten bomb is crossed out");
        assert_eq!(
            svg.matches(r##"fill="#2e9d3a""##).count(),
            2,
            "one uneaten apple, and one in the key"
        );
        for key in [
            "torso path",
            "target, 2 m radius",
            "controller goals",
            "apple",
            "bomb",
            "eaten",
        ] {
            assert!(svg.contains(key), "{key}");
        }
        // 600 px for the 11 m from the objects to the goal (1 m margins):
        // 2 m is the longest round length within 120 px.
        assert!(svg.contains(">2 m</text>"), "the scale bar");
    }
}
