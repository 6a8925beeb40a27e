//! Distance between two convex vertex sets (points or polygons) by GJK: the planners'
//! exact measure of zone cores, cheaper than a general shape library's because it knows
//! its shapes are a handful of plane points.
//!
//! GJK walks a simplex of the Minkowski difference P − Q towards the origin; on polytopes
//! every support point is a difference of two vertices, so it ends after finitely many
//! steps, with the nearest point of P − Q to the origin (or the origin inside: overlap).

use crate::geometry::Point;

/// Most GJK steps (a handful suffice for polygons of tens of vertices).
const MAX_STEPS: usize = 64;

/// Relative tolerance of the result: GJK stops once no support point can bring the
/// estimate closer by more than this share of it.
const RELATIVE_TOLERANCE: f64 = 1e-12;

/// Euclidean distance between the convex hulls of `p` and `q` (each non-empty), 0 where
/// they touch or overlap.
pub fn convex_distance(p: &[Point], q: &[Point]) -> f64 {
    gjk_distance(|d| farthest(p, d), |d| farthest(q, d), p[0] - q[0])
}

/// Distance between two convex sets given by their support functions (`support_p(d)`: a
/// point of P farthest along `d`), 0 where they touch or overlap; `start` is any point of
/// P − Q.
pub fn gjk_distance(
    support_p: impl Fn(Point) -> Point,
    support_q: impl Fn(Point) -> Point,
    start: Point,
) -> f64 {
    let support = |d: Point| support_p(d) - support_q(Point::new(-d.x, -d.y));
    let mut simplex = [Point::default(); 3];
    let mut n = 1;
    simplex[0] = start;
    let mut v = simplex[0];
    for _ in 0..MAX_STEPS {
        let vv = dot(v, v);
        if vv == 0.0 {
            return 0.0;
        }
        let w = support(Point::new(-v.x, -v.y));
        // No point of P − Q is nearer than |v| by more than (|v|² − v·w) / |v|.
        if vv - dot(v, w) <= RELATIVE_TOLERANCE * vv || simplex[..n].contains(&w) {
            return vv.sqrt();
        }
        simplex[n] = w;
        n += 1;
        match nearest_on_simplex(&mut simplex, n) {
            None => return 0.0,
            Some((nearest, kept)) => {
                v = nearest;
                n = kept;
            }
        }
    }
    dot(v, v).sqrt()
}

/// The vertex of `p` (non-empty) farthest along `d`.
pub fn farthest(p: &[Point], d: Point) -> Point {
    let mut best = p[0];
    let mut best_dot = dot(best, d);
    for &x in &p[1..] {
        let t = dot(x, d);
        if t > best_dot {
            best = x;
            best_dot = t;
        }
    }
    best
}

/// The point of the simplex (its first `n` points) nearest the origin, and the simplex
/// reduced to the points that span it (moved to the front); `None` when the simplex is a
/// triangle holding the origin.
fn nearest_on_simplex(s: &mut [Point; 3], n: usize) -> Option<(Point, usize)> {
    match n {
        2 => Some(nearest_on_segment(s, 0, 1)),
        3 => {
            let (a, b, c) = (s[0], s[1], s[2]);
            let area = cross(b - a, c - a);
            if area != 0.0 {
                let inside = [(a, b), (b, c), (c, a)]
                    .iter()
                    .all(|&(e0, e1)| cross(e1 - e0, Point::default() - e0) * area >= 0.0);
                if inside {
                    return None;
                }
            }
            // Outside (or flat): the nearest point lies on one of the three edges.
            let mut best: Option<(f64, [Point; 3], Point, usize)> = None;
            for (i, j) in [(0, 1), (1, 2), (0, 2)] {
                let mut t = *s;
                let (p, k) = nearest_on_segment(&mut t, i, j);
                let d = dot(p, p);
                if best.is_none_or(|b| d < b.0) {
                    best = Some((d, t, p, k));
                }
            }
            let (_, t, p, k) = best.expect("three edges");
            *s = t;
            Some((p, k))
        }
        _ => Some((s[0], 1)),
    }
}

/// The point of segment `s[i]`–`s[j]` nearest the origin, with the one or two points
/// spanning it moved to the front of `s`.
fn nearest_on_segment(s: &mut [Point; 3], i: usize, j: usize) -> (Point, usize) {
    let (a, b) = (s[i], s[j]);
    let e = b - a;
    let ee = dot(e, e);
    let t = if ee > 0.0 {
        (-dot(a, e) / ee).clamp(0.0, 1.0)
    } else {
        0.0
    };
    if t <= 0.0 {
        s[0] = a;
        (a, 1)
    } else if t >= 1.0 {
        s[0] = b;
        (b, 1)
    } else {
        s[0] = a;
        s[1] = b;
        (a + e * t, 2)
    }
}

