//! SVG pictures of the focal plane: FPUs with their avoidance zones, targets, paths and
//! free-form marks, with a legend, a scale bar in mm and a tooltip (`<title>`) on every
//! FPU. Coordinates are the layout's (mm, y up); the picture flips y.
//!
//! Pictures of the whole grid hold thousands of shapes, so the files are kept small for a
//! browser: colours and line styles are CSS classes shared by every shape, coordinates
//! are written to 0.01 mm, and paths drop points that lie within [`PATH_TOLERANCE_MM`]
//! of the line through their neighbours (a fibre track of 200 segments that turns twice
//! keeps a handful of points).

use std::fmt::Write;

use crate::contact::Placed;
use crate::geometry::Point;
use crate::kinematics::{ArmAngles, Arms};
use crate::zones::{Core, Frame, ZoneSet};

/// Points of a path closer than this to the simplified line are dropped (mm): a fifth of
/// the width of a fibre track, invisible at any zoom a browser offers.
pub const PATH_TOLERANCE_MM: f64 = 0.05;

/// How a legend entry is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    /// A filled square (FPU zones).
    Swatch,
    /// A dot (targets).
    Dot,
    /// A line (paths).
    Line,
}

/// A picture being drawn.
#[derive(Debug, Clone, Default)]
pub struct Picture {
    body: String,
    /// FPU labels, drawn over the FPUs and paths so that no arm hides them.
    labels: String,
    /// Points (targets), drawn over the labels.
    marks: String,
    min: Option<Point>,
    max: Option<Point>,
    /// Colours in use; each is CSS class `k{index}`.
    colours: Vec<String>,
    legend: Vec<(Mark, usize, String)>,
    /// Title shown at the top.
    pub title: String,
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A coordinate to 0.01 mm without trailing zeros ("-112.5", "3").
fn n(x: f64) -> String {
    let s = format!("{x:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

/// A point as SVG coordinates (y flipped).
fn xy(p: Point) -> String {
    format!("{},{}", n(p.x), n(-p.y))
}

/// Path data through `pts` in relative moves ("m-102.29,423.27 -4.63,-2.49 …"), `z`
/// closing it if `closed`: shorter than absolute points. The steps are taken between the
/// rounded absolute positions, in hundredths of a mm, so rounding never accumulates.
fn relative(pts: &[Point], closed: bool) -> String {
    let hundredths = |p: &Point| [(p.x * 100.0).round() as i64, (-p.y * 100.0).round() as i64];
    let h = |v: i64| n(v as f64 / 100.0);
    let mut out = String::from("m");
    let mut last = [0, 0];
    for (k, p) in pts.iter().enumerate() {
        let q = hundredths(p);
        if k > 0 {
            out.push(' ');
        }
        let _ = write!(out, "{},{}", h(q[0] - last[0]), h(q[1] - last[1]));
        last = q;
    }
    if closed {
        out.push('z');
    }
    out
}

/// Where an FPU's label goes: beside its centre `c`, across the alpha arm (towards the
/// elbow `e`) on the side away from the fibre `f`, where neither of its own arms lies;
/// the label's white halo keeps it readable over a neighbour's arm.
fn label_place(c: Point, e: Point, f: Point) -> Point {
    let (ux, uy) = (e.x - c.x, e.y - c.y);
    let len = (ux * ux + uy * uy).sqrt();
    if len < 1e-9 {
        return Point::new(c.x, c.y - LABEL_OFFSET_MM);
    }
    let (mut px, mut py) = (-uy / len, ux / len);
    if (f.x - c.x) * px + (f.y - c.y) * py > 0.0 {
        (px, py) = (-px, -py);
    }
    Point::new(c.x + LABEL_OFFSET_MM * px, c.y + LABEL_OFFSET_MM * py)
}

/// How far an FPU's label stands from its centre (mm).
const LABEL_OFFSET_MM: f64 = 3.5;

/// Squared distance from `p` to the segment `a`–`b`.
fn dist2_to_segment(p: Point, a: Point, b: Point) -> f64 {
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p.x - a.x) * dx + (p.y - a.y) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (qx, qy) = (a.x + t * dx - p.x, a.y + t * dy - p.y);
    qx * qx + qy * qy
}

/// The points of `pts` that a line within `tolerance` of every point needs
/// (Ramer–Douglas–Peucker); the first and last point are always kept.
pub fn simplify(pts: &[Point], tolerance: f64) -> Vec<Point> {
    if pts.len() < 3 {
        return pts.to_vec();
    }
    let mut keep = vec![false; pts.len()];
    keep[0] = true;
    keep[pts.len() - 1] = true;
    let mut stack = vec![(0, pts.len() - 1)];
    let tol2 = tolerance * tolerance;
    while let Some((a, b)) = stack.pop() {
        let far = (a + 1..b)
            .map(|k| (k, dist2_to_segment(pts[k], pts[a], pts[b])))
            .max_by(|x, y| x.1.total_cmp(&y.1));
        if let Some((k, _)) = far.filter(|&(_, d)| d > tol2) {
            keep[k] = true;
            stack.push((a, k));
            stack.push((k, b));
        }
    }
    pts.iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(p, _)| *p)
        .collect()
}

/// A length for the scale bar: 1, 2 or 5 × 10ⁿ mm, at most `max`.
fn scale_length(max: f64) -> f64 {
    let e = 10f64.powf(max.max(1e-3).log10().floor());
    [5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * e)
        .find(|&l| l <= max)
        .unwrap_or(e)
}

impl Picture {
    /// An empty picture.
    pub fn new(title: &str) -> Picture {
        Picture {
            title: title.into(),
            ..Picture::default()
        }
    }

