//! Line charts as hand-written SVG (no C, no fonts to load): panels with
//! ticks and gridlines on both axes, lines, points with error bars, and
//! shaded bands. The learning curve and `shes compare` draw with these.

use std::fmt::Write as _;

/// What a panel draws.
pub enum Mark {
    /// A polyline through the points.
    Line(Vec<(f64, f64)>),
    /// Points with a vertical bar of ± the third value.
    Points(Vec<(f64, f64, f64)>),
    /// A shaded band between a lower and an upper value: (x, low, high).
    Band(Vec<(f64, f64, f64)>),
}

pub struct Series {
    pub name: String,
    pub colour: &'static str,
    pub mark: Mark,
}

impl Series {
    pub fn line(name: &str, colour: &'static str, points: Vec<(f64, f64)>) -> Series {
        Series {
            name: name.into(),
            colour,
            mark: Mark::Line(points),
        }
    }

    fn is_empty(&self) -> bool {
        match &self.mark {
            Mark::Line(p) => p.is_empty(),
            Mark::Points(p) | Mark::Band(p) => p.is_empty(),
        }
    }

    /// Every (x, y) the axes must hold.
    fn extent(&self) -> Vec<(f64, f64)> {
        match &self.mark {
            Mark::Line(p) => p.clone(),
            Mark::Points(p) => p
                .iter()
                .flat_map(|&(x, y, e)| [(x, y - e), (x, y + e)])
                .collect(),
            Mark::Band(p) => p
                .iter()
                .flat_map(|&(x, lo, hi)| [(x, lo), (x, hi)])
                .collect(),
        }
    }
}

/// A palette that stays apart on white.
pub const COLOURS: [&str; 8] = [
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf",
];

/// About `n` round tick values (1, 2, 5 × 10^k steps) covering [lo, hi].
pub fn ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return vec![lo];
    }
    let raw = (hi - lo) / n.max(1) as f64;
    let magnitude = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * magnitude)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * magnitude);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// A tick label: as few decimals as the tick step needs.
fn label(v: f64, step: f64) -> String {
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10().floor()) as usize
    };
    let s = format!("{v:.decimals$}");
    if s == "-0" { "0".into() } else { s }
}

/// A panel's place on the page.
pub struct Frame {
    pub x: f64,
    pub y: f64,
    pub width: f64,
    pub height: f64,
}

/// Draws one panel: title, axes with ticks and gridlines, the series and a
/// legend. The x axis starts at 0.
pub fn panel(svg: &mut String, frame: &Frame, title: &str, x_label: &str, series: &[Series]) {
    let left = frame.x + 48.0;
    let right = frame.x + frame.width - 8.0;
    let top = frame.y + 22.0;
    let bottom = frame.y + frame.height - 30.0;
    let _ = writeln!(
        svg,
        r#"<text x="{}" y="{}" text-anchor="middle" font-size="12">{}</text>"#,
        (left + right) / 2.0,
        frame.y + 14.0,
        escape(title)
    );
    let all: Vec<(f64, f64)> = series
        .iter()
        .flat_map(Series::extent)
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    let _ = writeln!(
        svg,
        r##"<rect x="{left}" y="{top}" width="{}" height="{}" fill="none" stroke="#999"/>"##,
        right - left,
        bottom - top
    );
    if all.is_empty() {
        let _ = writeln!(
            svg,
            r##"<text x="{}" y="{}" text-anchor="middle" fill="#999">no data</text>"##,
            (left + right) / 2.0,
            (top + bottom) / 2.0
        );
        return;
    }
    let a = Axes::fitting(&all, [left, right, top, bottom]);
    a.grid(svg, x_label);
    let mut legend = 0;
    for s in series.iter().filter(|s| !s.is_empty()) {
        a.mark(svg, s);
        if s.name.is_empty() {
            continue;
        }
        a.legend_entry(svg, s, legend);
        legend += 1;
    }
}

