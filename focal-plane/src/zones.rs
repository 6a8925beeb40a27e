//! Avoidance zones of one FPU (seed §2.1, Figure 4), built from the PAF parameters.
//!
//! Beta-arm zones live in the *beta frame*: origin at the fibre, +x pointing along the
//! beta arm towards the elbow (so the elbow is at x = L2). The alpha arm lives in the
//! *alpha frame*: origin at the FPU centre, +x towards the elbow. Every zone is a circle
//! or a convex polygon, padded by the layout's `SAFETY` (an exact Minkowski sum with a
//! disc, not a scaled polygon).
//!
//! Two FPUs collide when *like* zones overlap (seed §2.1: same kind and height). Zone (i)
//! of the seed is "the fibre holder and metrology target area" (optionally with the fibre
//! snag zone): by default ([`HeadReading::Union`]) the fibre holder, both metrology pieces
//! and the snag zone are one zone at one level, so a fibre holder meets a neighbour's
//! metrology area — a missed contact breaks hardware, an extra conflict costs one target.
//! The beta arm and the datum actuator (zones ii, iii) meet only their like. The older,
//! finer reading ([`HeadReading::Pieces`]: every piece at its own level) is kept for
//! comparison only. The real data back the like-zone reading: on the nine real fields the
//! targets' own parities leave about 0.5 % of FPUs overlapping under it, against ~14 % when
//! the beta arm also meets the metrology zones (see the conflict tests and the issue notes).
//!
//! Layout files of two generations name the zones differently; the mapping is our reading
//! of their keyword comments (the MOONS Shared Library design document they cite is not
//! public):
//!
//! | zone | 2016 grid (`TB3` present) | 2015 test cases (`W4` present) | level (pieces reading) |
//! | --- | --- | --- | --- |
//! | fibre holder | circle ⌀ `MINDIST` at the fibre | same | `HEAD` (`FIBRE`) |
//! | metrology rectangle | `B1` × `WIDTH2` from the fibre | from `−B2` (overhang) to `B1`, `W4` wide | `HEAD` (`METROLOGY`) |
//! | metrology triangle | `TB2` long on a `TW1` base after the rectangle | `TB2` long on the rectangle's base | `HEAD` (`METROLOGY_TIP`) |
//! | fibre snag | – | triangle `B3` long on a `W3` base after the metrology triangle | `HEAD` (`SNAG`) |
//! | beta arm | triangle `TB3` long on a `TW2` base at the elbow | rectangle from `B1` to `L2 − B4` (`B4` is the safe part at the elbow), `WIDTH2` wide | `BETA_ARM` |
//! | datum actuator | rectangle `DL` × `DW` ending at the elbow | rectangle `D1` × `DW` protruding `D2` beyond the elbow | `DATUM` |
//! | alpha arm | rectangle centre → elbow, `WIDTH1` wide | same | `ALPHA` |

use parry2d_f64::math::{Pose, Vector};
use parry2d_f64::shape::{Ball, ConvexPolygon, RoundShape, Shape};

use crate::geometry::Point;
use crate::layout::PositionerParams;

/// Most capsules covering one zone.
pub const MAX_CAPSULES: usize = 8;

/// Most slabs a polygon is cut into for its capsules.
const MAX_SLABS: usize = 6;

/// A set of heights, as bits; zones meet when their sets intersect.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Levels(pub u8);

impl Levels {
    /// Zone (i), the fibre holder and metrology target area (and fibre snag) as one.
    pub const HEAD: Levels = Levels(1);
    /// The fibre holder.
    pub const FIBRE: Levels = Levels(1);
    /// The metrology rectangle.
    pub const METROLOGY: Levels = Levels(2);
    /// The metrology triangle.
    pub const METROLOGY_TIP: Levels = Levels(4);
    /// The fibre snag zone.
    pub const SNAG: Levels = Levels(8);
    /// The beta arm.
    pub const BETA_ARM: Levels = Levels(16);
    /// The datum actuator.
    pub const DATUM: Levels = Levels(32);
    /// The alpha arm.
    pub const ALPHA: Levels = Levels(64);

    /// Union.
    pub const fn with(self, o: Levels) -> Levels {
        Levels(self.0 | o.0)
    }

