//! The planners' conservative pair test over committed motions.
//!
//! No zone point moves further than [`Geometry::displacement`] of the steps its arms run,
//! so if the like-zone separation at both ends of an interval is at least half the pair's
//! combined path over it (the steps each arm runs, whatever their direction), the zones
//! cannot meet inside it, whatever the timing within the interval. Intervals that fail are
//! halved, down to eighths of one segment where both FPUs run evenly.

use focal_plane::contact::Placed;

use crate::model::geometry::Geometry;

/// Clearance (mm) kept on top of the bound, for rounding.
pub const EPSILON_MM: f64 = 1e-3;

/// An FPU's committed motion: positions (fractional step counts) and placements at every
/// segment boundary from now on; after the last one it rests.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    fpu: usize,
    pos: Vec<[f64; 2]>,
    placed: Vec<Placed>,
    /// Running total of the steps each arm has run at each boundary, in either direction.
    path: Vec<[f64; 2]>,
}

impl Track {
    /// FPU `i` from step counts `at` running `steps` segment by segment.
    pub fn new(g: &Geometry, i: usize, at: [i32; 2], steps: &[[i32; 2]]) -> Track {
        let mut p = [at[0] as f64, at[1] as f64];
        let mut pos = Vec::with_capacity(steps.len() + 1);
        pos.push(p);
        for s in steps {
            p = [p[0] + s[0] as f64, p[1] + s[1] as f64];
            pos.push(p);
        }
        let placed = pos.iter().map(|&q| g.placed(i, q)).collect();
        Track::of(i, pos, placed)
    }

    fn of(fpu: usize, pos: Vec<[f64; 2]>, placed: Vec<Placed>) -> Track {
        let mut run = [0.0, 0.0];
        let mut path = Vec::with_capacity(pos.len());
        path.push(run);
        for w in pos.windows(2) {
            run = [
                run[0] + (w[1][0] - w[0][0]).abs(),
                run[1] + (w[1][1] - w[0][1]).abs(),
            ];
            path.push(run);
        }
        Track {
            fpu,
            pos,
            placed,
            path,
        }
    }

    /// The same motion `delay` segments later (resting at the start until then), padded at
    /// rest to `len` segments; no placement is computed again.
    pub fn delayed(&self, delay: usize, len: usize) -> Track {
        let n = len.max(delay + self.segments()) + 1;
        let mut pos = Vec::with_capacity(n);
        let mut placed = Vec::with_capacity(n);
        for k in 0..n {
            let from = k.saturating_sub(delay);
            pos.push(self.pos(from));
            placed.push(*self.placed(from));
        }
        Track::of(self.fpu, pos, placed)
    }

    /// One segment later.
    pub fn advance(&mut self) {
        if self.pos.len() > 1 {
            self.pos.remove(0);
            self.placed.remove(0);
            // Only differences of the running totals are ever read.
            self.path.remove(0);
        }
    }

    /// Segments until rest.
    pub fn segments(&self) -> usize {
        self.pos.len() - 1
    }

    /// Position at boundary `k` (clamped to the resting end).
    pub fn pos(&self, k: usize) -> [f64; 2] {
        self.pos[k.min(self.pos.len() - 1)]
    }

    /// Placement at boundary `k` (clamped to the resting end).
    pub fn placed(&self, k: usize) -> &Placed {
        &self.placed[k.min(self.placed.len() - 1)]
    }

    /// Steps each arm runs between boundaries `k0` and `k1`, in either direction.
    fn path(&self, k0: usize, k1: usize) -> [f64; 2] {
        let at = |k: usize| self.path[k.min(self.path.len() - 1)];
        let (p, q) = (at(k0), at(k1));
        [q[0] - p[0], q[1] - p[1]]
    }
}

/// Whether two committed motions keep the FPUs apart.
pub fn pair_safe(g: &Geometry, a: &Track, b: &Track) -> bool {
    let mut cache = [f64::NAN; 16];
    let mut sep = |k: usize, need: f64| -> f64 {
        let c = cache.get(k).copied().unwrap_or(f64::NAN);
        if c >= need {
            return c;
        }
        let d = g.separation(a.placed(k), b.placed(k), need);
        if let Some(slot) = cache.get_mut(k) {
            *slot = d;
        }
        d
    };
    pair_safe_with(g, a, b, &mut sep)
}

/// [`pair_safe`] with the separation of the placements at boundary `k` taken from
/// `sep(k, need)` (exact below `need`, else any value ≥ `need`): callers that test many
/// tracks sharing placements reuse their separations.
pub fn pair_safe_with(
    g: &Geometry,
    a: &Track,
    b: &Track,
    sep: &mut impl FnMut(usize, f64) -> f64,
) -> bool {
    pair_safe_between(g, a, b, 0, a.segments().max(b.segments()), sep)
}

/// [`pair_safe_with`] over boundaries `k0..=k1` only: for motions judged piece by piece.
pub fn pair_safe_between(
    g: &Geometry,
    a: &Track,
    b: &Track,
    k0: usize,
    k1: usize,
    sep: &mut impl FnMut(usize, f64) -> f64,
) -> bool {
    k1 <= k0 || interval_safe(g, a, b, k0, k1, sep)
}

