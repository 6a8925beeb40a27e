//! Timed routes of one FPU against everyone else's fixed motion: the candidate routes
//! (each arm order straight in, around the neighbours in configuration space, in two legs
//! with a wait between), each started at every segment of the move — or later, after the
//! rest of the move, which then grows at its end — judged by the pair test against each
//! neighbour's track, with every pair of placements measured once.

use focal_plane::contact::Placed;

use crate::model::geometry::Geometry;
use crate::model::rules;
use crate::model::safety::{EPSILON_MM, Track, pair_safe_between, pair_safe_with};
use crate::model::waveform::{Move, Waveform, profile};
use crate::route::search::{route_around, route_in_two_legs};

/// The orders in which an FPU's arms may run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Order {
    /// Both at once, finishing together.
    Together,
    /// Alpha to its target, then beta.
    AlphaFirst,
    /// Beta to its target, then alpha.
    BetaFirst,
}

/// One arm order's waveform from `from` to `to`, without leading pauses.
fn route(g: &Geometry, from: [i32; 2], to: [i32; 2], order: Order) -> Waveform {
    let one_then_other = |first: usize| -> Waveform {
        let mut w = Waveform::new();
        for arm in [first, 1 - first] {
            for x in profile(to[arm] - from[arm], &g.limits) {
                let mut seg = [0, 0];
                seg[arm] = x;
                w.push(seg);
            }
        }
        w
    };
    match order {
        Order::Together => Move::direct(&[from], &[to], &g.limits)
            .waveforms
            .swap_remove(0),
        Order::AlphaFirst => one_then_other(0),
        Order::BetaFirst => one_then_other(1),
    }
}

/// Which start of a route is tried first.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// As late as possible: waiting at the start, where there is room.
    Latest,
    /// As early as possible: clearing the way for a neighbour.
    Earliest,
}

/// FPU `s`'s routes from its start to `end` straight there, one per arm order.
fn straight(g: &Geometry, from: [i32; 2], end: [i32; 2]) -> Vec<Waveform> {
    [Order::Together, Order::AlphaFirst, Order::BetaFirst]
        .into_iter()
        .map(|o| route(g, from, end, o))
        .collect()
}

/// FPU `s`'s shortest way from its start to `end` around its neighbours standing at their
/// starts and at their ends (a search: asked only where no straight route is clear).
fn around(
    g: &Geometry,
    start: &[[i32; 2]],
    mv: &Move,
    s: usize,
    end: [i32; 2],
) -> Option<Waveform> {
    // Around both at once: clear whenever each neighbour stands at its start or its end,
    // which is most of the time. (Around either alone adds almost nothing.) A neighbour's
    // pose that covers the FPU's own start or end is left out: it must have left before
    // the FPU arrives, or arrive after it leaves, which the timed check judges.
    let (here, there) = (pose(g, s, start[s]), pose(g, s, end));
    let obstacles: Vec<Placed> = standing(g, start, mv, s, false)
        .into_iter()
        .chain(standing(g, start, mv, s, true))
        .filter(|o| apart(g, &here, o) && apart(g, &there, o))
        .collect();
    route_around(g, s, start[s], end, obstacles)
}

/// FPU `i` placed at step counts `at`.
fn pose(g: &Geometry, i: usize, at: [i32; 2]) -> Placed {
    g.placed(i, [at[0] as f64, at[1] as f64])
}

/// FPU `s`'s neighbours (in the order of `g.reach[s]`) where they stand before `mv`, or
/// after it.
fn standing(g: &Geometry, start: &[[i32; 2]], mv: &Move, s: usize, after: bool) -> Vec<Placed> {
    g.reach[s]
        .iter()
        .map(|&j| {
            let at = if after {
                end_of(start[j], &mv.waveforms[j])
            } else {
                start[j]
            };
            pose(g, j, at)
        })
        .collect()
}

/// Whether two placed FPUs are apart (by more than the rounding margin).
fn apart(g: &Geometry, a: &Placed, b: &Placed) -> bool {
    g.separation(a, b, EPSILON_MM) >= EPSILON_MM
}