    /// Whether two zones at these levels can touch.
    pub const fn meets(self, o: Levels) -> bool {
        self.0 & o.0 != 0
    }
}

/// What a zone is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ZoneKind {
    /// Fibre holder.
    Fibre,
    /// Metrology targets.
    Metrology,
    /// Fibre snag zone (2015 parameters).
    FibreSnag,
    /// The beta arm.
    BetaArm,
    /// The beta datum actuator.
    Datum,
    /// The alpha arm.
    AlphaArm,
    /// Zone (i) as one convex zone: fibre holder ∪ metrology area (∪ fibre snag).
    Head,
}

/// Which arm a zone moves with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Frame {
    /// Beta frame (origin at the fibre, +x to the elbow).
    Beta,
    /// Alpha frame (origin at the centre, +x to the elbow).
    Alpha,
}

/// The core shape of a zone before padding.
#[derive(Debug, Clone, PartialEq)]
pub enum Core {
    /// A point (padded into a circle).
    Point(Point),
    /// A convex polygon, counter-clockwise.
    Polygon(Vec<Point>),
}

/// One avoidance zone.
#[derive(Debug, Clone)]
pub struct Zone {
    /// What it is.
    pub kind: ZoneKind,
    /// Which arm carries it.
    pub frame: Frame,
    /// Heights it occupies.
    pub levels: Levels,
    /// Unpadded core.
    pub core: Core,
    /// Padding radius (mm): a circle's radius, or the polygon's rounding.
    pub radius: f64,
    /// Capsules whose union contains the zone, for the fast clearance: segment ends in the
    /// zone's frame and radius.
    pub capsules: Vec<(Point, Point, f64)>,
    /// How far the capsules can stick out of the zone (mm): the fast clearance
    /// underestimates the exact one by at most the sum of two zones' slack.
    pub slack: f64,
    /// A circle containing all capsules (centre in the zone's frame, radius), for early
    /// rejection.
    pub bound: (Point, f64),
    /// One capsule containing all capsules: a bound between the circle and the capsules.
    pub outer: (Point, Point, f64),
    shape: ZoneShape,
}

#[derive(Debug, Clone)]
enum ZoneShape {
    Ball(Ball),
    Round(RoundShape<ConvexPolygon>),
}

impl Zone {
    fn new(kind: ZoneKind, frame: Frame, levels: Levels, core: Core, radius: f64) -> Zone {
        let shape = match &core {
            Core::Point(_) => ZoneShape::Ball(Ball::new(radius)),
            Core::Polygon(v) => {
                let pts: Vec<Vector> = v.iter().map(|p| Vector::new(p.x, p.y)).collect();
                let poly = ConvexPolygon::from_convex_hull(&pts)
                    .expect("zone polygons are non-degenerate");
                ZoneShape::Round(RoundShape {
                    inner_shape: poly,
                    border_radius: radius,
                })
            }
        };
        let (capsules, slack) = bounding_capsules(&core, radius);
        let bound = bounding_circle(&capsules);
        let outer = outer_capsule(&capsules);
        Zone {
            kind,
            frame,
            levels,
            core,
            radius,
            capsules,
            slack,
            bound,
            outer,
            shape,
        }
    }

    /// The parry shape, in the zone's frame, offset by [`Zone::shape_offset`].
    pub fn shape(&self) -> &dyn Shape {
        match &self.shape {
            ZoneShape::Ball(b) => b,
            ZoneShape::Round(r) => r,
        }
    }

    /// Where the parry shape's origin sits in the zone's frame (balls are centred).
    pub fn shape_offset(&self) -> Point {
        match self.core {
            Core::Point(p) => p,
            Core::Polygon(_) => Point::default(),
        }
    }

    /// The core's points in the zone's frame: the centre, or the polygon's vertices.
    pub fn core_points(&self) -> &[Point] {
        match &self.core {
            Core::Point(p) => std::slice::from_ref(p),
            Core::Polygon(v) => v,
        }
    }

    /// Largest distance of any point of the zone from its frame's origin (mm).
    pub fn extent_from_origin(&self) -> f64 {
        match &self.core {
            Core::Point(p) => p.norm() + self.radius,
            Core::Polygon(v) => v.iter().map(|p| p.norm()).fold(0.0, f64::max) + self.radius,
        }
    }
}

