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

use std::sync::OnceLock;

use focal_plane::kinematics::{ALPHA_STEPS_PER_DEGREE, BETA_STEPS_PER_DEGREE};
use rayon::prelude::*;

use crate::model::geometry::Geometry;
use crate::model::waveform::Move;
use crate::route::timed::{Routed, Start, end_of, find_route};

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
            .map(|st| search(g, start, mv, st, max_segments))
            .collect();
        let mut now = vec![false; g.len()];
        for (st, f) in tries.iter().zip(found) {
            let s = st.fpu;
            if done[s] {
                continue; // rescued with a neighbour's detour
            }
            // Stale where a neighbour has moved since, or the move has grown.
            let stale = g.reach[s].iter().any(|&j| now[j]) || mv.segments() != searched_len;
            let f = if stale {
                search(g, start, mv, st, max_segments)
            } else {
                f
            };
            let pending: Vec<Option<&Stranded>> = (0..g.len())
                .map(|j| by_fpu[j].filter(|_| !done[j]))
                .collect();
            match f {
                Ok((w, end)) => {
                    place(mv, s, w);
                    rescued.push((s, end));
                }
                Err(refusals) => {
                    let Some(d) =
                        detour(g, start, mv, st, &pending, movable, &refusals, max_segments)
                    else {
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

/// A route and the end it reaches, or how often each neighbour refused.
type Found = Result<(Routed, [i32; 2]), Vec<usize>>;

/// The first clear route of FPU `st.fpu` to one of its ends.
fn search(
    g: &Geometry,
    start: &[[i32; 2]],
    mv: &Move,
    st: &Stranded,
    max_segments: usize,
) -> Found {
    let mut refusals = vec![0; g.reach[st.fpu].len()];
    for &end in &st.ends {
        match find_route(g, start, mv, st.fpu, end, max_segments, Start::Latest) {
            Ok(w) => return Ok((w, end)),
            Err(r) => refusals.iter_mut().zip(r).for_each(|(a, b)| *a += b),
        }
    }
    Err(refusals)
}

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

/// Where no route is clear, a neighbour that refused it is routed again with it: after
/// it (making way), or before it, as early as it can (leaving room it would cover). The
/// neighbour must reach its own end again, or — where it is stranded too — one of its
/// target's ends, so that both are rescued together.
#[allow(clippy::too_many_arguments)]
fn detour(
    g: &Geometry,
    start: &[[i32; 2]],
    mv: &mut Move,
    st: &Stranded,
    pending: &[Option<&Stranded>],
    movable: &[bool],
    refusals: &[usize],
    max_segments: usize,
) -> Option<Detoured> {
    let s = st.fpu;
    let mut blockers: Vec<(usize, usize)> = g.reach[s]
        .iter()
        .copied()
        .zip(refusals.iter().copied())
        .filter(|&(_, r)| r > 0)
        .collect();
    blockers.sort_by_key(|&(j, r)| (std::cmp::Reverse(r), j));
    // Every way of routing a blocker again with the stranded FPU, in the order preferred.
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
        // A neighbour left standing where it started (without a target, or stranded too)
        // may step aside first, and stay there.
        if own == start[j] && movable[j] {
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
    // Tries that share their first route (the same FPU to the same end against the same
    // move, started the same way) search it once.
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
    let searched: Vec<OnceLock<Option<Routed>>> = firsts.iter().map(|_| OnceLock::new()).collect();
    // Tried side by side; the first in order that works is taken, so the result does not
    // depend on the number of threads.
    let found = tries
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
            // The stranded FPU waits at its start, where there is room; a neighbour going
            // first clears the way as early as it can.
            let when = if first == s {
                Start::Latest
            } else {
                Start::Earliest
            };
            let w = searched[leg]
                .get_or_init(|| {
                    find_route(g, start, &cleared[c], a, a_end, max_segments, when).ok()
                })
                .clone()?;
            let mut trial = cleared[c].clone();
            place(&mut trial, a, w);
            let w = find_route(g, start, &trial, b, b_end, max_segments, Start::Latest).ok()?;
            place(&mut trial, b, w);
            let d = Detoured {
                end,
                neighbour: j,
                neighbour_end,
                then,
            };
            Some((d, trial))
        });
    let (d, trial) = found?;
    *mv = trial;
    Some(d)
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
