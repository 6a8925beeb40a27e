//! Rescue: a last pass over the FPUs a planner left short of their targets.
//!
//! The reactive planners decide segment by segment and can miss the one moment a route
//! is open: an FPU waits for a neighbour that leaves too late, or both arms moving at once
//! sweep where one after the other would pass. With every other FPU's planned motion held
//! fixed, each stranded FPU searches its own timed route from where it rests to its
//! target (`timed`). Where none is clear, a neighbour in the way is routed again with it —
//! after it, before it, onto its own target if it is stranded too, or aside if it stands
//! where it started and may move. Nothing else changes, so nothing that was safe becomes
//! unsafe, and the independent verification still judges the result.
//!
//! The passes and the detours are the methods of one `Rescue`, which holds what they
//! share: the route search (`timed`) they all ask, and which FPUs may step aside.

use std::sync::OnceLock;

use focal_plane::kinematics::{ALPHA_STEPS_PER_DEGREE, BETA_STEPS_PER_DEGREE};
use rayon::prelude::*;

use crate::model::geometry::Geometry;
use crate::model::waveform::Move;
use crate::route::timed::{RouteSearch, Routed, Start, end_of};

/// An FPU left short of its target: where it may end (step counts of its target, in order
/// of preference: one per beta parity it may use).
#[derive(Debug, Clone, PartialEq)]
pub struct Stranded {
    /// Layout index.
    pub fpu: usize,
    /// Its target's step counts, preferred first.
    pub ends: Vec<[i32; 2]>,
}

/// Tries to bring each FPU of `stranded` (resting at `start` throughout `mv`) to its
/// target within `max_segments`, against the motion of every other FPU in `mv`, which may
/// grow by leading pauses for all, up to `max_segments`; where no route is clear, a
/// neighbour in the way may be routed again with it, or — if it stands where it started
/// and is `movable` (not locked or broken) — step aside. Returns the FPUs rescued and the
/// ends they reach, in the order of `stranded` within each pass; the result does not
/// depend on the number of threads.
pub fn rescue(
    g: &Geometry,
    start: &[[i32; 2]],
    mv: &mut Move,
    stranded: &[Stranded],
    movable: &[bool],
    max_segments: usize,
) -> Vec<(usize, [i32; 2])> {
    let routes = RouteSearch {
        g,
        start,
        max_segments,
    };
    Rescue { routes, movable }.run(mv, stranded)
}

/// One rescue: the route search every one of its searches uses, and which FPUs may step
/// aside for a stranded neighbour (not locked or broken).
struct Rescue<'a> {
    routes: RouteSearch<'a>,
    movable: &'a [bool],
}

/// A route and the end it reaches, or how often each neighbour refused.
type Found = Result<(Routed, [i32; 2]), Vec<usize>>;

/// Neighbours asked to make way for one stranded FPU (those that refused it most).
const DETOURS: usize = 3;

/// What a detour changed: the end the stranded FPU reaches, the neighbour routed again,
/// the end that neighbour reaches and what that end is.
struct Detoured {
    end: [i32; 2],
    neighbour: usize,
    neighbour_end: [i32; 2],
    then: Then,
}

/// One way of routing a neighbour again with a stranded FPU.
#[derive(Debug, Clone, Copy)]
struct Pairing {
    neighbour: usize,
    /// Index of the move without the neighbour's motion.
    without: usize,
    neighbour_end: [i32; 2],
    then: Then,
    /// The stranded FPU's end.
    end: [i32; 2],
    /// Which of the two is routed first.
    first: usize,
}

/// Where a neighbour routed again with a stranded FPU ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Then {
    /// Where it ended before.
    AsBefore,
    /// On its own target: it was stranded too, and is rescued with it.
    OnTarget,
    /// Aside, clear of the stranded FPU's way: it had nowhere to go.
    Aside,
}