/// The complete zone set of an FPU type, plus the numbers the motion bounds need.
#[derive(Debug, Clone)]
pub struct ZoneSet {
    /// The zones, piece by piece (as drawn and as the layout names them).
    pub zones: Vec<Zone>,
    /// The zones as the contact tests see them: the same, except that the pieces of zone
    /// (i) are one convex zone where their union is convex (it is for both layout
    /// generations), which makes every test cheaper without changing its answer by more
    /// than [`HEAD_MERGE_TOLERANCE`].
    pub checks: Vec<Zone>,
    /// Beta arm length (mm): the elbow in the beta frame is at (l2, 0).
    pub l2: f64,
    /// Alpha arm length (mm).
    pub l1: f64,
    /// Largest distance of a beta-frame zone point from the elbow (mm).
    pub beta_extent_from_elbow: f64,
    /// Largest distance of any zone point from the FPU centre, over all angles (mm).
    pub extent_from_centre: f64,
    /// Per frame (alpha, beta) a circle around all its zones, and whether any zone of
    /// frame `i` can meet one of frame `j`: the cheapest lower bound of a separation.
    pub frame_bounds: [(Point, f64); 2],
    /// `frames_meet[i][j]`, frames indexed alpha 0, beta 1.
    pub frames_meet: [[bool; 2]; 2],
}

fn rect(x0: f64, x1: f64, width: f64) -> Core {
    let h = width / 2.0;
    Core::Polygon(vec![
        Point::new(x0, -h),
        Point::new(x1, -h),
        Point::new(x1, h),
        Point::new(x0, h),
    ])
}

/// A triangle with its base (of `width`) at `x0` and its apex at `x1`.
fn triangle(x0: f64, x1: f64, width: f64) -> Core {
    let h = width / 2.0;
    let mut v = vec![Point::new(x0, -h), Point::new(x1, 0.0), Point::new(x0, h)];
    if x1 < x0 {
        v.reverse();
    }
    Core::Polygon(v)
}

/// How zone (i) is read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HeadReading {
    /// One zone: fibre holder ∪ metrology area (∪ fibre snag), the seed's zone (i).
    #[default]
    Union,
    /// Every piece at its own level: a fibre holder never meets a metrology area. Not
    /// safe for planning; kept to compare the readings on real data.
    Pieces,
}

/// Why zones could not be built.
#[derive(Debug, Clone, PartialEq)]
pub struct ZoneError {
    /// The missing or bad keyword (`INS.POS.<name>`).
    pub keyword: String,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for ZoneError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "INS.POS.{}: {}", self.keyword, self.message)
    }
}

impl std::error::Error for ZoneError {}

impl ZoneSet {
    /// Builds the zones from layout parameters (either generation, see the module docs),
    /// zone (i) as one zone.
    pub fn from_params(p: &PositionerParams) -> Result<ZoneSet, ZoneError> {
        ZoneSet::read_as(p, HeadReading::Union)
    }

