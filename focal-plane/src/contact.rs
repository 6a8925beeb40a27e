//! Contact between two FPUs: the exact test (parry2d), the fast capsule clearance, the
//! planners' exact distance from the zones' own vertices, and a swept test over an angle
//! interval.
//!
//! The exact test and the capsule clearance are the independent judges' (the simulated
//! world, path verification, the conflict check). The capsule clearance replaces every
//! zone by a containing capsule, so it is a lower bound of the exact distance: it never
//! reports clearance where the exact test reports contact, and it underestimates by at
//! most the two zones' `slack`. The planners measure with [`vertex_distance_above`] (GJK,
//! `crate::convex`), an implementation of their own, so that a fault in either is caught by
//! the other.

use parry2d_f64::query;

use crate::convex::{farthest, gjk_distance};
use crate::geometry::Point;
use crate::kinematics::{ArmAngles, Arms};
use crate::zones::{Frame, MAX_CAPSULES, Zone, ZoneKind, ZoneSet, pose};

/// Separation below which two zones count as touching in the swept test (mm).
pub const CONTACT_EPSILON: f64 = 1e-6;

/// An FPU's zone frames at given angles: origin, rotation (degrees) and its cosine and
/// sine, computed once so that moving zone points into the focal plane costs no trigonometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placed {
    /// Alpha frame: the centre, the alpha arm's direction.
    pub alpha: FramePose,
    /// Beta frame: the fibre, the direction from the fibre to the elbow.
    pub beta: FramePose,
}

/// Where a zone frame sits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FramePose {
    /// Origin (mm).
    pub origin: Point,
    /// Rotation (deg).
    pub angle: f64,
    cos: f64,
    sin: f64,
}

impl FramePose {
    fn new(origin: Point, angle: f64) -> FramePose {
        let (sin, cos) = angle.to_radians().sin_cos();
        FramePose {
            origin,
            angle,
            cos,
            sin,
        }
    }

    /// A focal-plane direction in the frame's own axes.
    fn unrotate(&self, d: Point) -> Point {
        Point::new(
            self.cos * d.x + self.sin * d.y,
            -self.sin * d.x + self.cos * d.y,
        )
    }

    /// A frame point in focal-plane coordinates.
    pub fn apply(&self, p: Point) -> Point {
        self.origin
            + Point::new(
                self.cos * p.x - self.sin * p.y,
                self.sin * p.x + self.cos * p.y,
            )
    }
}

impl Placed {
    /// Places an FPU (two sine/cosine pairs: the fibre is built from the frames' own).
    pub fn new(arms: &Arms, a: ArmAngles) -> Placed {
        let alpha = FramePose::new(arms.centre, arms.alpha_direction(a.alpha));
        let beta_dir = arms.beta_direction(a);
        let (s, c) = beta_dir.to_radians().sin_cos();
        let elbow = arms.centre + Point::new(alpha.cos, alpha.sin) * arms.l1;
        let fibre = elbow + Point::new(c, s) * arms.l2;
        Placed {
            alpha,
            beta: FramePose {
                origin: fibre,
                angle: beta_dir + 180.0,
                cos: -c,
                sin: -s,
            },
        }
    }

    fn frame(&self, f: Frame) -> &FramePose {
        match f {
            Frame::Alpha => &self.alpha,
            Frame::Beta => &self.beta,
        }
    }

    /// A point of a zone's frame in focal-plane coordinates.
    pub fn to_world(&self, f: Frame, p: Point) -> Point {
        self.frame(f).apply(p)
    }
}

fn zone_pose(placed: &Placed, z: &Zone) -> parry2d_f64::math::Pose {
    let f = placed.frame(z.frame);
    pose(f.apply(z.shape_offset()), f.angle)
}

fn pairs(zs: &ZoneSet) -> impl Iterator<Item = (&Zone, &Zone)> {
    zs.checks
        .iter()
        .flat_map(move |a| zs.checks.iter().map(move |b| (a, b)))
        .filter(|(a, b)| a.levels.meets(b.levels))
}