fn dot(a: Point, b: Point) -> f64 {
    a.x * b.x + a.y * b.y
}

fn cross(a: Point, b: Point) -> f64 {
    a.x * b.y - a.y * b.x
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;
    use proptest::test_runner::RngSeed;

    use super::*;

    /// Brute force: 0 if the hulls overlap, else the smallest vertex-to-edge distance.
    fn brute(p: &[Point], q: &[Point]) -> f64 {
        let inside = |x: Point, poly: &[Point]| {
            poly.len() >= 3
                && (0..poly.len()).all(|k| {
                    let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
                    cross(b - a, x - a) >= 0.0
                })
        };
        let seg = |x: Point, a: Point, b: Point| {
            let e = b - a;
            let ee = dot(e, e);
            let t = if ee > 0.0 {
                (dot(x - a, e) / ee).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (x - (a + e * t)).norm()
        };
        let crosses = |a: Point, b: Point, c: Point, d: Point| {
            let s = |o: Point, x: Point, y: Point| cross(x - o, y - o);
            s(c, d, a) * s(c, d, b) < 0.0 && s(a, b, c) * s(a, b, d) < 0.0
        };
        let edges = |poly: &[Point]| -> Vec<(Point, Point)> {
            (0..poly.len())
                .map(|k| (poly[k], poly[(k + 1) % poly.len()]))
                .collect()
        };
        if p.iter().any(|&x| inside(x, q)) || q.iter().any(|&x| inside(x, p)) {
            return 0.0;
        }
        let (ep, eq) = (edges(p), edges(q));
        if ep
            .iter()
            .any(|&(a, b)| eq.iter().any(|&(c, d)| crosses(a, b, c, d)))
        {
            return 0.0;
        }
        let mut best = f64::INFINITY;
        for &x in p {
            for &(c, d) in &eq {
                best = best.min(seg(x, c, d));
            }
        }
        for &x in q {
            for &(a, b) in &ep {
                best = best.min(seg(x, a, b));
            }
        }
        best
    }

    /// A convex polygon (counter-clockwise) of `n` vertices on an ellipse, or a point.
    fn polygon(n: usize, c: (f64, f64), r: (f64, f64), turn: f64) -> Vec<Point> {
        (0..n)
            .map(|k| {
                let a = turn + k as f64 * std::f64::consts::TAU / n as f64;
                let (x, y) = (r.0 * a.cos(), r.1 * a.sin());
                Point::new(
                    c.0 + x * turn.cos() - y * turn.sin(),
                    c.1 + x * turn.sin() + y * turn.cos(),
                )
            })
            .collect()
    }

    fn shape() -> impl Strategy<Value = Vec<Point>> {
        (
            prop::sample::select(vec![1usize, 3, 4, 5, 8, 20]),
            (-6.0f64..6.0, -6.0f64..6.0),
            (0.1f64..4.0, 0.1f64..4.0),
            0.0f64..6.3,
        )
            .prop_map(|(n, c, r, t)| polygon(n, c, r, t))
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 20_000,
            rng_seed: RngSeed::Fixed(0x5EED_0013),
            failure_persistence: None,
            ..ProptestConfig::default()
        })]

        /// GJK agrees with the brute force on points and polygons, apart, touching and
        /// overlapping.
        #[test]
        fn gjk_is_the_brute_force(p in shape(), q in shape()) {
            let (fast, slow) = (convex_distance(&p, &q), brute(&p, &q));
            prop_assert!((fast - slow).abs() <= 1e-9 * (1.0 + slow), "{} against {}", fast, slow);
        }
    }

    #[test]
    fn known_distances() {
        let square = |x: f64, y: f64| {
            vec![
                Point::new(x, y),
                Point::new(x + 1.0, y),
                Point::new(x + 1.0, y + 1.0),
                Point::new(x, y + 1.0),
            ]
        };
        assert_eq!(convex_distance(&square(0.0, 0.0), &square(3.0, 0.0)), 2.0);
        assert_eq!(convex_distance(&square(0.0, 0.0), &square(0.5, 0.5)), 0.0);
        assert_eq!(convex_distance(&square(0.0, 0.0), &square(1.0, 0.0)), 0.0);
        let d = convex_distance(&square(0.0, 0.0), &[Point::new(4.0, 5.0)]);
        assert!((d - 5.0).abs() < 1e-12, "{d}");
        assert_eq!(
            convex_distance(&[Point::new(0.0, 0.0)], &[Point::new(3.0, 4.0)]),
            5.0
        );
    }
}