fn interval_safe(
    g: &Geometry,
    a: &Track,
    b: &Track,
    k0: usize,
    k1: usize,
    sep: &mut impl FnMut(usize, f64) -> f64,
) -> bool {
    let travel = g.displacement(a.path(k0, k1)) + g.displacement(b.path(k0, k1));
    if travel == 0.0 {
        // Both still: apart now means apart throughout (a touching start is not ours to fix).
        return true;
    }
    let need = travel / 2.0 + EPSILON_MM;
    if sep(k0, need) >= need && sep(k1, need) >= need {
        return true;
    }
    if k1 - k0 > 1 {
        let mid = (k0 + k1) / 2;
        return interval_safe(g, a, b, k0, mid, sep) && interval_safe(g, a, b, mid, k1, sep);
    }
    let delta = |t: &Track| {
        let (p, q) = (t.pos(k0), t.pos(k1));
        [q[0] - p[0], q[1] - p[1]]
    };
    segment_safe(
        g,
        (a.fpu, a.pos(k0), delta(a)),
        (b.fpu, b.pos(k0), delta(b)),
        k0,
        sep,
    )
}

/// One segment, cut into eighths, when every element in it runs evenly over the whole
/// segment (a short element's timing depends on the direction the move is played in).
/// The separations at the segment's ends (boundaries `k0`, `k0 + 1`) come from the
/// caller's cache.
fn segment_safe(
    g: &Geometry,
    a: (usize, [f64; 2], [f64; 2]),
    b: (usize, [f64; 2], [f64; 2]),
    k0: usize,
    sep: &mut impl FnMut(usize, f64) -> f64,
) -> bool {
    let min = g.limits.min as f64;
    let even = |d: [f64; 2]| d.iter().all(|&s| s == 0.0 || s.abs() >= min);
    if !(even(a.2) && even(b.2)) {
        return false;
    }
    let pieces = 8;
    let at = |from: [f64; 2], d: [f64; 2], t: f64| [from[0] + t * d[0], from[1] + t * d[1]];
    let travel = (g.displacement(a.2) + g.displacement(b.2)) / pieces as f64;
    let need = travel / 2.0 + EPSILON_MM;
    // The separation changes by at most `travel` from one piece to the next, so a piece
    // with room to spare vouches for the next few: they pass without being measured (the
    // verdict is the same as measuring every piece).
    let spare = |d: f64| ((d - need) / travel).floor().max(0.0) as usize;
    let (first, last) = (sep(k0, need), sep(k0 + 1, need));
    if first < need || last < need {
        return false;
    }
    let end = pieces - spare(last).min(pieces);
    let mut p = 1 + spare(first);
    while p < end {
        let t = p as f64 / pieces as f64;
        let d = g.separation(
            &g.placed(a.0, at(a.1, a.2, t)),
            &g.placed(b.0, at(b.1, b.2, t)),
            need,
        );
        if d < need {
            return false;
        }
        p += 1 + spare(d);
    }
    true
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::instrument::Instrument;

    type Motion = (usize, [f64; 2], [f64; 2]);

    /// The eighths measured one by one, none skipped.
    fn every_piece(g: &Geometry, a: Motion, b: Motion) -> bool {
        let pieces = 8;
        let travel = (g.displacement(a.2) + g.displacement(b.2)) / pieces as f64;
        let need = travel / 2.0 + EPSILON_MM;
        (0..=pieces).all(|p| {
            let t = p as f64 / pieces as f64;
            let at = |x: Motion| g.placed(x.0, [x.1[0] + t * x.2[0], x.1[1] + t * x.2[1]]);
            g.separation(&at(a), &at(b), need) >= need
        })
    }

    /// Skipping the pieces a roomy neighbour vouches for never changes the verdict, over
    /// random one-segment motions of neighbouring FPUs within 3 mm of each other at both
    /// ends (seeded).
    #[test]
    fn skipped_pieces_never_change_the_verdict() {
        let b = Instrument::of(focal_plane::grid::moons_like().central(19)).unwrap();
        let g = &b.geometry;
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut safe, mut unsafe_) = (0, 0);
        while safe + unsafe_ < 5_000 {
            let i = rng.random_range(0..g.len());
            let j = g.reach[i][rng.random_range(0..g.reach[i].len())];
            let mut motion = |k: usize| -> Motion {
                let pos = [0, 1].map(|arm| {
                    let [lo, hi] = g.travel[k][arm];
                    rng.random_range(lo..=hi) as f64
                });
                let step = [0, 1].map(|_| {
                    let s = rng.random_range(62..=250) as f64;
                    if rng.random::<bool>() { s } else { -s }
                });
                (k, pos, step)
            };
            let (a, c) = (motion(i), motion(j));
            let end = |x: Motion| g.placed(x.0, [x.1[0] + x.2[0], x.1[1] + x.2[1]]);
            let ends = [(g.placed(i, a.1), g.placed(j, c.1)), (end(a), end(c))];
            // Only pairs close at both ends, where the eighths decide.
            if ends.iter().any(|e| g.separation(&e.0, &e.1, 3.0) >= 3.0) {
                continue;
            }
            let mut sep = |k: usize, need: f64| g.separation(&ends[k].0, &ends[k].1, need);
            let verdict = segment_safe(g, a, c, 0, &mut sep);
            assert_eq!(verdict, every_piece(g, a, c), "{a:?} against {c:?}");
            if verdict { safe += 1 } else { unsafe_ += 1 }
        }
        assert!(safe > 500 && unsafe_ > 500, "{safe} safe, {unsafe_} not");
    }
}