/// The exact test: the first pair of like zones that overlap, if any.
pub fn contact(zs: &ZoneSet, a: &Placed, b: &Placed) -> Option<(ZoneKind, ZoneKind)> {
    pairs(zs)
        .find(|(za, zb)| {
            query::intersection_test(&zone_pose(a, za), za.shape(), &zone_pose(b, zb), zb.shape())
                .map(|r| r.intersecting)
                .unwrap_or(true)
        })
        .map(|(za, zb)| (za.kind, zb.kind))
}

/// The exact separation of like zones (mm), 0 when they touch.
pub fn distance(zs: &ZoneSet, a: &Placed, b: &Placed) -> f64 {
    // Nearest bounding circles first: a pair whose circles are no nearer than the best
    // exact distance so far cannot be nearer itself (its zones lie inside), so it is
    // skipped, and the minimum stays the same.
    let mut best = f64::INFINITY;
    for (coarse, za, zb) in pairs_by_bound(zs, a, b) {
        if coarse >= best || best <= 0.0 {
            break;
        }
        let d = query::distance(&zone_pose(a, za), za.shape(), &zone_pose(b, zb), zb.shape())
            .map(|r| r.distance)
            .unwrap_or(0.0);
        best = best.min(d);
    }
    best
}

/// The exact separation of like zones (mm), 0 when they touch, from the zones' own
/// vertices: the planners' measure, equal to [`distance`] to rounding (property-tested).
/// [`distance`] stays parry's and [`clearance`] the capsules', so that the world and the
/// verifier judge by implementations of their own.
pub fn vertex_distance(zs: &ZoneSet, a: &Placed, b: &Placed) -> f64 {
    vertex_distance_above(zs, a, b, f64::INFINITY)
}

/// [`vertex_distance`] for callers that only need to know whether it reaches `need`: the
/// same value whenever it is below `need`, otherwise some lower bound of it that is at
/// least `need` (zone pairs whose outer capsules are `need` apart are not measured).
pub fn vertex_distance_above(zs: &ZoneSet, a: &Placed, b: &Placed, need: f64) -> f64 {
    // Nearest bounding circles first: a pair whose circles are no nearer than the best so
    // far cannot be nearer itself (its zones lie inside), so the minimum stays the same.
    let mut best = f64::INFINITY;
    for (coarse, za, zb) in pairs_by_bound(zs, a, b) {
        if coarse >= best || best <= 0.0 {
            break;
        }
        let (fa, fb) = (a.frame(za.frame), b.frame(zb.frame));
        if need.is_finite() {
            let place = |f: &FramePose, (p, q, r): (Point, Point, f64)| (f.apply(p), f.apply(q), r);
            let outer = capsule_distance(place(fa, za.outer), place(fb, zb.outer));
            if outer >= need {
                best = best.min(outer);
                continue;
            }
        }
        best = best.min(zone_distance(fa, za, fb, zb));
    }
    best
}

/// Exact distance between two placed zones, 0 where they touch: their cores' distance (by
/// GJK, with each core's support found in its own frame) less both paddings.
fn zone_distance(fa: &FramePose, za: &Zone, fb: &FramePose, zb: &Zone) -> f64 {
    let (ca, cb) = (za.core_points(), zb.core_points());
    let start = fa.apply(ca[0]) - fb.apply(cb[0]);
    let core = gjk_distance(
        |d| fa.apply(farthest(ca, fa.unrotate(d))),
        |d| fb.apply(farthest(cb, fb.unrotate(d))),
        start,
    );
    (core - za.radius - zb.radius).max(0.0)
}

/// The pairs of like zones with the distance between their bounding circles (a lower
/// bound of theirs), nearest first.
fn pairs_by_bound<'z>(
    zs: &'z ZoneSet,
    a: &Placed,
    b: &Placed,
) -> heapless::Vec<(f64, &'z Zone, &'z Zone), 64> {
    let mut order: heapless::Vec<(f64, &Zone, &Zone), 64> = heapless::Vec::new();
    for (za, zb) in pairs(zs) {
        let (ca, rca) = za.bound;
        let (cb, rcb) = zb.bound;
        let coarse = a
            .frame(za.frame)
            .apply(ca)
            .distance(b.frame(zb.frame).apply(cb))
            - rca
            - rcb;
        // ZoneSet::from_params builds at most 7 zones, so there are at most 49 pairs.
        order.push((coarse, za, zb)).expect("at most 49 zone pairs");
    }
    order.sort_unstable_by(|x, y| x.0.total_cmp(&y.0));
    order
}

