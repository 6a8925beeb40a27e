//! The route search: one FPU's timed route against everyone else's fixed motion.
//!
//! Every search of a rescue stands on the same ground: the geometry, where every FPU
//! starts, and the segment limit. [`RouteSearch`] holds it, so that a search is asked with
//! only what changes between searches: the move searched against, the FPU and its end.
//!
//! A route is found in phases (`Attempt`), each tried only where the ones before found
//! nothing clear: each arm order straight in, then the way around the neighbours in
//! configuration space (`search`), each started at every segment of the move; then two
//! legs with a wait between; then a start after the rest of the move, which grows at its
//! end. Whether a route started at a given boundary keeps clear of the neighbours' tracks
//! is `clear`'s to judge.

use focal_plane::contact::Placed;

use crate::model::geometry::Geometry;
use crate::model::rules;
use crate::model::safety::{EPSILON_MM, Track};
use crate::model::waveform::{Move, Waveform, profile};
use crate::route::clear::Part;
use crate::route::search::{route_around, route_in_two_legs};

/// What every route search of one rescue shares: the geometry, where every FPU starts
/// (and rests where the move leaves it still) and the most segments a move may grow to.
#[derive(Clone, Copy)]
pub struct RouteSearch<'a> {
    /// The geometry.
    pub g: &'a Geometry,
    /// Every FPU's step counts at the start of the move.
    pub start: &'a [[i32; 2]],
    /// The most segments the move may have.
    pub max_segments: usize,
}

impl RouteSearch<'_> {
    /// The first clear route of FPU `s` from its start to `end` against the motion of
    /// everyone else in `mv`: each of its routes in turn, started first as `when` says.
    /// Without one, how often each neighbour (in the order of `g.reach[s]`) refused.
    pub fn find_route(
        &self,
        mv: &Move,
        s: usize,
        end: [i32; 2],
        when: Start,
    ) -> Result<Routed, Vec<usize>> {
        Attempt {
            search: *self,
            mv,
            s,
            end,
            refused: vec![0; self.g.reach[s].len()],
            others: None,
        }
        .run(when)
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

/// One FPU's search for a timed route to one end against one move, phase by phase: what
/// the phases share, and the refusals they count.
struct Attempt<'a> {
    search: RouteSearch<'a>,
    mv: &'a Move,
    s: usize,
    end: [i32; 2],
    /// How often each neighbour (in the order of `g.reach[s]`) refused.
    refused: Vec<usize>,
    /// The neighbours' tracks for the move length last asked for (see [`Attempt::tracks`]).
    others: Option<(usize, Vec<Track>)>,
}