/// The first clear route of FPU `s` from its start to `end`: each of its routes in turn,
/// started first as `when` says. Without one, how often each neighbour (in the order
/// of `g.reach[s]`) refused.
pub fn find_route(
    g: &Geometry,
    start: &[[i32; 2]],
    mv: &Move,
    s: usize,
    end: [i32; 2],
    max_segments: usize,
    when: Start,
) -> Result<Routed, Vec<usize>> {
    let len = mv.segments();
    let mut refused = vec![0; g.reach[s].len()];
    // Every route ends resting on `end` while the neighbours rest on theirs: where one of
    // those covers it, no route can work.
    let on_end = pose(g, s, end);
    for (k, there) in standing(g, start, mv, s, true).iter().enumerate() {
        if !apart(g, &on_end, there) {
            refused[k] += 1;
            return Err(refused);
        }
    }
    // The neighbours' tracks, for a move of `total` segments: a route longer than the move
    // makes it longer, everyone else waiting at the start.
    let tracks = |total: usize| -> Vec<Track> {
        g.reach[s]
            .iter()
            .map(|&j| {
                let mut w = vec![[0, 0]; total - len];
                w.extend_from_slice(&mv.waveforms[j]);
                Track::new(g, j, start[j], &w)
            })
            .collect()
    };
    let mut others: (usize, Vec<Track>) = (len, tracks(len));
    // Each arm order straight there, then — only where none of them is clear — the way
    // around the neighbours.
    let mut candidates = straight(g, start[s], end);
    let mut searched = false;
    let mut next = 0;
    loop {
        if next == candidates.len() {
            if searched {
                break;
            }
            searched = true;
            if let Some(w) = around(g, start, mv, s, end)
                && !candidates.contains(&w)
            {
                candidates.push(w);
            }
            continue;
        }
        let r = &candidates[next];
        next += 1;
        if r.len() > max_segments {
            continue;
        }
        let total = len.max(r.len());
        if others.0 != total {
            others = (total, tracks(total));
        }
        let others = &others.1;
        let delays = 0..=total - r.len();
        let delays: Box<dyn Iterator<Item = usize>> = match when {
            Start::Latest => Box::new(delays.rev()),
            Start::Earliest => Box::new(delays),
        };
        if let Some(w) = first_clear_start(g, s, start[s], r, others, total, delays, &mut refused) {
            return Ok(Routed::leading(w));
        }
    }
    if let Some(w) = in_two_legs(g, start, mv, s, end, max_segments, &tracks, &mut refused) {
        return Ok(Routed::leading(w));
    }
    let others = if others.0 == len {
        others.1
    } else {
        tracks(len)
    };
    match after_the_rest(
        g,
        start,
        mv,
        s,
        &candidates,
        max_segments,
        &others,
        &mut refused,
    ) {
        Some(r) => Ok(r),
        None => Err(refused),
    }
}

/// A timed route, and how the rest of the move is padded to its length: where the route
/// is longer, the others wait at their starts, unless they rest `trail` segments at their
/// ends.
#[derive(Debug, Clone, PartialEq)]
pub struct Routed {
    /// The FPU's waveform over the whole, possibly longer, move.
    pub waveform: Waveform,
    /// Segments added at the end, where the others rest.
    pub trail: usize,
}

impl Routed {
    /// A waveform the others are padded to at the start.
    fn leading(waveform: Waveform) -> Routed {
        Routed { waveform, trail: 0 }
    }
}

/// A route that finishes after the rest of the move has: the move grows at its end (up to
/// `max_segments`), where everyone else rests on their ends, and the route starts as late
/// as it can, so that it overlaps the others' motion as little as it must. Only starts the
/// move's own length does not allow are tried.
#[allow(clippy::too_many_arguments)]
fn after_the_rest(
    g: &Geometry,
    start: &[[i32; 2]],
    mv: &Move,
    s: usize,
    candidates: &[Waveform],
    max_segments: usize,
    others: &[Track],
    refused: &mut [usize],
) -> Option<Routed> {
    let len = mv.segments();
    for r in candidates {
        let total = (len + r.len()).min(max_segments);
        if r.len() > total || total <= len {
            continue;
        }
        // Starts the move's own length allows were tried already.
        let first_new = (len + 1).saturating_sub(r.len());
        let delays = (first_new..=total - r.len()).rev();
        if let Some(w) = first_clear_start(g, s, start[s], r, others, total, delays, refused) {
            return Some(Routed {
                waveform: w,
                trail: total - len,
            });
        }
    }
    None
}

/// FPU `s`'s route `r` from `from` in a move of `total` segments, started at the first of
/// `delays` where it keeps clear of every neighbour's track; a refusal is counted for the
/// first neighbour in the way, which is asked first at the next start. Whatever the delay,
/// boundary k places the FPU at the route's boundary k − delay: each pair of placements is
/// measured once, for all delays (and only for the neighbours asked).
#[allow(clippy::too_many_arguments)]
fn first_clear_start(
    g: &Geometry,
    s: usize,
    from: [i32; 2],
    r: &[[i32; 2]],
    others: &[Track],
    total: usize,
    delays: impl Iterator<Item = usize>,
    refused: &mut [usize],
) -> Option<Waveform> {
    let base = Track::new(g, s, from, r);
    let mut memo: Vec<Option<Memo>> = others.iter().map(|_| None).collect();
    let mut ask: Vec<usize> = (0..others.len()).collect();
    for delay in delays {
        let own = base.delayed(delay, total);
        let blocked = ask.iter().position(|&k| {
            let other = &others[k];
            let memo = memo[k].get_or_insert_with(|| Memo::new(r.len(), total));
            !pair_safe_with(g, &own, other, &mut |b: usize, need: f64| {
                let m = b.saturating_sub(delay).min(r.len());
                memo.separation(m, b, need, || (base.placed(m), other.placed(b)), g)
            })
        });
        match blocked {
            None => {
                let mut w: Waveform = vec![[0, 0]; total];
                w[delay..delay + r.len()].copy_from_slice(r);
                return Some(w);
            }
            Some(p) => {
                refused[ask[p]] += 1;
                ask[..=p].rotate_right(1);
            }
        }
    }
    None
}