/// A panel's plotting area and the data range it shows: x from 0.
struct Axes {
    left: f64,
    right: f64,
    top: f64,
    bottom: f64,
    x_hi: f64,
    y_lo: f64,
    y_hi: f64,
}

impl Axes {
    /// Axes for the points `all` (finite, not empty) in the area
    /// [left, right, top, bottom]: y padded by 5%.
    fn fitting(all: &[(f64, f64)], [left, right, top, bottom]: [f64; 4]) -> Axes {
        let x_hi = all.iter().map(|p| p.0).fold(f64::MIN, f64::max);
        let x_hi = if x_hi > 0.0 { x_hi } else { 1.0 };
        let (mut y_lo, mut y_hi) = all
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
        if y_hi - y_lo < 1e-9 {
            y_hi += 0.5;
            y_lo -= 0.5;
        }
        let pad = 0.05 * (y_hi - y_lo);
        Axes {
            left,
            right,
            top,
            bottom,
            x_hi,
            y_lo: y_lo - pad,
            y_hi: y_hi + pad,
        }
    }

    fn sx(&self, x: f64) -> f64 {
        self.left + x / self.x_hi * (self.right - self.left)
    }

    fn sy(&self, y: f64) -> f64 {
        self.bottom - (y - self.y_lo) / (self.y_hi - self.y_lo) * (self.bottom - self.top)
    }

    /// Gridlines with their tick labels, and the x axis's label.
    fn grid(&self, svg: &mut String, x_label: &str) {
        let (left, right, top, bottom) = (self.left, self.right, self.top, self.bottom);
        let (x_hi, y_lo, y_hi) = (self.x_hi, self.y_lo, self.y_hi);
        let (sx, sy) = (|x| self.sx(x), |y| self.sy(y));
        let xt = ticks(0.0, x_hi, 5);
        let x_step = xt.get(1).map_or(1.0, |b| b - xt[0]);
        for &t in &xt {
            let x = sx(t);
            let _ = writeln!(
                svg,
                r##"<line x1="{x:.1}" y1="{top}" x2="{x:.1}" y2="{bottom}" stroke="#e5e5e5"/><text x="{x:.1}" y="{}" text-anchor="middle" fill="#444">{}</text>"##,
                bottom + 12.0,
                label(t, x_step)
            );
        }
        let yt = ticks(y_lo, y_hi, 5);
        let y_step = yt.get(1).map_or(1.0, |b| b - yt[0]);
        for &t in &yt {
            let y = sy(t);
            let _ = writeln!(
                svg,
                r##"<line x1="{left}" y1="{y:.1}" x2="{right}" y2="{y:.1}" stroke="#e5e5e5"/><text x="{}" y="{:.1}" text-anchor="end" fill="#444">{}</text>"##,
                left - 3.0,
                y + 3.5,
                label(t, y_step)
            );
        }
        let _ = writeln!(
            svg,
            r##"<text x="{}" y="{}" text-anchor="middle" fill="#444">{}</text>"##,
            (left + right) / 2.0,
            bottom + 25.0,
            escape(x_label)
        );
    }

