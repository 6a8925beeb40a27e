//! SVG pictures of the focal plane: FPUs with their avoidance zones, targets, paths and
//! free-form marks. Coordinates are the layout's (mm, y up); the picture flips y.

use std::fmt::Write;

use crate::contact::Placed;
use crate::geometry::Point;
use crate::kinematics::{ArmAngles, Arms};
use crate::zones::{Core, Frame, ZoneSet};

/// A picture being drawn.
#[derive(Debug, Clone, Default)]
pub struct Picture {
    body: String,
    min: Option<Point>,
    max: Option<Point>,
    /// Title shown at the top.
    pub title: String,
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

impl Picture {
    /// An empty picture.
    pub fn new(title: &str) -> Picture {
        Picture {
            title: title.into(),
            ..Picture::default()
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

    /// An FPU at `angles`: patrol circle, arms, and every zone (filled with `fill`).
    pub fn fpu(
        &mut self,
        arms: &Arms,
        zones: &ZoneSet,
        angles: ArmAngles,
        fill: &str,
        label: &str,
    ) {
        let c = arms.centre;
        let reach = arms.l1 + arms.l2;
        self.cover(c, reach);
        let _ = write!(
            self.body,
            r##"<circle cx="{:.3}" cy="{:.3}" r="{:.3}" fill="none" stroke="#ccc" stroke-width="0.1"/>"##,
            c.x, -c.y, reach
        );
        let placed = Placed::new(arms, angles);
        for z in &zones.zones {
            let pts: Vec<Point> = match &z.core {
                Core::Point(p) => {
                    let w = placed.to_world(z.frame, *p);
                    let _ = write!(
                        self.body,
                        r##"<circle cx="{:.3}" cy="{:.3}" r="{:.3}" fill="{fill}" fill-opacity="0.35" stroke="#333" stroke-width="0.05"/>"##,
                        w.x, -w.y, z.radius
                    );
                    continue;
                }
                Core::Polygon(v) => v.iter().map(|p| placed.to_world(z.frame, *p)).collect(),
            };
            let opacity = if z.frame == Frame::Alpha { 0.15 } else { 0.35 };
            let path: Vec<String> = pts
                .iter()
                .map(|p| format!("{:.3},{:.3}", p.x, -p.y))
                .collect();
            let _ = write!(
                self.body,
                r##"<polygon points="{}" fill="{fill}" fill-opacity="{opacity}" stroke="{fill}" stroke-width="{:.3}" stroke-linejoin="round"/>"##,
                path.join(" "),
                2.0 * z.radius
            );
        }
        let (e, f) = (arms.elbow(angles), arms.fibre(angles));
        let _ = write!(
            self.body,
            r##"<polyline points="{:.3},{:.3} {:.3},{:.3} {:.3},{:.3}" fill="none" stroke="#000" stroke-width="0.2"/>"##,
            c.x, -c.y, e.x, -e.y, f.x, -f.y
        );
        if !label.is_empty() {
            let _ = write!(
                self.body,
                r##"<text x="{:.3}" y="{:.3}" font-size="2.5" text-anchor="middle" fill="#444">{}</text>"##,
                c.x,
                -c.y + 1.0,
                esc(label)
            );
        }
    }

    /// A marked point (e.g. a target).
    pub fn point(&mut self, p: Point, r: f64, colour: &str) {
        self.cover(p, r);
        let _ = write!(
            self.body,
            r##"<circle cx="{:.3}" cy="{:.3}" r="{r:.3}" fill="{colour}"/>"##,
            p.x, -p.y
        );
    }

    /// A polyline (e.g. a fibre's path).
    pub fn path(&mut self, pts: &[Point], colour: &str, width: f64) {
        for p in pts {
            self.cover(*p, width);
        }
        let s: Vec<String> = pts
            .iter()
            .map(|p| format!("{:.3},{:.3}", p.x, -p.y))
            .collect();
        let _ = write!(
            self.body,
            r##"<polyline points="{}" fill="none" stroke="{colour}" stroke-width="{width:.3}"/>"##,
            s.join(" ")
        );
    }

    /// The SVG document, `px` pixels wide.
    pub fn render(&self, px: u32) -> String {
        let (lo, hi) = match (self.min, self.max) {
            (Some(a), Some(b)) => (a, b),
            _ => (Point::new(-1.0, -1.0), Point::new(1.0, 1.0)),
        };
        let (w, h) = (hi.x - lo.x, hi.y - lo.y);
        let pad = 0.03 * w.max(h) + 4.0;
        let height = (px as f64 * (h + 2.0 * pad) / (w + 2.0 * pad)).round() as u32;
        format!(
            r##"<svg xmlns="http://www.w3.org/2000/svg" width="{px}" height="{height}" viewBox="{:.3} {:.3} {:.3} {:.3}"><rect x="{:.3}" y="{:.3}" width="{:.3}" height="{:.3}" fill="white"/><text x="{:.3}" y="{:.3}" font-size="{:.2}">{}</text>{}</svg>"##,
            lo.x - pad,
            -hi.y - pad,
            w + 2.0 * pad,
            h + 2.0 * pad,
            lo.x - pad,
            -hi.y - pad,
            w + 2.0 * pad,
            h + 2.0 * pad,
            lo.x - pad + 1.0,
            -hi.y - pad + 0.6 * pad,
            0.4 * pad,
            esc(&self.title),
            self.body
        )
    }
}