    /// Builds the zones with zone (i) read as `head`.
    pub fn read_as(p: &PositionerParams, head: HeadReading) -> Result<ZoneSet, ZoneError> {
        let level = |piece: Levels| match head {
            HeadReading::Union => Levels::HEAD,
            HeadReading::Pieces => piece,
        };
        let get = |k: &str| -> Result<f64, ZoneError> {
            let v = *p.all.get(k).ok_or_else(|| ZoneError {
                keyword: k.to_string(),
                message: "missing (needed for the avoidance zones)".into(),
            })?;
            if v < 0.0 {
                return Err(ZoneError {
                    keyword: k.to_string(),
                    message: format!("negative size {v}"),
                });
            }
            Ok(v)
        };
        let pad = p.safety;
        let l2 = p.length2;
        let beta = |kind, levels, core| Zone::new(kind, Frame::Beta, levels, core, pad);
        let mut zones = vec![Zone::new(
            ZoneKind::Fibre,
            Frame::Beta,
            level(Levels::FIBRE),
            Core::Point(Point::default()),
            p.min_dist / 2.0 + pad,
        )];
        use ZoneKind::{BetaArm, Datum, FibreSnag, Metrology};
        if p.all.contains_key("TB3") {
            let (b1, tb2, tw1) = (get("B1")?, get("TB2")?, get("TW1")?);
            let (tb3, tw2, dl, dw) = (get("TB3")?, get("TW2")?, get("DL")?, get("DW")?);
            zones.push(beta(
                Metrology,
                level(Levels::METROLOGY),
                rect(0.0, b1, p.width2),
            ));
            zones.push(beta(
                Metrology,
                level(Levels::METROLOGY_TIP),
                triangle(b1, b1 + tb2, tw1),
            ));
            zones.push(beta(BetaArm, Levels::BETA_ARM, triangle(l2, l2 - tb3, tw2)));
            zones.push(beta(Datum, Levels::DATUM, rect(l2 - dl, l2, dw)));
        } else {
            let (b1, b2, b3, b4) = (get("B1")?, get("B2")?, get("B3")?, get("B4")?);
            let (tb2, w3, w4) = (get("TB2")?, get("W3")?, get("W4")?);
            let (d1, d2, dw) = (get("D1")?, get("D2")?, get("DW")?);
            zones.push(beta(Metrology, level(Levels::METROLOGY), rect(-b2, b1, w4)));
            zones.push(beta(
                Metrology,
                level(Levels::METROLOGY_TIP),
                triangle(b1, b1 + tb2, w4),
            ));
            if b3 > 0.0 && w3 > 0.0 {
                let x = b1 + tb2;
                zones.push(beta(
                    FibreSnag,
                    level(Levels::SNAG),
                    triangle(x, x + b3, w3),
                ));
            }
            if l2 - b4 > b1 {
                zones.push(beta(BetaArm, Levels::BETA_ARM, rect(b1, l2 - b4, p.width2)));
            }
            zones.push(beta(Datum, Levels::DATUM, rect(l2 + d2 - d1, l2 + d2, dw)));
        }
        zones.push(Zone::new(
            ZoneKind::AlphaArm,
            Frame::Alpha,
            Levels::ALPHA,
            rect(0.0, p.length1, p.width1),
            pad,
        ));
        let checks = match merge_head(&zones, pad) {
            Some(head) => std::iter::once(head)
                .chain(zones.iter().filter(|z| z.levels != Levels::HEAD).cloned())
                .collect(),
            None => zones.clone(),
        };
        let all = || zones.iter().chain(&checks);
        let elbow = Point::new(l2, 0.0);
        let beta_extent_from_elbow = all()
            .filter(|z| z.frame == Frame::Beta)
            .map(|z| max_distance_from(&z.core, elbow) + z.radius)
            .fold(0.0, f64::max);
        let alpha_extent = all()
            .filter(|z| z.frame == Frame::Alpha)
            .map(|z| z.extent_from_origin())
            .fold(0.0, f64::max);
        let index = |f: Frame| match f {
            Frame::Alpha => 0,
            Frame::Beta => 1,
        };
        let frame_bounds = [Frame::Alpha, Frame::Beta].map(|f| {
            let caps: Vec<(Point, Point, f64)> = checks
                .iter()
                .filter(|z| z.frame == f)
                .flat_map(|z| z.capsules.iter().copied())
                .collect();
            if caps.is_empty() {
                (Point::default(), 0.0)
            } else {
                bounding_circle(&caps)
            }
        });
        let mut frames_meet = [[false; 2]; 2];
        for a in &checks {
            for b in &checks {
                if a.levels.meets(b.levels) {
                    frames_meet[index(a.frame)][index(b.frame)] = true;
                }
            }
        }
        Ok(ZoneSet {
            zones,
            checks,
            l2,
            l1: p.length1,
            beta_extent_from_elbow,
            extent_from_centre: (p.length1 + beta_extent_from_elbow).max(alpha_extent),
            frame_bounds,
            frames_meet,
        })
    }
}

/// How far (mm) the merged zone (i) may reach beyond the union of its pieces: the fibre
/// holder's circle is replaced by a circumscribed 32-gon (0.01 mm for MINDIST 4 mm).
pub const HEAD_MERGE_TOLERANCE: f64 = 0.02;