impl Attempt<'_> {
    /// The phases in turn: straight, around, in two legs, after the rest.
    fn run(mut self, when: Start) -> Result<Routed, Vec<usize>> {
        let g = self.search.g;
        // Every route ends resting on `end` while the neighbours rest on theirs: where one
        // of those covers it, no route can work.
        let on_end = pose(g, self.s, self.end);
        for (k, there) in self.standing(true).iter().enumerate() {
            if !apart(g, &on_end, there) {
                self.refused[k] += 1;
                return Err(self.refused);
            }
        }
        // Each arm order straight there, then — only where none of them is clear — the
        // way around the neighbours.
        let mut candidates = straight(g, self.search.start[self.s], self.end);
        if let Some(w) = self.first_within_the_move(&candidates, when) {
            return Ok(Routed::leading(w));
        }
        if let Some(w) = self.around()
            && !candidates.contains(&w)
        {
            candidates.push(w);
            if let Some(w) = self.first_within_the_move(&candidates[candidates.len() - 1..], when) {
                return Ok(Routed::leading(w));
            }
        }
        if let Some(w) = self.in_two_legs() {
            return Ok(Routed::leading(w));
        }
        match self.after_the_rest(&candidates) {
            Some(r) => Ok(r),
            None => Err(self.refused),
        }
    }

    /// The neighbours' tracks for a move of `total` segments: a route longer than the
    /// move makes it longer, everyone else waiting at the start.
    fn tracks(&self, total: usize) -> Vec<Track> {
        let (g, start, mv) = (self.search.g, self.search.start, self.mv);
        let len = mv.segments();
        g.reach[self.s]
            .iter()
            .map(|&j| {
                let mut w = vec![[0, 0]; total - len];
                w.extend_from_slice(&mv.waveforms[j]);
                Track::new(g, j, start[j], &w)
            })
            .collect()
    }

    /// Makes [`Attempt::others`] the tracks for `total` segments, built again only where
    /// the last ones were for another length.
    fn keep_tracks_for(&mut self, total: usize) {
        if self.others.as_ref().is_none_or(|(t, _)| *t != total) {
            self.others = Some((total, self.tracks(total)));
        }
    }

    /// The first of `routes` that is clear at some start within the move (or the longer
    /// move it makes), started first as `when` says.
    fn first_within_the_move(&mut self, routes: &[Waveform], when: Start) -> Option<Waveform> {
        let (g, s, from) = (self.search.g, self.s, self.search.start[self.s]);
        let len = self.mv.segments();
        for r in routes {
            if r.len() > self.search.max_segments {
                continue;
            }
            let total = len.max(r.len());
            self.keep_tracks_for(total);
            let (_, others) = self.others.as_ref().expect("just kept");
            let delays = 0..=total - r.len();
            let delays: Box<dyn Iterator<Item = usize>> = match when {
                Start::Latest => Box::new(delays.rev()),
                Start::Earliest => Box::new(delays),
            };
            let mut part = Part::new(g, others, Track::new(g, s, from, r), total);
            if let Some(delay) = part.first_clear(delays, &mut self.refused) {
                return Some(started_at(r, delay, total));
            }
        }
        None
    }

    /// FPU `s`'s shortest way from its start to `end` around its neighbours standing at
    /// their starts and at their ends (a search: asked only where no straight route is
    /// clear).
    fn around(&self) -> Option<Waveform> {
        let (g, s, from) = (self.search.g, self.s, self.search.start[self.s]);
        // Around both at once: clear whenever each neighbour stands at its start or its
        // end, which is most of the time. (Around either alone adds almost nothing.) A
        // neighbour's pose that covers the FPU's own start or end is left out: it must
        // have left before the FPU arrives, or arrive after it leaves, which the timed
        // check judges.
        let (here, there) = (pose(g, s, from), pose(g, s, self.end));
        let obstacles: Vec<Placed> = self
            .standing(false)
            .into_iter()
            .chain(self.standing(true))
            .filter(|o| apart(g, &here, o) && apart(g, &there, o))
            .collect();
        route_around(g, s, from, self.end, obstacles)
    }

    /// FPU `s`'s neighbours (in the order of `g.reach[s]`) where they stand before the
    /// move, or after it.
    fn standing(&self, after: bool) -> Vec<Placed> {
        let (g, start) = (self.search.g, self.search.start);
        g.reach[self.s]
            .iter()
            .map(|&j| {
                let at = if after {
                    end_of(start[j], &self.mv.waveforms[j])
                } else {
                    start[j]
                };
                pose(g, j, at)
            })
            .collect()
    }

    /// A route in two legs with a wait between them (`search::route_in_two_legs`): the
    /// first leg as early as it is clear, the second as soon after it as it is clear and
    /// the wait between is too.
    fn in_two_legs(&mut self) -> Option<Waveform> {
        let (g, s, from) = (self.search.g, self.s, self.search.start[self.s]);
        let here = pose(g, s, from);
        let early: Vec<Placed> = self
            .standing(false)
            .into_iter()
            .filter(|o| apart(g, &here, o))
            .collect();
        let late = self.standing(true);
        let [w1, w2] = route_in_two_legs(g, s, from, self.end, [early, late])?;
        let (l1, l2) = (w1.len(), w2.len());
        if l1 + l2 > self.search.max_segments {
            return None;
        }
        let total = self.mv.segments().max(l1 + l2);
        let others = self.tracks(total);
        let wait_at = end_of(from, &w1);
        let refused = &mut self.refused;
        // Each part judged on its own boundaries: leg 1 from the start of the move to its
        // arrival, the wait, leg 2 from its departure to the end of the move.
        let [mut leg1, mut wait, mut leg2] = [(from, &w1[..]), (wait_at, &[]), (wait_at, &w2[..])]
            .map(|(at, w)| Part::new(g, &others, Track::new(g, s, at, w), total));
        let leaves: Vec<bool> = (0..=total)
            .map(|t2| t2 + l2 <= total && t2 >= l1 && leg2.clear(t2, t2..=total, refused))
            .collect();
        for d1 in 0..=total - l1 - l2 {
            let arrive = d1 + l1;
            if !(arrive..=total - l2).any(|t| leaves[t]) {
                break; // nor for any later first leg
            }
            if !leg1.clear(d1, 0..=arrive, refused) {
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
                if wait.clear(arrive, arrive..=t2, refused) {
                    return Some(w);
                }
                break;
            }
        }
        None
    }

    /// A route that finishes after the rest of the move has: the move grows at its end (up
    /// to `max_segments`), where everyone else rests on their ends, and the route starts as
    /// late as it can, so that it overlaps the others' motion as little as it must. Only
    /// starts the move's own length does not allow are tried.
    fn after_the_rest(&mut self, candidates: &[Waveform]) -> Option<Routed> {
        let (g, s, from) = (self.search.g, self.s, self.search.start[self.s]);
        let len = self.mv.segments();
        self.keep_tracks_for(len);
        let (_, others) = self.others.as_ref().expect("just kept");
        for r in candidates {
            let total = (len + r.len()).min(self.search.max_segments);
            if r.len() > total || total <= len {
                continue;
            }
            // Starts the move's own length allows were tried already.
            let first_new = (len + 1).saturating_sub(r.len());
            let delays = (first_new..=total - r.len()).rev();
            let mut part = Part::new(g, others, Track::new(g, s, from, r), total);
            if let Some(delay) = part.first_clear(delays, &mut self.refused) {
                return Some(Routed {
                    waveform: started_at(r, delay, total),
                    trail: total - len,
                });
            }
        }
        None
    }
}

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

/// An FPU's routes from `from` to `end` straight there, one per arm order.
fn straight(g: &Geometry, from: [i32; 2], end: [i32; 2]) -> Vec<Waveform> {
    [Order::Together, Order::AlphaFirst, Order::BetaFirst]
        .into_iter()
        .map(|o| route(g, from, end, o))
        .collect()
}

/// Route `r` in a move of `total` segments, started at segment `delay`.
fn started_at(r: &[[i32; 2]], delay: usize, total: usize) -> Waveform {
    let mut w: Waveform = vec![[0, 0]; total];
    w[delay..delay + r.len()].copy_from_slice(r);
    w
}

/// FPU `i` placed at step counts `at`.
fn pose(g: &Geometry, i: usize, at: [i32; 2]) -> Placed {
    g.placed(i, [at[0] as f64, at[1] as f64])
}

/// Whether two placed FPUs are apart (by more than the rounding margin).
fn apart(g: &Geometry, a: &Placed, b: &Placed) -> bool {
    g.separation(a, b, EPSILON_MM) >= EPSILON_MM
}

/// Where an FPU at `at` ends after running `steps`.
pub fn end_of(at: [i32; 2], steps: &[[i32; 2]]) -> [i32; 2] {
    steps.iter().fold(at, |p, s| [p[0] + s[0], p[1] + s[1]])
}
