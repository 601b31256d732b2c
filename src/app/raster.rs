//! Top-down RGB frames of an env as it is now (Gymnasium's
//! `render_mode="rgb_array"`, so that video recorders work): a plain
//! software rasteriser, no fonts, no C.

use crate::env::Env;
use crate::sim::physics::StaticBox;

const FLOOR: [u8; 3] = [236, 236, 230];
const GRID: [u8; 3] = [214, 214, 206];
const WALL: [u8; 3] = [90, 90, 100];
const APPLE: [u8; 3] = [46, 160, 67];
const BOMB: [u8; 3] = [207, 34, 46];
const TARGET: [u8; 3] = [31, 111, 235];
const TORSO: [u8; 3] = [230, 120, 20];
const HEADING: [u8; 3] = [40, 40, 40];

/// A frame of `width` × `height` pixels (row-major, 3 bytes each, top row
/// first) of `env`, among `walls`: the floor with a 1 m grid, the walls,
/// the objects not yet eaten, the targets, and the torso with its heading.
/// The view holds the walls, or 8 m around the torso where there are none.
pub fn top_down(env: &dyn Env, walls: &[StaticBox], width: usize, height: usize) -> Vec<u8> {
    let (torso, yaw) = env.torso_pose();
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for w in walls {
        for k in 0..2 {
            lo[k] = lo[k].min(w.center[k] - w.half_extents[k]);
            hi[k] = hi[k].max(w.center[k] + w.half_extents[k]);
        }
    }
    if walls.is_empty() || !(lo[0] < hi[0] && lo[1] < hi[1]) {
        lo = [torso[0] - 8.0, torso[1] - 8.0];
        hi = [torso[0] + 8.0, torso[1] + 8.0];
    }
    let mut frame = Frame::new(width.max(1), height.max(1), lo, hi);
    frame.grid();
    for w in walls {
        let (c, h) = (w.center, w.half_extents);
        frame.rect([c[0] - h[0], c[1] - h[1]], [c[0] + h[0], c[1] + h[1]], WALL);
    }
    for o in env.objects().iter().filter(|o| o.eaten_at.is_none()) {
        frame.disc(o.position, 0.35, if o.apple { APPLE } else { BOMB });
    }
    for t in env.targets() {
        frame.ring(t, 1.0, 0.12, TARGET);
        frame.disc(t, 0.2, TARGET);
    }
    let centre = [torso[0], torso[1]];
    frame.disc(centre, 0.45, TORSO);
    let nose = [
        centre[0] + 0.8 * libm::cos(yaw),
        centre[1] + 0.8 * libm::sin(yaw),
    ];
    frame.segment(centre, nose, 0.08, HEADING);
    frame.pixels
}

/// Pixels over a world rectangle, kept square (the longer side fits).
struct Frame {
    width: usize,
    height: usize,
    /// World (x, y) of the top-left pixel's corner, and metres per pixel.
    origin: [f64; 2],
    scale: f64,
    pixels: Vec<u8>,
}

impl Frame {
    fn new(width: usize, height: usize, lo: [f64; 2], hi: [f64; 2]) -> Frame {
        let margin = 0.05 * (hi[0] - lo[0]).max(hi[1] - lo[1]);
        let (lo, hi) = (
            [lo[0] - margin, lo[1] - margin],
            [hi[0] + margin, hi[1] + margin],
        );
        let scale = ((hi[0] - lo[0]) / width as f64).max((hi[1] - lo[1]) / height as f64);
        let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
        let mut pixels = Vec::with_capacity(width * height * 3);
        for _ in 0..width * height {
            pixels.extend_from_slice(&FLOOR);
        }
        Frame {
            width,
            height,
            origin: [
                centre[0] - scale * width as f64 / 2.0,
                centre[1] + scale * height as f64 / 2.0,
            ],
            scale,
            pixels,
        }
    }

    /// The world point at the centre of pixel (col, row).
    fn world(&self, col: usize, row: usize) -> [f64; 2] {
        [
            self.origin[0] + (col as f64 + 0.5) * self.scale,
            self.origin[1] - (row as f64 + 0.5) * self.scale,
        ]
    }