    /// The CSS class of `colour` (registered on first use).
    fn class(&mut self, colour: &str) -> usize {
        match self.colours.iter().position(|c| c == colour) {
            Some(k) => k,
            None => {
                self.colours.push(colour.into());
                self.colours.len() - 1
            }
        }
    }

    fn cover(&mut self, p: Point, r: f64) {
        let lo = Point::new(p.x - r, p.y - r);
        let hi = Point::new(p.x + r, p.y + r);
        self.min = Some(
            self.min
                .map_or(lo, |m| Point::new(m.x.min(lo.x), m.y.min(lo.y))),
        );
        self.max = Some(
            self.max
                .map_or(hi, |m| Point::new(m.x.max(hi.x), m.y.max(hi.y))),
        );
    }

    /// A legend entry: what `colour` drawn as `mark` means.
    pub fn legend(&mut self, mark: Mark, colour: &str, meaning: &str) {
        let k = self.class(colour);
        self.legend.push((mark, k, meaning.into()));
    }

    /// An FPU at `angles`: patrol circle, arms, and every zone (filled with `fill`), its
    /// `label` written at the centre and `tip` shown on hover.
    #[allow(clippy::too_many_arguments)]
    pub fn fpu(
        &mut self,
        arms: &Arms,
        zones: &ZoneSet,
        angles: ArmAngles,
        fill: &str,
        label: &str,
        tip: &str,
    ) {
        let k = self.class(fill);
        let c = arms.centre;
        let reach = arms.l1 + arms.l2;
        self.cover(c, reach);
        // Zones of the most common padding share the group's stroke width.
        let pad = zones
            .zones
            .iter()
            .map(|z| 2.0 * z.radius)
            .max_by_key(|w| zones.zones.iter().filter(|z| 2.0 * z.radius == *w).count())
            .unwrap_or(0.0);
        let _ = write!(
            self.body,
            r##"<g class="k{k}" stroke-width="{}"><title>{}</title>"##,
            n(pad),
            esc(tip)
        );
        let _ = write!(
            self.body,
            r##"<circle class="r" cx="{}" cy="{}" r="{}"/>"##,
            n(c.x),
            n(-c.y),
            n(reach)
        );
        let placed = Placed::new(arms, angles);
        for z in &zones.zones {
            let pts: Vec<Point> = match &z.core {
                Core::Point(p) => {
                    let w = placed.to_world(z.frame, *p);
                    let _ = write!(
                        self.body,
                        r##"<circle class="zp" cx="{}" cy="{}" r="{}"/>"##,
                        n(w.x),
                        n(-w.y),
                        n(z.radius)
                    );
                    continue;
                }
                Core::Polygon(v) => v.iter().map(|p| placed.to_world(z.frame, *p)).collect(),
            };
            let class = if z.frame == Frame::Alpha { "za" } else { "zb" };
            let width = if 2.0 * z.radius == pad {
                String::new()
            } else {
                format!(r#" stroke-width="{}""#, n(2.0 * z.radius))
            };
            let _ = write!(
                self.body,
                r##"<path class="{class}" d="{}"{width}/>"##,
                relative(&pts, true),
            );
        }
        let (e, f) = (arms.elbow(angles), arms.fibre(angles));
        let _ = write!(
            self.body,
            r##"<polyline class="a" points="{} {} {}"/>"##,
            xy(c),
            xy(e),
            xy(f)
        );
        self.body.push_str("</g>");
        if !label.is_empty() {
            let at = label_place(c, e, f);
            let _ = write!(
                self.labels,
                r##"<text class="l" x="{}" y="{}">{}</text>"##,
                n(at.x),
                n(-at.y + 0.9),
                esc(label)
            );
        }
    }

    /// A marked point (e.g. a target), `tip` shown on hover (none if empty). Points are
    /// drawn over the FPUs' labels, which are small enough to leave room.
    pub fn point(&mut self, p: Point, r: f64, colour: &str, tip: &str) {
        let k = self.class(colour);
        self.cover(p, r);
        let _ = write!(
            self.marks,
            r##"<circle class="f{k}" cx="{}" cy="{}" r="{}""##,
            n(p.x),
            n(-p.y),
            n(r)
        );
        if tip.is_empty() {
            self.marks.push_str("/>");
        } else {
            let _ = write!(self.marks, "><title>{}</title></circle>", esc(tip));
        }
    }

    /// Ends the `tag` element just opened: with its hover text, or empty.
    fn close(&mut self, tag: &str, tip: &str) {
        if tip.is_empty() {
            self.body.push_str("/>");
        } else {
            let _ = write!(self.body, "><title>{}</title></{tag}>", esc(tip));
        }
    }

    /// A polyline (e.g. a fibre's path), simplified to within [`PATH_TOLERANCE_MM`],
    /// `tip` shown on hover (none if empty).
    pub fn path(&mut self, pts: &[Point], colour: &str, width: f64, tip: &str) {
        let k = self.class(colour);
        for p in pts {
            self.cover(*p, width);
        }
        let _ = write!(
            self.body,
            r##"<path class="s{k}" d="{}" stroke-width="{}""##,
            relative(&simplify(pts, PATH_TOLERANCE_MM), false),
            n(width)
        );
        self.close("path", tip);
    }

    /// The SVG document, `px` pixels wide: the title on top, the picture, then a band with
    /// the scale bar and the legend.
    pub fn render(&self, px: u32) -> String {
        let (lo, hi) = match (self.min, self.max) {
            (Some(a), Some(b)) => (a, b),
            _ => (Point::new(-1.0, -1.0), Point::new(1.0, 1.0)),
        };
        let (w, h) = (hi.x - lo.x, hi.y - lo.y);
        let pad = 0.03 * w.max(h) + 4.0;
        let width = w + 2.0 * pad;
        // Text sizes in mm of the picture: the title as large as fits on one line.
        let text = 0.3 * pad;
        let title_size = (0.4 * pad)
            .min((width - 0.6 * pad) / (0.56 * self.title.chars().count().max(1) as f64));
        let line = 1.5 * text;
        let rows = self.legend.len().div_ceil(2) as f64;
        let band = line * (rows + 1.0) + 0.5 * pad;
        let (x0, y0) = (lo.x - pad, -hi.y - pad);
        let height = h + 2.0 * pad + band;
        let px_height = (px as f64 * height / width).round() as u32;
        let mut style = String::from(
            ".r{fill:none;stroke:#ccc;stroke-width:0.1}.za{fill-opacity:0.15;stroke-linejoin:round}.zb{fill-opacity:0.35;stroke-linejoin:round}.zp{fill-opacity:0.35;stroke:#333;stroke-width:0.05}.a{fill:none;stroke:#000;stroke-width:0.2}.l{font-size:2.5px;font-family:sans-serif;text-anchor:middle;fill:#222;paint-order:stroke;stroke:#fff;stroke-width:0.6px;stroke-linejoin:round}path[class^=s],polyline[class^=s]{fill:none}g:hover .r{stroke:#000;stroke-width:0.5}",
        );
        for (k, c) in self.colours.iter().enumerate() {
            let _ = write!(
                style,
                ".k{k} .za,.k{k} .zb,.k{k} .zp{{fill:{c};stroke:{c}}}.k{k} .zp{{stroke:#333}}.f{k}{{fill:{c}}}.s{k}{{stroke:{c}}}"
            );
        }
        let mut out = String::new();
        let _ = write!(
            out,
            r##"<svg xmlns="http://www.w3.org/2000/svg" width="{px}" height="{px_height}" viewBox="{x0:.2} {y0:.2} {width:.2} {height:.2}"><style>{style}</style><rect x="{x0:.2}" y="{y0:.2}" width="{width:.2}" height="{height:.2}" fill="white"/><text x="{:.2}" y="{:.2}" font-size="{title_size:.2}" font-family="sans-serif">{}</text>"##,
            x0 + 0.3 * pad,
            y0 + 0.6 * pad,
            esc(&self.title)
        );
        out.push_str(&self.body);
        out.push_str(&self.labels);
        out.push_str(&self.marks);
        // The band: scale bar on the first line, the legend in two columns below it.
        let by = -lo.y + pad + line;
        let bar = scale_length(0.25 * w.max(1.0));
        let bx = lo.x;
        let _ = write!(
            out,
            r##"<g font-family="sans-serif" font-size="{text:.2}"><path d="M{bx:.2} {:.2}v{:.2}h{bar:.2}v{:.2}" fill="none" stroke="#000" stroke-width="{:.2}"/><text x="{:.2}" y="{by:.2}">{} mm</text>"##,
            by - 0.6 * text,
            0.6 * text,
            -0.6 * text,
            0.08 * text,
            bx + bar + 0.5 * text,
            bar
        );
        let col = 0.5 * width;
        for (n, (mark, k, meaning)) in self.legend.iter().enumerate() {
            let x = x0 + pad + (n % 2) as f64 * col;
            let y = by + line * (1.0 + (n / 2) as f64);
            let s = 0.8 * text;
            let _ = match mark {
                Mark::Swatch => write!(
                    out,
                    r##"<g class="k{k}"><polygon class="zb" points="{:.2},{:.2} {:.2},{:.2} {:.2},{:.2} {:.2},{:.2}" stroke-width="{:.2}"/></g>"##,
                    x,
                    y - s,
                    x + s,
                    y - s,
                    x + s,
                    y,
                    x,
                    y,
                    0.1 * s
                ),
                Mark::Dot => write!(
                    out,
                    r##"<circle class="f{k}" cx="{:.2}" cy="{:.2}" r="{:.2}"/>"##,
                    x + 0.5 * s,
                    y - 0.5 * s,
                    0.3 * s
                ),
                Mark::Line => write!(
                    out,
                    r##"<polyline class="s{k}" points="{x:.2},{:.2} {:.2},{:.2}" stroke-width="{:.2}"/>"##,
                    y - 0.5 * s,
                    x + s,
                    y - 0.5 * s,
                    0.2 * s
                ),
            };
            let _ = write!(
                out,
                r##"<text x="{:.2}" y="{y:.2}">{}</text>"##,
                x + 1.5 * s,
                esc(meaning)
            );
        }
        out.push_str("</g></svg>");
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simplify_drops_collinear_and_near_points_only() {
        let line: Vec<Point> = (0..100).map(|k| Point::new(k as f64, 0.001)).collect();
        assert_eq!(simplify(&line, 0.02).len(), 2);
        assert_eq!(simplify(&line[..2], 0.02).len(), 2);
        let mut bent = line.clone();
        bent.extend((1..50).map(|k| Point::new(99.0, k as f64)));
        let s = simplify(&bent, 0.02);
        assert_eq!(s.len(), 3, "{s:?}");
        assert_eq!(s[1], Point::new(99.0, 0.001));
        for p in &bent {
            let d = s
                .windows(2)
                .map(|w| dist2_to_segment(*p, w[0], w[1]))
                .fold(f64::INFINITY, f64::min);
            assert!(d.sqrt() <= 0.02);
        }
    }

    #[test]
    fn relative_paths_land_on_the_rounded_points() {
        let pts = [
            Point::new(1.004, 2.0),
            Point::new(1.013, 2.0),
            Point::new(1.022, -1.0),
        ];
        assert_eq!(relative(&pts, true), "m1,-2 0.01,0 0.01,3z");
    }

    #[test]
    fn coordinates_are_short() {
        assert_eq!(n(-112.5), "-112.5");
        assert_eq!(n(3.0), "3");
        assert_eq!(n(-0.001), "0");
        assert_eq!(n(0.126), "0.13");
    }

    #[test]
    fn scale_bars_are_round_lengths() {
        assert_eq!(scale_length(230.0), 200.0);
        assert_eq!(scale_length(60.0), 50.0);
        assert_eq!(scale_length(9.0), 5.0);
    }

    #[test]
    fn a_picture_has_a_legend_a_scale_bar_and_tooltips() {
        let mut pic = Picture::new("test");
        let layout = crate::grid::moons_like().central(2);
        let zones = ZoneSet::from_params(&layout.params).unwrap();
        let arms = Arms::of_layout(&layout);
        pic.fpu(
            &arms[0],
            &zones,
            ArmAngles {
                alpha: 0.0,
                beta: 0.0,
            },
            "#2a8a2a",
            "7",
            "FPU 7 <a>",
        );
        pic.legend(Mark::Swatch, "#2a8a2a", "on target");
        pic.point(Point::new(1.0, 2.0), 0.5, "#000", "target of FPU 7");
        pic.path(
            &[Point::new(0.0, 0.0), Point::new(1.0, 1.0)],
            "#000",
            0.2,
            "",
        );
        let svg = pic.render(500);
        assert!(svg.contains("<title>FPU 7 &lt;a&gt;</title>"), "{svg}");
        assert!(svg.contains(" mm</text>"), "{svg}");
        assert!(
            svg.contains("><title>target of FPU 7</title></circle>"),
            "{svg}"
        );
        assert!(
            svg.contains(r#"d="m0,0 1,-1" stroke-width="0.2"/>"#),
            "{svg}"
        );
        assert!(svg.contains("on target</text>"), "{svg}");
        let body = svg.split("</style>").nth(1).unwrap();
        assert!(
            !body.contains("#2a8a2a"),
            "colours live in the style sheet only"
        );
    }
}