/// A route in two legs with a wait between them (`routes::route_in_two_legs`): the first
/// leg as early as it is clear, the second as soon after it as it is clear and the wait
/// between is too. Refusals are counted into `refused`.
#[allow(clippy::too_many_arguments)]
fn in_two_legs(
    g: &Geometry,
    start: &[[i32; 2]],
    mv: &Move,
    s: usize,
    end: [i32; 2],
    max_segments: usize,
    tracks: &impl Fn(usize) -> Vec<Track>,
    refused: &mut [usize],
) -> Option<Waveform> {
    let here = pose(g, s, start[s]);
    let early: Vec<Placed> = standing(g, start, mv, s, false)
        .into_iter()
        .filter(|o| apart(g, &here, o))
        .collect();
    let late = standing(g, start, mv, s, true);
    let [w1, w2] = route_in_two_legs(g, s, start[s], end, early, late)?;
    let (l1, l2) = (w1.len(), w2.len());
    if l1 + l2 > max_segments {
        return None;
    }
    let total = mv.segments().max(l1 + l2);
    let others = tracks(total);
    let wait_at = end_of(start[s], &w1);
    // Each part judged on its own boundaries: leg 1 from the start of the move to its
    // arrival, the wait, leg 2 from its departure to the end of the move.
    let mut parts = [
        Part::new(g, s, start[s], &w1, total, others.len()),
        Part::new(g, s, wait_at, &[], total, others.len()),
        Part::new(g, s, wait_at, &w2, total, others.len()),
    ];
    let leaves: Vec<bool> = (0..=total)
        .map(|t2| {
            t2 + l2 <= total && t2 >= l1 && parts[2].clear(g, &others, t2, t2, total, refused)
        })
        .collect();
    for d1 in 0..=total - l1 - l2 {
        let arrive = d1 + l1;
        if !(arrive..=total - l2).any(|t| leaves[t]) {
            break; // nor for any later first leg
        }
        if !parts[0].clear(g, &others, d1, 0, arrive, refused) {
            continue;
        }
        // The shortest wait first (a longer one holds it); none at all only where the
        // legs do not run into one move of one arm.
        for t2 in (arrive..=total - l2).filter(|&t| leaves[t]) {
            let mut w: Waveform = vec![[0, 0]; total];
            w[d1..arrive].copy_from_slice(&w1);
            w[t2..t2 + l2].copy_from_slice(&w2);
            if t2 == arrive && rules::check(&w, &g.limits).is_err() {
                continue;
            }
            if parts[1].clear(g, &others, arrive, arrive, t2, refused) {
                return Some(w);
            }
            break;
        }
    }
    None
}

/// One part of a route in legs, judged against the neighbours' tracks over a span of
/// boundaries, whatever its start, with each pair of placements measured once.
struct Part {
    base: Track,
    memo: Vec<Option<Memo>>,
    total: usize,
}

impl Part {
    fn new(g: &Geometry, s: usize, from: [i32; 2], w: &[[i32; 2]], total: usize, n: usize) -> Part {
        Part {
            base: Track::new(g, s, from, w),
            memo: (0..n).map(|_| None).collect(),
            total,
        }
    }

    /// Whether the part, started at boundary `at`, keeps clear of every neighbour over
    /// boundaries `k0..=k1`; a refusal is counted for the first neighbour in the way.
    fn clear(
        &mut self,
        g: &Geometry,
        others: &[Track],
        at: usize,
        k0: usize,
        k1: usize,
        refused: &mut [usize],
    ) -> bool {
        let len = self.base.segments();
        let own = self.base.delayed(at, self.total);
        for (k, other) in others.iter().enumerate() {
            let base = &self.base;
            let memo = self.memo[k].get_or_insert_with(|| Memo::new(len, self.total));
            let ok = pair_safe_between(g, &own, other, k0, k1, &mut |b: usize, need: f64| {
                let m = b.saturating_sub(at).min(len);
                memo.separation(m, b, need, || (base.placed(m), other.placed(b)), g)
            });
            if !ok {
                refused[k] += 1;
                return false;
            }
        }
        true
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

    /// The separation at route boundary `m` and move boundary `k`: exact below `need`.
    fn separation<'a>(
        &mut self,
        m: usize,
        k: usize,
        need: f64,
        placed: impl FnOnce() -> (&'a Placed, &'a Placed),
        g: &Geometry,
    ) -> f64 {
        let slot = &mut self.seen[m * self.width + k.min(self.width - 1)];
        let (d, asked) = *slot;
        // Known: exact when it was below what was asked, else at least that.
        if !d.is_nan() && (d < asked || d >= need) {
            return d;
        }
        let (a, b) = placed();
        let d = g.separation(a, b, need);
        *slot = (d, need);
        d
    }
}

pub fn end_of(at: [i32; 2], steps: &[[i32; 2]]) -> [i32; 2] {
    steps.iter().fold(at, |p, s| [p[0] + s[0], p[1] + s[1]])
}