/// Zone (i)'s pieces (all at [`Levels::HEAD`], all padded by `pad`) as one convex zone,
/// if the convex hull of their cores adds nothing beyond [`HEAD_MERGE_TOLERANCE`] to
/// their union (checked on a 0.05 mm grid over the hull).
fn merge_head(zones: &[Zone], pad: f64) -> Option<Zone> {
    let pieces: Vec<&Zone> = zones.iter().filter(|z| z.levels == Levels::HEAD).collect();
    if pieces.len() < 2 || pieces.iter().any(|z| z.frame != Frame::Beta) {
        return None;
    }
    let sides = 32;
    let mut points = Vec::new();
    for z in &pieces {
        match &z.core {
            Core::Point(c) => {
                let r = (z.radius - pad) / (std::f64::consts::PI / sides as f64).cos();
                points.extend((0..sides).map(|k| {
                    let t = 2.0 * std::f64::consts::PI * k as f64 / sides as f64;
                    *c + Point::new(t.cos(), t.sin()) * r
                }));
            }
            Core::Polygon(v) => points.extend(v.iter().copied()),
        }
    }
    let pts: Vec<Vector> = points.iter().map(|p| Vector::new(p.x, p.y)).collect();
    let hull: Vec<Point> = ConvexPolygon::from_convex_hull(&pts)?
        .points()
        .iter()
        .map(|v| Point::new(v.x, v.y))
        .collect();
    let excess = |q: Point| {
        pieces
            .iter()
            .map(|z| match &z.core {
                Core::Point(c) => q.distance(*c) - (z.radius - pad),
                Core::Polygon(v) => distance_to_polygon(v, q),
            })
            .fold(f64::INFINITY, f64::min)
    };
    let (x0, x1, y0, y1) = bounds(&hull);
    let step = 0.05;
    let (nx, ny) = (((x1 - x0) / step) as usize, ((y1 - y0) / step) as usize);
    for i in 0..=nx {
        for j in 0..=ny {
            let q = Point::new(x0 + i as f64 * step, y0 + j as f64 * step);
            if distance_to_polygon(&hull, q) == 0.0 && excess(q) > HEAD_MERGE_TOLERANCE {
                return None;
            }
        }
    }
    let mut head = Zone::new(
        ZoneKind::Head,
        Frame::Beta,
        Levels::HEAD,
        Core::Polygon(hull),
        pad,
    );
    // The pieces' own capsules hug the zone better than slabs of the hull do; grown by
    // the merge tolerance they contain the hull too.
    let capsules: Vec<(Point, Point, f64)> = pieces
        .iter()
        .flat_map(|z| z.capsules.iter())
        .map(|&(a, b, r)| (a, b, r + HEAD_MERGE_TOLERANCE))
        .collect();
    if capsules.len() <= MAX_CAPSULES {
        head.slack = pieces.iter().map(|z| z.slack).fold(0.0, f64::max) + HEAD_MERGE_TOLERANCE;
        head.bound = bounding_circle(&capsules);
        head.outer = outer_capsule(&capsules);
        head.capsules = capsules;
    }
    Some(head)
}

impl ZoneSet {
    /// The same zones with the contact tests on zone (i)'s pieces (at one level, so still
    /// their union) rather than the merged convex zone: exact where the merged zone may be
    /// up to [`HEAD_MERGE_TOLERANCE`] cautious. The judges (the simulated world, path
    /// verification) use this; the planners the merged, cheaper, more cautious one, so a
    /// plan never fails verification for the difference. The bounds derived from the
    /// merged set stay valid (they contain the pieces).
    pub fn exact(&self) -> ZoneSet {
        ZoneSet {
            checks: self.zones.clone(),
            ..self.clone()
        }
    }
}

fn max_distance_from(core: &Core, q: Point) -> f64 {
    match core {
        Core::Point(p) => p.distance(q),
        Core::Polygon(v) => v.iter().map(|p| p.distance(q)).fold(0.0, f64::max),
    }
}