/// The cheapest lower bound of the separation (mm): distance between the circles around
/// each frame's zones, over the frame pairs whose zones can meet. Never larger than
/// [`clearance`].
pub fn bound(zs: &ZoneSet, a: &Placed, b: &Placed) -> f64 {
    let mut best = f64::INFINITY;
    for (i, fa) in [&a.alpha, &a.beta].into_iter().enumerate() {
        for (j, fb) in [&b.alpha, &b.beta].into_iter().enumerate() {
            if zs.frames_meet[i][j] {
                let (ca, ra) = zs.frame_bounds[i];
                let (cb, rb) = zs.frame_bounds[j];
                best = best.min(fa.apply(ca).distance(fb.apply(cb)) - ra - rb);
            }
        }
    }
    best
}

/// The fast clearance (mm): like-zone capsule separation, negative when capsules overlap.
/// Never larger than [`distance`].
pub fn clearance(zs: &ZoneSet, a: &Placed, b: &Placed) -> f64 {
    clearance_above(zs, a, b, f64::INFINITY)
}

/// [`clearance`] for callers that only need to know whether it reaches `need`: the same
/// value whenever it is below `need`, otherwise some lower bound of the separation that is
/// at least `need` (zone pairs whose outer capsules are `need` apart are not refined).
pub fn clearance_above(zs: &ZoneSet, a: &Placed, b: &Placed, need: f64) -> f64 {
    // Bounding circles first, nearest pair first: a pair whose circles cannot beat the
    // best so far is skipped, which leaves the result unchanged but prunes most pairs.
    let order = pairs_by_bound(zs, a, b);
    let world = |f: &FramePose, z: &Zone| {
        let mut out = [(Point::default(), Point::default(), 0.0); MAX_CAPSULES];
        for (o, &(p, q, r)) in out.iter_mut().zip(&z.capsules) {
            *o = (f.apply(p), f.apply(q), r);
        }
        out
    };
    let mut best = f64::INFINITY;
    for (coarse, za, zb) in order {
        if coarse >= best {
            break;
        }
        let (fa, fb) = (a.frame(za.frame), b.frame(zb.frame));
        let place = |f: &FramePose, (p, q, r): (Point, Point, f64)| (f.apply(p), f.apply(q), r);
        let (oa, ob) = (place(fa, za.outer), place(fb, zb.outer));
        if need.is_finite() {
            let outer = capsule_distance(oa, ob);
            if outer >= need {
                best = best.min(outer);
                continue;
            }
        }
        // Each capsule against the other zone's outer capsule, which contains all of that
        // zone's: no pair can come nearer than either of its two bounds, so a pair with a
        // bound at or above the best so far is skipped (the minimum stays the same).
        let (wa, wb) = (world(fa, za), world(fb, zb));
        let (wa, wb) = (&wa[..za.capsules.len()], &wb[..zb.capsules.len()]);
        let mut la = [0.0; MAX_CAPSULES];
        let mut lb = [0.0; MAX_CAPSULES];
        for (l, &c) in la.iter_mut().zip(wa) {
            *l = capsule_distance(c, ob);
        }
        for (l, &c) in lb.iter_mut().zip(wb) {
            *l = capsule_distance(c, oa);
        }
        for (&ca, &lower_a) in wa.iter().zip(&la) {
            if lower_a >= best {
                continue;
            }
            for (&cb, &lower_b) in wb.iter().zip(&lb) {
                if lower_b < best {
                    best = best.min(capsule_distance(ca, cb));
                }
            }
        }
    }
    best
}

/// Largest amount by which [`clearance`] can underestimate [`distance`] (mm): the worst
/// slack sum over pairs of zones that can meet. (Each capsule lies within its slack of its
/// zone, so each pair's capsule distance is at least its zone distance minus both slacks.)
pub fn clearance_margin(zs: &ZoneSet) -> f64 {
    pairs(zs)
        .map(|(a, b)| a.slack + b.slack)
        .fold(0.0, f64::max)
}

/// [`clearance_margin`] over the beta-arm zones only (alpha arms of neighbours are too far
/// apart ever to meet).
pub fn beta_clearance_margin(zs: &ZoneSet) -> f64 {
    pairs(zs)
        .filter(|(a, b)| a.frame == Frame::Beta && b.frame == Frame::Beta)
        .map(|(a, b)| a.slack + b.slack)
        .fold(0.0, f64::max)
}

