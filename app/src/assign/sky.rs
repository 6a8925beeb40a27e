//! Sky fibres: the requested number of FPUs put on positions clear of every catalogue
//! object, spread over the plate. Anchors are laid out on a sunflower spiral (even cover of
//! a disc for any count); each anchor takes the nearest FPU that is idle and has a clear
//! point it can take without conflict; where none is idle (STARE), the nearby FPU with the
//! least valuable single object gives it up (the object is then offered elsewhere).

use focal_plane::contact::Placed;
use focal_plane::geometry::Point;
use focal_plane::kinematics::Parity;

use super::board::UnitKind;
use super::state::State;

/// FPUs considered around each anchor.
const NEAREST: usize = 7;

/// Objects by cells, to tell whether a point is clear of all of them.
pub struct Clearance {
    cell: f64,
    clear_mm: f64,
    buckets: std::collections::HashMap<(i64, i64), Vec<Point>>,
}

impl Clearance {
    /// The catalogue's science objects, to be kept at least `clear_mm` away from (its sky
    /// rows are empty places, not objects).
    pub fn new(objects: &[Point], clear_mm: f64) -> Clearance {
        let cell = clear_mm.max(0.5);
        let mut buckets: std::collections::HashMap<(i64, i64), Vec<Point>> = Default::default();
        for &p in objects {
            buckets
                .entry(((p.x / cell).floor() as i64, (p.y / cell).floor() as i64))
                .or_default()
                .push(p);
        }
        Clearance {
            cell,
            clear_mm,
            buckets,
        }
    }

    /// Whether `p` is at least the clearance away from every object.
    pub fn clear(&self, p: Point) -> bool {
        let (cx, cy) = (
            (p.x / self.cell).floor() as i64,
            (p.y / self.cell).floor() as i64,
        );
        let k = (self.clear_mm / self.cell).ceil() as i64;
        for dx in -k..=k {
            for dy in -k..=k {
                for q in self.buckets.get(&(cx + dx, cy + dy)).into_iter().flatten() {
                    if q.distance(p) < self.clear_mm {
                        return false;
                    }
                }
            }
        }
        true
    }
}

/// `n` points spread evenly over a disc of `radius` (a sunflower spiral).
pub fn anchors(n: usize, radius: f64) -> Vec<Point> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|k| {
            let r = radius * ((k as f64 + 0.5) / n as f64).sqrt();
            let t = k as f64 * golden;
            Point::new(r * t.cos(), r * t.sin())
        })
        .collect()
}

/// Points of FPU `f`'s patrol annulus to try for a free position: rings from the local
/// patrol area out.
pub fn ring_points(state: &State, f: usize) -> Vec<Point> {
    let arms = &state.inst.geometry.arms[f];
    let (lo, hi) = ((arms.l2 - arms.l1).abs() + 0.5, arms.l1 + arms.l2 - 0.5);
    let mut out = Vec::new();
    for k in 0..6 {
        let r = lo + (hi - lo) * k as f64 / 5.0;
        for a in 0..12 {
            let t = (a as f64 * 30.0 + k as f64 * 15.0).to_radians();
            out.push(arms.centre + Point::new(r * t.cos(), r * t.sin()));
        }
    }
    out
}

/// The first point of `points` FPU `f` can take as things stand (touching no resting
/// neighbour either), with its parity.
pub fn free_pose(state: &State, f: usize, points: &[Point]) -> Option<(Point, Parity)> {
    let arms = &state.inst.geometry.arms[f];
    points.iter().find_map(|&p| {
        [Parity::Right, Parity::Left].into_iter().find_map(|par| {
            let a = arms.inverse(p, par)?;
            state
                .fits_pose(f, &Placed::new(arms, a), true)
                .then_some((p, par))
        })
    })
}

/// Puts up to `n` sky fibres on clear positions near the anchors; `given` are the
/// catalogue's own sky positions (tried first); `displace` lets a sky fibre take the FPU
/// of a lower-value single object. Returns how many were placed.
pub fn place(
    state: &mut State,
    n: usize,
    given: &[Point],
    clearance: &Clearance,
    plate_radius: f64,
    displace: bool,
    weight: f64,
) -> usize {
    let mut placed = 0;
    for anchor in anchors(n, plate_radius) {
        let mut near: Vec<usize> = (0..state.inst.layout.units.len())
            .filter(|&i| !state.inst.layout.units[i].locked)
            .collect();
        near.sort_by(|&a, &b| {
            let d = |i: usize| state.inst.geometry.arms[i].centre.distance(anchor);
            d(a).total_cmp(&d(b))
        });
        near.truncate(NEAREST);
        let points_of = |state: &State, f: usize| {
            let arms = &state.inst.geometry.arms[f];
            let mut pts: Vec<Point> = given.iter().copied().filter(|&p| arms.reaches(p)).collect();
            let mut ring: Vec<Point> = ring_points(state, f)
                .into_iter()
                .filter(|&p| clearance.clear(p))
                .collect();
            ring.sort_by(|a, b| a.distance(anchor).total_cmp(&b.distance(anchor)));
            pts.extend(ring);
            pts
        };
        let mut done = false;
        for &f in &near {
            if state.at[f].is_some() {
                continue;
            }
            if let Some((p, par)) = free_pose(state, f, &points_of(state, f)) {
                state.add_and_place(UnitKind::Sky, p, f, par, weight, 1);
                done = true;
                break;
            }
        }
        if !done && displace {
            let mut held: Vec<(f64, usize, usize)> = near
                .iter()
                .filter_map(|&f| {
                    let o = state.at[f]?;
                    let u = state.board.demands[state.board.opts[o].demand].unit;
                    (state.board.units[u].kind == UnitKind::Science)
                        .then(|| (state.board.units[u].weight, f, u))
                })
                .collect();
            held.sort_by(|a, b| a.0.total_cmp(&b.0));
            for (_, f, u) in held {
                let cp = state.checkpoint();
                state.unplace(u);
                if let Some((p, par)) = free_pose(state, f, &points_of(state, f)) {
                    state.add_and_place(UnitKind::Sky, p, f, par, weight, 1);
                    state.relocate_unit(u);
                    done = true;
                    break;
                }
                state.rollback(cp);
            }
        }
        placed += usize::from(done);
        state.commit();
    }
    placed
}
