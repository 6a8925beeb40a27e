//! Whether one FPU's route, started at a given boundary of the move, keeps clear of its
//! neighbours' tracks.
//!
//! A timed search asks this of the same route at many starts, and whatever the start,
//! boundary k of the move places the FPU at the route's boundary k − start: so each pair
//! of placements (route boundary, neighbour's boundary) is measured once, for all starts,
//! and only for the neighbours asked.

use std::ops::RangeInclusive;

use crate::model::geometry::Geometry;
use crate::model::safety::{Track, pair_safe_between};

/// One route (or one part of a route in legs) judged against the neighbours' tracks in a
/// move of `total` segments, whatever its start.
pub struct Part<'a> {
    g: &'a Geometry,
    /// The neighbours' tracks.
    others: &'a [Track],
    /// The route started at the first boundary.
    base: Track,
    /// Per neighbour: the separations measured so far.
    memo: Vec<Option<Memo>>,
    total: usize,
}

impl<'a> Part<'a> {
    /// `base` (the route from the start of the move) against `others` in a move of `total`
    /// segments.
    pub fn new(g: &'a Geometry, others: &'a [Track], base: Track, total: usize) -> Part<'a> {
        Part {
            g,
            others,
            base,
            memo: others.iter().map(|_| None).collect(),
            total,
        }
    }

    /// The first of `delays` where the route keeps clear of every neighbour over the whole
    /// move; a refusal is counted into `refused` for the first neighbour in the way, which
    /// is asked first at the next start.
    pub fn first_clear(
        &mut self,
        delays: impl Iterator<Item = usize>,
        refused: &mut [usize],
    ) -> Option<usize> {
        let mut ask: Vec<usize> = (0..self.others.len()).collect();
        for delay in delays {
            let own = self.base.delayed(delay, self.total);
            let blocked = ask.iter().position(|&k| {
                let whole = 0..=own.segments().max(self.others[k].segments());
                !self.keeps_clear(k, &own, delay, whole)
            });
            match blocked {
                None => return Some(delay),
                Some(p) => {
                    refused[ask[p]] += 1;
                    ask[..=p].rotate_right(1);
                }
            }
        }
        None
    }

    /// Whether the route, started at boundary `at`, keeps clear of every neighbour over
    /// the boundaries `span`; a refusal is counted into `refused` for the first neighbour
    /// in the way.
    pub fn clear(&mut self, at: usize, span: RangeInclusive<usize>, refused: &mut [usize]) -> bool {
        let own = self.base.delayed(at, self.total);
        let blocked =
            (0..self.others.len()).find(|&k| !self.keeps_clear(k, &own, at, span.clone()));
        match blocked {
            None => true,
            Some(k) => {
                refused[k] += 1;
                false
            }
        }
    }

    /// Whether `own` (the route started at boundary `at`) keeps clear of neighbour `k`
    /// over the boundaries `span`, with each separation measured at most once.
    fn keeps_clear(
        &mut self,
        k: usize,
        own: &Track,
        at: usize,
        span: RangeInclusive<usize>,
    ) -> bool {
        let (g, base, other) = (self.g, &self.base, &self.others[k]);
        let len = base.segments();
        let memo = self.memo[k].get_or_insert_with(|| Memo::new(len, self.total));
        let (k0, k1) = span.into_inner();
        pair_safe_between(g, own, other, k0, k1, &mut |b: usize, need: f64| {
            let m = b.saturating_sub(at).min(len);
            memo.separation(m, b, need, || {
                g.separation(base.placed(m), other.placed(b), need)
            })
        })
    }
}

/// Separations of one FPU's route placements (by route boundary) from one neighbour's
/// (by move boundary), each measured once and kept with the `need` it was measured for.
struct Memo {
    width: usize,
    seen: Vec<(f64, f64)>,
}

impl Memo {
    fn new(route: usize, total: usize) -> Memo {
        Memo {
            width: total + 1,
            seen: vec![(f64::NAN, 0.0); (route + 1) * (total + 1)],
        }
    }

    /// The separation at route boundary `m` and move boundary `k`: exact below `need`;
    /// `measure` measures it where what is known does not tell.
    fn separation(&mut self, m: usize, k: usize, need: f64, measure: impl FnOnce() -> f64) -> f64 {
        let slot = &mut self.seen[m * self.width + k.min(self.width - 1)];
        let (d, asked) = *slot;
        // Known: exact when it was below what was asked, else at least that.
        if !d.is_nan() && (d < asked || d >= need) {
            return d;
        }
        let d = measure();
        *slot = (d, need);
        d
    }
}