    /// One series' marks: a line (a dot if it has one point), points with
    /// error bars, or a band.
    fn mark(&self, svg: &mut String, s: &Series) {
        let (sx, sy) = (|x| self.sx(x), |y| self.sy(y));
        match &s.mark {
            Mark::Line(points) => {
                let pts: Vec<String> = points
                    .iter()
                    .map(|&(x, y)| format!("{:.1},{:.1}", sx(x), sy(y)))
                    .collect();
                if pts.len() == 1 {
                    let _ = writeln!(
                        svg,
                        r#"<circle cx="{:.1}" cy="{:.1}" r="2.5" fill="{}"/>"#,
                        sx(points[0].0),
                        sy(points[0].1),
                        s.colour
                    );
                } else {
                    let _ = writeln!(
                        svg,
                        r#"<polyline points="{}" fill="none" stroke="{}" stroke-width="1.5"/>"#,
                        pts.join(" "),
                        s.colour
                    );
                }
            }
            Mark::Points(points) => {
                for &(x, y, e) in points {
                    let (px, py) = (sx(x), sy(y));
                    let _ = writeln!(
                        svg,
                        r#"<line x1="{px:.1}" y1="{:.1}" x2="{px:.1}" y2="{:.1}" stroke="{c}"/><circle cx="{px:.1}" cy="{py:.1}" r="2.5" fill="{c}"/>"#,
                        sy(y - e),
                        sy(y + e),
                        c = s.colour
                    );
                }
            }
            Mark::Band(points) => {
                let upper = points.iter().map(|&(x, _, hi)| (x, hi));
                let lower = points.iter().rev().map(|&(x, lo, _)| (x, lo));
                let pts: Vec<String> = upper
                    .chain(lower)
                    .map(|(x, y)| format!("{:.1},{:.1}", sx(x), sy(y)))
                    .collect();
                let _ = writeln!(
                    svg,
                    r#"<polygon points="{}" fill="{}" fill-opacity="0.2" stroke="none"/>"#,
                    pts.join(" "),
                    s.colour
                );
            }
        }
    }

    /// The `n`-th entry of the legend: the series' colour and name.
    fn legend_entry(&self, svg: &mut String, s: &Series, n: usize) {
        let (left, top) = (self.left, self.top);
        let ly = top + 11.0 + 12.0 * n as f64;
        let _ = writeln!(
            svg,
            r#"<line x1="{}" y1="{ly}" x2="{}" y2="{ly}" stroke="{}" stroke-width="2"/><text x="{}" y="{}">{}</text>"#,
            left + 5.0,
            left + 19.0,
            s.colour,
            left + 23.0,
            ly + 3.5,
            escape(&s.name)
        );
    }
}

/// An SVG page of `width` × `height` with a white background and a title.
pub fn page(width: f64, height: f64, title: &str) -> String {
    let mut svg = String::new();
    let _ = writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-family="sans-serif" font-size="10">"#
    );
    let _ = writeln!(svg, r##"<rect width="100%" height="100%" fill="white"/>"##);
    let _ = writeln!(
        svg,
        r#"<text x="10" y="16" font-size="13">{}</text>"#,
        escape(title)
    );
    svg
}

/// Text made safe inside SVG.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        assert_eq!(ticks(0.0, 10.0, 5), vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        assert_eq!(
            ticks(0.0, 0.93, 5),
            vec![0.0, 0.2, 0.4, 0.6000000000000001, 0.8]
        );
        let t = ticks(-3.7, 41.0, 5);
        assert_eq!((t[0], *t.last().unwrap()), (0.0, 40.0));
        assert_eq!(ticks(2.0, 2.0, 5), vec![2.0]);
        assert_eq!(label(0.6000000000000001, 0.2), "0.6");
        assert_eq!(label(-0.0, 1.0), "0");
    }

    #[test]
    fn a_panel_has_gridlines_and_error_bars() {
        let mut svg = String::new();
        let frame = Frame {
            x: 0.0,
            y: 0.0,
            width: 300.0,
            height: 200.0,
        };
        let series = [
            Series::line(
                "fitness",
                COLOURS[0],
                vec![(0.0, 1.0), (1.0, 2.0), (2.0, 4.0)],
            ),
            Series {
                name: "eval".into(),
                colour: COLOURS[1],
                mark: Mark::Points(vec![(1.0, 2.0, 0.5)]),
            },
        ];
        panel(&mut svg, &frame, "t", "M env steps", &series);
        assert!(svg.matches("stroke=\"#e5e5e5\"").count() >= 6, "{svg}");
        assert!(svg.contains("<polyline") && svg.contains("<circle"));
        let mut empty = String::new();
        panel(
            &mut empty,
            &frame,
            "t",
            "x",
            &[Series::line("a", COLOURS[0], vec![])],
        );
        assert!(empty.contains("no data"));
    }
}