/// Capsules covering the padded zone and their slack. Polygons are cut into slabs across x
/// (up to 6, more for elongated pieces) and each slab gets the
/// better of a capsule along x or along y; the zone's slack is the worst slab's.
fn bounding_capsules(core: &Core, radius: f64) -> (Vec<(Point, Point, f64)>, f64) {
    let v = match core {
        Core::Point(p) => return (vec![(*p, *p, radius)], 0.0),
        Core::Polygon(v) => v,
    };
    let (x0, x1, y0, y1) = bounds(v);
    let (lx, ly) = ((x1 - x0).max(1e-9), (y1 - y0).max(1e-9));
    let slabs = (2.0 * lx.max(ly) / lx.min(ly))
        .ceil()
        .clamp(1.0, MAX_SLABS as f64) as usize;
    let mut capsules = Vec::new();
    let mut slack: f64 = 0.0;
    for k in 0..slabs {
        let lo = x0 + (x1 - x0) * k as f64 / slabs as f64;
        let hi = x0 + (x1 - x0) * (k + 1) as f64 / slabs as f64;
        let piece = clip_slab(v, lo, hi);
        if piece.len() < 2 {
            continue;
        }
        // Along x or across: whichever hugs the slab better.
        let swap = |p: &Point| Point::new(p.y, p.x);
        let across: Vec<Point> = piece.iter().rev().map(swap).collect();
        let (c, sl) = bounding_capsule(&piece, radius);
        let ((a, b, r), sl2) = bounding_capsule(&across, radius);
        let (c, sl) = if sl2 < sl {
            ((swap(&a), swap(&b), r), sl2)
        } else {
            (c, sl)
        };
        capsules.push(c);
        slack = slack.max(sl);
    }
    (capsules, slack)
}

/// One capsule containing `capsules`: its segment spans theirs along x at their mean y,
/// its radius reaches every one (distance to a segment is convex along a segment, so the
/// ends of each capsule's segment decide).
fn outer_capsule(capsules: &[(Point, Point, f64)]) -> (Point, Point, f64) {
    let ends: Vec<Point> = capsules.iter().flat_map(|&(a, b, _)| [a, b]).collect();
    let (x0, x1, y0, y1) = bounds(&ends);
    let y = (y0 + y1) / 2.0;
    let (a, b) = (Point::new(x0, y), Point::new(x1, y));
    let r = capsules
        .iter()
        .map(|&(p, q, r)| point_segment_distance(p, a, b).max(point_segment_distance(q, a, b)) + r)
        .fold(0.0, f64::max);
    (a, b, r)
}

/// A circle around the capsules' bounding box.
fn bounding_circle(capsules: &[(Point, Point, f64)]) -> (Point, f64) {
    let ends = capsules.iter().flat_map(|&(a, b, _)| [a, b]);
    let (lo, hi) = ends.fold(
        (
            Point::new(f64::INFINITY, f64::INFINITY),
            Point::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
        ),
        |(lo, hi), p| {
            (
                Point::new(lo.x.min(p.x), lo.y.min(p.y)),
                Point::new(hi.x.max(p.x), hi.y.max(p.y)),
            )
        },
    );
    let c = (lo + hi) * 0.5;
    let r = capsules
        .iter()
        .map(|&(a, b, r)| c.distance(a).max(c.distance(b)) + r)
        .fold(0.0, f64::max);
    (c, r)
}

/// The bounding box `(x0, x1, y0, y1)` of points.
fn bounds(v: &[Point]) -> (f64, f64, f64, f64) {
    v.iter().fold(
        (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ),
        |(x0, x1, y0, y1), p| (x0.min(p.x), x1.max(p.x), y0.min(p.y), y1.max(p.y)),
    )
}

/// The part of a convex polygon with `lo ≤ x ≤ hi` (Sutherland–Hodgman on two half-planes).
fn clip_slab(v: &[Point], lo: f64, hi: f64) -> Vec<Point> {
    let clip = |poly: Vec<Point>, keep: &dyn Fn(Point) -> f64| -> Vec<Point> {
        let mut out = Vec::new();
        for i in 0..poly.len() {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            let (fa, fb) = (keep(a), keep(b));
            if fa >= 0.0 {
                out.push(a);
            }
            if (fa >= 0.0) != (fb >= 0.0) {
                out.push(a + (b - a) * (fa / (fa - fb)));
            }
        }
        out
    };
    let left = clip(v.to_vec(), &|p: Point| p.x - lo);
    clip(left, &|p: Point| hi - p.x)
}