/// Signed distance between two capsules (segment ends and radius): negative when they
/// overlap.
fn capsule_distance((p0, p1, ra): (Point, Point, f64), (q0, q1, rb): (Point, Point, f64)) -> f64 {
    segment_distance(p0, p1, q0, q1) - ra - rb
}

/// Distance between segments p0–p1 and q0–q1.
pub fn segment_distance(p0: Point, p1: Point, q0: Point, q1: Point) -> f64 {
    if segments_cross(p0, p1, q0, q1) {
        return 0.0;
    }
    point_segment_distance2(p0, q0, q1)
        .min(point_segment_distance2(p1, q0, q1))
        .min(point_segment_distance2(q0, p0, p1))
        .min(point_segment_distance2(q1, p0, p1))
        .sqrt()
}

/// Squared distance from `q` to segment `a`–`b`.
fn point_segment_distance2(q: Point, a: Point, b: Point) -> f64 {
    let (ex, ey) = (b.x - a.x, b.y - a.y);
    let (wx, wy) = (q.x - a.x, q.y - a.y);
    let len2 = ex * ex + ey * ey;
    let t = if len2 > 0.0 {
        ((wx * ex + wy * ey) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (dx, dy) = (wx - t * ex, wy - t * ey);
    dx * dx + dy * dy
}

fn cross(o: Point, a: Point, b: Point) -> f64 {
    (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
}

fn segments_cross(p0: Point, p1: Point, q0: Point, q1: Point) -> bool {
    let d1 = cross(q0, q1, p0);
    let d2 = cross(q0, q1, p1);
    let d3 = cross(p0, p1, q0);
    let d4 = cross(p0, p1, q1);
    (d1 > 0.0) != (d2 > 0.0) && (d3 > 0.0) != (d4 > 0.0) && d1 != 0.0 && d2 != 0.0
}

/// A straight move in angle space, from `from` to `to`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AngleMove {
    /// Start angles.
    pub from: ArmAngles,
    /// End angles.
    pub to: ArmAngles,
}

impl AngleMove {
    /// A move that stays put.
    pub fn hold(at: ArmAngles) -> AngleMove {
        AngleMove { from: at, to: at }
    }

    /// Angles at fraction `t` of the move.
    pub fn at(&self, t: f64) -> ArmAngles {
        ArmAngles {
            alpha: self.from.alpha + t * (self.to.alpha - self.from.alpha),
            beta: self.from.beta + t * (self.to.beta - self.from.beta),
        }
    }

    /// Bound on how far (mm) any zone point moves per unit of `t`: a rotation by Δα moves
    /// a point at radius ρ from the centre by at most ρ·Δα, a rotation by Δβ moves a beta
    /// zone point by at most its distance from the elbow times Δβ.
    fn speed_bound(&self, zs: &ZoneSet) -> f64 {
        let da = (self.to.alpha - self.from.alpha).abs().to_radians();
        let db = (self.to.beta - self.from.beta).abs().to_radians();
        zs.extent_from_centre * da + zs.beta_extent_from_elbow * db
    }
}

/// Swept test of two FPUs moving together (same `t`): the first `t` in `[0, 1]` at which
/// like zones come within [`CONTACT_EPSILON`], or `None`.
///
/// Conservative advancement: at each sample the exact separation `d` is known, and no
/// zone point moves faster than the speed bound, so nothing can touch before `t` has
/// advanced by `d / (v_a + v_b)`. No contact between samples can be missed.
pub fn swept_contact(
    zs: &ZoneSet,
    arms_a: &Arms,
    move_a: AngleMove,
    arms_b: &Arms,
    move_b: AngleMove,
) -> Option<f64> {
    let v = move_a.speed_bound(zs) + move_b.speed_bound(zs);
    let mut t = 0.0;
    for _ in 0..SWEPT_MAX_STEPS {
        let pa = Placed::new(arms_a, move_a.at(t));
        let pb = Placed::new(arms_b, move_b.at(t));
        // The fast clearance is a valid lower bound and much cheaper; fall back to the
        // exact distance only when it is too small to make progress. Separated by more
        // than the rest of the sweep can close, the pair is clear to the end.
        let rest = v * (1.0 - t);
        let fast = clearance_above(zs, &pa, &pb, rest + 2.0 * CONTACT_EPSILON);
        if fast > rest + CONTACT_EPSILON {
            return None;
        }
        let d = if fast > 1e-3 {
            fast
        } else {
            distance(zs, &pa, &pb)
        };
        if d <= CONTACT_EPSILON {
            return Some(t);
        }
        if v == 0.0 || t >= 1.0 {
            return None;
        }
        t = (t + d / v).min(1.0);
    }
    // Grazing for this long without converging: report it rather than risk a miss.
    Some(t)
}

/// Advancement steps after which [`swept_contact`] gives up and reports contact.
pub const SWEPT_MAX_STEPS: usize = 100_000;

#[cfg(test)]
mod tests {
    use proptest::prelude::*;
    use proptest::test_runner::RngSeed;

    use super::*;
    use crate::geometry::Point;
    use crate::grid;

    /// Every pair of like zones measured, none skipped: what [`distance`] must equal.
    fn all_pairs_distance(zs: &ZoneSet, a: &Placed, b: &Placed) -> f64 {
        pairs(zs)
            .map(|(za, zb)| {
                query::distance(&zone_pose(a, za), za.shape(), &zone_pose(b, zb), zb.shape())
                    .map(|r| r.distance)
                    .unwrap_or(0.0)
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// The published zones, and two FPUs `d` mm apart at the given (alpha, beta) angles.
    fn neighbours(d: f64, a: [f64; 2], b: [f64; 2]) -> (&'static ZoneSet, Placed, Placed) {
        static ZONES: std::sync::OnceLock<ZoneSet> = std::sync::OnceLock::new();
        let params = grid::published_params();
        let zs = ZONES.get_or_init(|| ZoneSet::from_params(&params).expect("published zones"));
        let place = |x: f64, [alpha, beta]: [f64; 2]| {
            Placed::new(
                &Arms::new(&params, Point::new(x, 0.0), 0.0),
                ArmAngles { alpha, beta },
            )
        };
        (zs, place(0.0, a), place(d, b))
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 3000,
            rng_seed: RngSeed::Fixed(0x5EED_0011),
            failure_persistence: None,
            ..ProptestConfig::default()
        })]

        /// Skipping the pairs whose bounding circles are no nearer than the best so far
        /// leaves the exact distance exactly as it is.
        #[test]
        fn pruned_distance_is_the_all_pairs_minimum(
            d in prop::sample::select(vec![25.0, 43.30127, 50.0, 60.0]),
            a1 in -180.0f64..180.0, b1 in -180.0f64..150.0,
            a2 in -180.0f64..180.0, b2 in -180.0f64..150.0,
        ) {
            let (zs, pa, pb) = neighbours(d, [a1, b1], [a2, b2]);
            prop_assert_eq!(distance(zs, &pa, &pb), all_pairs_distance(zs, &pa, &pb));
        }

        /// The planners' exact distance from the zones' own vertices is parry's, to
        /// rounding (parry's GJK stops within a relative 1e-7), near and far, touching or not.
        #[test]
        fn vertex_distance_is_parrys(
            d in prop::sample::select(vec![25.0, 43.30127, 50.0, 60.0]),
            a1 in -180.0f64..180.0, b1 in -180.0f64..150.0,
            a2 in -180.0f64..180.0, b2 in -180.0f64..150.0,
        ) {
            let (zs, pa, pb) = neighbours(d, [a1, b1], [a2, b2]);
            let (ours, parrys) = (vertex_distance(zs, &pa, &pb), distance(zs, &pa, &pb));
            prop_assert!((ours - parrys).abs() <= 1e-9 + 1e-7 * parrys, "{} against parry's {}", ours, parrys);
            // Asked only whether it reaches `need`: the same value below it, else at least it.
            for need in [1e-3, 0.1, 0.5, 2.0, 10.0] {
                let above = vertex_distance_above(zs, &pa, &pb, need);
                if ours < need {
                    prop_assert_eq!(above, ours, "below need {}", need);
                } else {
                    prop_assert!(above >= need && above <= ours, "{} for need {} of {}", above, need, ours);
                }
            }
        }
    }
}