impl Rescue<'_> {
    /// The rescue's passes (see [`rescue`]).
    fn run(&self, mv: &mut Move, stranded: &[Stranded]) -> Vec<(usize, [i32; 2])> {
        let g = self.routes.g;
        let mut rescued: Vec<(usize, [i32; 2])> = Vec::new();
        let mut done = vec![false; g.len()];
        let mut by_fpu: Vec<Option<&Stranded>> = vec![None; g.len()];
        for st in stranded {
            by_fpu[st.fpu] = Some(st);
        }
        // A stranded FPU may rest on another one's target, so it is tried again once a
        // neighbour has been rescued, until a pass rescues no one.
        let mut changed = vec![true; g.len()];
        loop {
            let news = |s: usize| changed[s] || g.reach[s].iter().any(|&j| changed[j]);
            let tries: Vec<&Stranded> = stranded
                .iter()
                .filter(|st| !done[st.fpu] && news(st.fpu))
                .collect();
            // Searched side by side against the move as it stands; taken in order, and
            // searched again where an earlier one of this pass has moved a neighbour.
            let searched_len = mv.segments();
            let found: Vec<Found> = tries
                .par_iter()
                .map(|st| self.first_route(mv, st))
                .collect();
            let mut now = vec![false; g.len()];
            for (st, f) in tries.iter().zip(found) {
                let s = st.fpu;
                if done[s] {
                    continue; // rescued with a neighbour's detour
                }
                // Stale where a neighbour has moved since, or the move has grown.
                let stale = g.reach[s].iter().any(|&j| now[j]) || mv.segments() != searched_len;
                let f = if stale { self.first_route(mv, st) } else { f };
                let pending: Vec<Option<&Stranded>> = (0..g.len())
                    .map(|j| by_fpu[j].filter(|_| !done[j]))
                    .collect();
                match f {
                    Ok((w, end)) => {
                        place(mv, s, w);
                        rescued.push((s, end));
                    }
                    Err(refusals) => {
                        let Some(d) = self.detour(mv, st, &pending, &refusals) else {
                            continue;
                        };
                        rescued.push((s, d.end));
                        let j = d.neighbour;
                        if d.then == Then::OnTarget {
                            rescued.push((j, d.neighbour_end));
                            done[j] = true;
                        }
                        now[j] = true;
                    }
                }
                done[s] = true;
                now[s] = true;
            }
            if !now.contains(&true) {
                return rescued;
            }
            changed = now;
        }
    }

    /// The first clear route of FPU `st.fpu` to one of its ends.
    fn first_route(&self, mv: &Move, st: &Stranded) -> Found {
        let mut refusals = vec![0; self.routes.g.reach[st.fpu].len()];
        for &end in &st.ends {
            match self.routes.find_route(mv, st.fpu, end, Start::Latest) {
                Ok(w) => return Ok((w, end)),
                Err(r) => refusals.iter_mut().zip(r).for_each(|(a, b)| *a += b),
            }
        }
        Err(refusals)
    }

    /// Where no route is clear, a neighbour that refused it is routed again with it: after
    /// it (making way), or before it, as early as it can (leaving room it would cover). The
    /// neighbour must reach its own end again, or — where it is stranded too (`pending`) —
    /// one of its target's ends, so that both are rescued together.
    fn detour(
        &self,
        mv: &mut Move,
        st: &Stranded,
        pending: &[Option<&Stranded>],
        refusals: &[usize],
    ) -> Option<Detoured> {
        let (tries, cleared) = self.pairings(mv, st, pending, refusals);
        let (d, trial) = self.first_pairing(st.fpu, &tries, &cleared)?;
        *mv = trial;
        Some(d)
    }

    /// Every way of routing a neighbour that refused `st` most again with it, in the order
    /// preferred, and the moves without each such neighbour's motion that they refer to.
    fn pairings(
        &self,
        mv: &Move,
        st: &Stranded,
        pending: &[Option<&Stranded>],
        refusals: &[usize],
    ) -> (Vec<Pairing>, Vec<Move>) {
        let (g, start, s) = (self.routes.g, self.routes.start, st.fpu);
        let mut blockers: Vec<(usize, usize)> = g.reach[s]
            .iter()
            .copied()
            .zip(refusals.iter().copied())
            .filter(|&(_, r)| r > 0)
            .collect();
        blockers.sort_by_key(|&(j, r)| (std::cmp::Reverse(r), j));
        let mut tries: Vec<Pairing> = Vec::new();
        let mut cleared: Vec<Move> = Vec::new();
        for &(j, _) in blockers.iter().take(DETOURS) {
            let own = end_of(start[j], &mv.waveforms[j]);
            // Where the neighbour may end.
            let mut ends: Vec<([i32; 2], Then)> = match pending[j] {
                Some(other) if own == start[j] => {
                    other.ends.iter().map(|&e| (e, Then::OnTarget)).collect()
                }
                _ if own == start[j] => Vec::new(),
                _ => vec![(own, Then::AsBefore)],
            };
            // A neighbour left standing where it started (without a target, or stranded
            // too) may step aside first, and stay there.
            if own == start[j] && self.movable[j] {
                ends.extend(asides(g, j, own).into_iter().map(|e| (e, Then::Aside)));
            }
            if ends.is_empty() {
                continue;
            }
            let mut without = mv.clone();
            without.waveforms[j].iter_mut().for_each(|x| *x = [0, 0]);
            cleared.push(without);
            for &end in &st.ends {
                for &(neighbour_end, then) in &ends {
                    let orders: &[usize] = if then == Then::Aside { &[j] } else { &[s, j] };
                    for &first in orders {
                        tries.push(Pairing {
                            neighbour: j,
                            without: cleared.len() - 1,
                            neighbour_end,
                            then,
                            end,
                            first,
                        });
                    }
                }
            }
        }
        (tries, cleared)
    }

    /// The first of `tries` (for stranded FPU `s`) in which both routes are clear, and the
    /// move it makes. Tried side by side; the first in order that works is taken, so the
    /// result does not depend on the number of threads.
    fn first_pairing(
        &self,
        s: usize,
        tries: &[Pairing],
        cleared: &[Move],
    ) -> Option<(Detoured, Move)> {
        // Tries that share their first route (the same FPU to the same end against the
        // same move, started the same way) search it once.
        let mut firsts: Vec<(usize, usize, [i32; 2])> = Vec::new();
        let first_leg: Vec<usize> = tries
            .iter()
            .map(|p| {
                let (a, a_end) = if p.first == s {
                    (s, p.end)
                } else {
                    (p.neighbour, p.neighbour_end)
                };
                let key = (p.without, a, a_end);
                firsts.iter().position(|&k| k == key).unwrap_or_else(|| {
                    firsts.push(key);
                    firsts.len() - 1
                })
            })
            .collect();
        let searched: Vec<OnceLock<Option<Routed>>> =
            firsts.iter().map(|_| OnceLock::new()).collect();
        tries
            .par_iter()
            .zip(&first_leg)
            .find_map_first(|(p, &leg)| {
                let Pairing {
                    neighbour: j,
                    without: c,
                    neighbour_end,
                    then,
                    end,
                    first,
                } = *p;
                let (a, a_end, b, b_end) = if first == s {
                    (s, end, j, neighbour_end)
                } else {
                    (j, neighbour_end, s, end)
                };
                // The stranded FPU waits at its start, where there is room; a neighbour
                // going first clears the way as early as it can.
                let when = if first == s {
                    Start::Latest
                } else {
                    Start::Earliest
                };
                let w = searched[leg]
                    .get_or_init(|| self.routes.find_route(&cleared[c], a, a_end, when).ok())
                    .clone()?;
                let mut trial = cleared[c].clone();
                place(&mut trial, a, w);
                let w = self
                    .routes
                    .find_route(&trial, b, b_end, Start::Latest)
                    .ok()?;
                place(&mut trial, b, w);
                let d = Detoured {
                    end,
                    neighbour: j,
                    neighbour_end,
                    then,
                };
                Some((d, trial))
            })
    }
}