/// A capsule (segment + radius) that contains the padded polygon piece, and its slack:
/// the largest distance from a capsule point to the piece.
///
/// The segment runs along the polygon's x extent, shortened by `s` at both ends; shortening
/// trades the caps' overhang against a larger radius, and the `s` with the least slack is
/// kept (for a rectangle W wide the optimum is s = W/2 with slack (√2 − 1)·W/2).
fn bounding_capsule(v: &[Point], radius: f64) -> ((Point, Point, f64), f64) {
    let (x0, x1, y0, y1) = bounds(v);
    let max_s = ((y1 - y0) / 2.0).min((x1 - x0) / 2.0);
    let mut best: Option<((Point, Point, f64), f64)> = None;
    for j in 0..=8 {
        // The segment's line: anywhere across the piece, not only its middle, so that a
        // triangle's capsule can sit towards its base.
        let ym = y0 + (y1 - y0) * j as f64 / 8.0;
        for k in 0..=8 {
            let s = max_s * k as f64 / 8.0;
            let a = Point::new(x0 + s, ym);
            let b = Point::new(x1 - s, ym);
            let r = v
                .iter()
                .map(|&p| point_segment_distance(p, a, b))
                .fold(0.0, f64::max)
                + radius;
            let slack = capsule_slack(v, radius, a, b, r);
            if best.as_ref().is_none_or(|(_, sl)| slack < *sl) {
                best = Some(((a, b, r), slack));
            }
        }
    }
    best.expect("at least one candidate")
}

/// Largest distance from the capsule (a–b, r) to the polygon padded by `radius`. The
/// farthest point lies on the capsule boundary; it is sampled finely and the sampling
/// error (half the spacing) is added.
fn capsule_slack(v: &[Point], radius: f64, a: Point, b: Point, r: f64) -> f64 {
    let n = 200;
    let len = a.distance(b);
    let dir = if len > 0.0 {
        (b - a) * (1.0 / len)
    } else {
        Point::new(1.0, 0.0)
    };
    let normal = Point::new(-dir.y, dir.x);
    let mut slack: f64 = 0.0;
    for k in 0..n {
        let t = k as f64 / (n - 1) as f64;
        for side in [-1.0, 1.0] {
            let q = a + dir * (t * len) + normal * (side * r);
            slack = slack.max(distance_to_polygon(v, q) - radius);
        }
        let ang = std::f64::consts::PI * t;
        for (c, d) in [(a, -1.0), (b, 1.0)] {
            let q = c + dir * (d * ang.sin() * r) + normal * (ang.cos() * r);
            slack = slack.max(distance_to_polygon(v, q) - radius);
        }
    }
    let spacing = len.max(std::f64::consts::PI * r) / (n - 1) as f64;
    slack.max(0.0) + spacing / 2.0
}

/// Distance from a point to a convex polygon (0 inside).
pub fn distance_to_polygon(v: &[Point], q: Point) -> f64 {
    let n = v.len();
    let mut inside = true;
    let mut best = f64::INFINITY;
    for i in 0..n {
        let a = v[i];
        let b = v[(i + 1) % n];
        let e = b - a;
        let w = q - a;
        if e.x * w.y - e.y * w.x < 0.0 {
            inside = false;
        }
        best = best.min(point_segment_distance(q, a, b));
    }
    if inside { 0.0 } else { best }
}

/// Distance from `q` to segment `a`–`b`.
pub fn point_segment_distance(q: Point, a: Point, b: Point) -> f64 {
    let e = b - a;
    let len2 = e.x * e.x + e.y * e.y;
    let t = if len2 == 0.0 {
        0.0
    } else {
        (((q - a).x * e.x + (q - a).y * e.y) / len2).clamp(0.0, 1.0)
    };
    q.distance(a + e * t)
}

/// A parry pose from a translation and a rotation (deg).
pub fn pose(at: Point, angle_deg: f64) -> Pose {
    Pose::new(Vector::new(at.x, at.y), angle_deg.to_radians())
}