    /// Colours every pixel whose centre lies in the world box [lo, hi]
    /// and passes `inside`.
    fn fill(
        &mut self,
        lo: [f64; 2],
        hi: [f64; 2],
        colour: [u8; 3],
        inside: impl Fn([f64; 2]) -> bool,
    ) {
        let col = |x: f64| ((x - self.origin[0]) / self.scale).floor();
        let row = |y: f64| ((self.origin[1] - y) / self.scale).floor();
        let clamp = |v: f64, n: usize| v.clamp(0.0, n as f64 - 1.0) as usize;
        let (c0, c1) = (clamp(col(lo[0]), self.width), clamp(col(hi[0]), self.width));
        let (r0, r1) = (
            clamp(row(hi[1]), self.height),
            clamp(row(lo[1]), self.height),
        );
        for r in r0..=r1 {
            for c in c0..=c1 {
                if inside(self.world(c, r)) {
                    let at = 3 * (r * self.width + c);
                    self.pixels[at..at + 3].copy_from_slice(&colour);
                }
            }
        }
    }

    fn rect(&mut self, lo: [f64; 2], hi: [f64; 2], colour: [u8; 3]) {
        self.fill(lo, hi, colour, |p| {
            (lo[0]..=hi[0]).contains(&p[0]) && (lo[1]..=hi[1]).contains(&p[1])
        });
    }

    fn disc(&mut self, c: [f64; 2], r: f64, colour: [u8; 3]) {
        let r = r.max(self.scale);
        self.fill([c[0] - r, c[1] - r], [c[0] + r, c[1] + r], colour, |p| {
            (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) <= r * r
        });
    }

    fn ring(&mut self, c: [f64; 2], r: f64, width: f64, colour: [u8; 3]) {
        let w = width.max(self.scale);
        self.fill(
            [c[0] - r - w, c[1] - r - w],
            [c[0] + r + w, c[1] + r + w],
            colour,
            |p| {
                let d = ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2)).sqrt();
                (d - r).abs() <= w / 2.0
            },
        );
    }

    fn segment(&mut self, a: [f64; 2], b: [f64; 2], width: f64, colour: [u8; 3]) {
        let w = width.max(self.scale);
        let lo = [a[0].min(b[0]) - w, a[1].min(b[1]) - w];
        let hi = [a[0].max(b[0]) + w, a[1].max(b[1]) + w];
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len2 = (dx * dx + dy * dy).max(1e-12);
        self.fill(lo, hi, colour, |p| {
            let t = (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0);
            let (qx, qy) = (a[0] + t * dx - p[0], a[1] + t * dy - p[1]);
            qx * qx + qy * qy <= w * w
        });
    }

    /// Lines every metre.
    fn grid(&mut self) {
        let (x0, y1) = (self.origin[0], self.origin[1]);
        let (x1, y0) = (
            x0 + self.scale * self.width as f64,
            y1 - self.scale * self.height as f64,
        );
        let line = self.scale.max(0.02);
        for x in (x0.ceil() as i64)..=(x1.floor() as i64) {
            let x = x as f64;
            self.rect([x - line / 2.0, y0], [x + line / 2.0, y1], GRID);
        }
        for y in (y0.ceil() as i64)..=(y1.floor() as i64) {
            let y = y as f64;
            self.rect([x0, y - line / 2.0], [x1, y + line / 2.0], GRID);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::{Mode, Scenario};
    use crate::sim::robot::RobotFiles;

    #[test]
    fn a_gather_frame_shows_walls_objects_and_the_torso() {
        let scene = crate::env::scenes::load("gather").unwrap();
        let walls = scene.walls();
        let mut env = Scenario::new(scene, RobotFiles::ant().model().unwrap()).env(Mode::Training);
        env.reset(3);
        let frame = top_down(env.as_ref(), &walls, 160, 120);
        assert_eq!(frame.len(), 160 * 120 * 3);
        let count = |c: [u8; 3]| frame.chunks(3).filter(|p| *p == c).count();
        assert!(count(WALL) > 100, "walls drawn");
        assert!(count(APPLE) > 0 && count(BOMB) > 0, "objects drawn");
        assert!(count(TORSO) > 0, "torso drawn");
        // The torso starts at the origin: the middle of the frame.
        let torso: Vec<(usize, usize)> = (0..160 * 120)
            .filter(|&i| frame[3 * i..3 * i + 3] == TORSO)
            .map(|i| (i % 160, i / 160))
            .collect();
        let n = torso.len() as f64;
        let col = torso.iter().map(|p| p.0 as f64).sum::<f64>() / n;
        let row = torso.iter().map(|p| p.1 as f64).sum::<f64>() / n;
        assert!(
            (col - 80.0).abs() < 3.0 && (row - 60.0).abs() < 3.0,
            "{col}, {row}"
        );
    }
}