/// Poses a neighbour standing at `at` may step aside to: its alpha arm turned by 30°, 60°
/// or 90° either way, its beta arm by 45° or 90° either way, or its alpha arm by 120°,
/// within its travel. (Further turns rescued more on the generated sets, none fewer.)
fn asides(g: &Geometry, j: usize, at: [i32; 2]) -> Vec<[i32; 2]> {
    let t = g.travel[j];
    let per = [ALPHA_STEPS_PER_DEGREE, BETA_STEPS_PER_DEGREE];
    let turns: [(usize, f64); 11] = [
        (0, 30.0),
        (0, -30.0),
        (0, 60.0),
        (0, -60.0),
        (0, 90.0),
        (0, -90.0),
        (1, 45.0),
        (1, -45.0),
        (1, 90.0),
        (1, -90.0),
        (0, 120.0),
    ];
    let mut v: Vec<[i32; 2]> = Vec::new();
    for (arm, deg) in turns {
        let mut e = at;
        e[arm] += (deg * per[arm]).round() as i32;
        if (t[arm][0]..=t[arm][1]).contains(&e[arm]) && !v.contains(&e) {
            v.push(e);
        }
    }
    v
}

/// Sets FPU `s`'s waveform to the route's, padding everyone else as the route says (at
/// the start, where the route is longer than the move; or at the end).
fn place(mv: &mut Move, s: usize, r: Routed) {
    let w = r.waveform;
    if r.trail > 0 {
        for wf in &mut mv.waveforms {
            wf.extend(std::iter::repeat_n([0, 0], r.trail));
        }
    } else if w.len() > mv.segments() {
        let extra = w.len() - mv.segments();
        for wf in &mut mv.waveforms {
            wf.splice(0..0, std::iter::repeat_n([0, 0], extra));
        }
    }
    mv.waveforms[s] = w;
}
