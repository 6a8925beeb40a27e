//! Scrooge (seed §3.3): planned backwards, from the targets to the start, and reversed.
//!
//! Played backwards every FPU leaves its target for its start position — for a new field
//! the folded datum, where there is room for everyone — so the greedy choice almost always
//! exists. Each segment an FPU takes, of its moves on the speed ladder (each arm faster,
//! the same or slower: the seed's nine options, plus the landing element), the one with the
//! lowest cost (the segments both arms still need to reach the goal, the seed's eq. 4 in
//! time rather than angle) that the engine accepts as safe. The Markov-chain variant lets a
//! blocked FPU choose by *phobia* instead (lowest energy, the seed's eq. 5: Σ 1/D² over its
//! neighbours) with probability 1 − greed, which dissolves most standoffs.
//!
//! An FPU settled on its goal that stands in an urgent neighbour's way makes room: it
//! evades by phobia and comes back.
//!
//! An FPU still away from its start at the end is deadlocked: in forward time it could not
//! leave the start for its target. Resolution plans again, every unaffected FPU replaying
//! its choices: a first failure earns priority (among deadlocked neighbours failing for the
//! first time, only the one with the longest trip, so that the other yields), a second one
//! tries the target with the other beta parity, a third drops the target of one FPU per
//! deadlocked group — the one with the most deadlocked neighbours, so that as many as
//! possible stay on target; whatever is still deadlocked after the last round is dropped
//! and handed to the rescue (`rescue`), which searches each one a timed route of its own
//! against everyone else's finished plan. The main plan leaves the last
//! [`ScroogeOptions::rescue_reserve`] segments of the longest move free, so that the rescue
//! can let an FPU go in after everyone else has arrived, in time the move grows into.
//! Every random draw is a function of (seed, round, segment, FPU), so plans are reproducible
//! and independent of the number of threads.

use std::time::Instant;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use focal_plane::kinematics::Parity;

use crate::check::verify::Verifier;
use crate::model::motion::{ArmState, ArmStep, Ladder};
use crate::model::waveform::Move;
use crate::planners::engine::{self, Agent, Geometry, Policy, RunOptions, View};
use crate::problem::{Goal, Plan, Problem, Rejected, finish};
use crate::route::rescue::{Stranded, rescue};

/// Options of the planner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScroogeOptions {
    /// `None`: greedy. `Some(greed)`: Markov chain, a blocked FPU follows its cost with
    /// probability `greed` and its phobia otherwise.
    pub markov: Option<f64>,
    /// Seed of the Markov chain.
    pub seed: u64,
    /// Planning rounds (each after dropping deadlocked targets).
    pub rounds: usize,
    /// Longest move (segments).
    pub max_segments: usize,
    /// Segments of the longest move kept free of the main plan: the rescue may use them
    /// at the end, for stranded FPUs that can only go in after everyone else.
    pub rescue_reserve: usize,
    /// An FPU refused this many segments in a row evades…
    pub evade_after: u32,
    /// …for this many segments plus a random share of as many again.
    pub evade_for: usize,
    /// An FPU is urgent — decides first, and whoever refuses it evades — once it needs
    /// this many segments less than are left.
    pub urgency_slack: usize,
}

impl Default for ScroogeOptions {
    fn default() -> Self {
        ScroogeOptions {
            markov: Some(0.8),
            seed: 1,
            rounds: 5,
            max_segments: crate::model::waveform::MAX_SEGMENTS,
            rescue_reserve: 20,
            evade_after: 4,
            evade_for: 9,
            urgency_slack: 30,
        }
    }
}

struct Scrooge {
    max_segments: usize,
    slack: usize,
    markov: Option<f64>,
    seed: u64,
}

fn arm_options(ladder: &Ladder, s: ArmState, goal: i32) -> Vec<(ArmStep, u32)> {
    let mut v = Vec::with_capacity(5);
    s.options(ladder, goal, &mut v);
    let direct = s.direct(ladder, goal);
    let mut scored: Vec<(ArmStep, u32)> = v
        .into_iter()
        .map(|o| (o, o.next.time_to_go(ladder, goal)))
        .collect();
    // The time-optimal choice first among equals.
    scored.sort_by_key(|(o, t)| (*t, *o != direct));
    scored
}

/// Like-zone energy of agent `i` at `next` against its neighbours after their next step.
fn energy(view: &View<'_>, i: usize, c: &[ArmStep; 2]) -> f64 {
    let g = view.geometry;
    let me = g.placed(i, [c[0].next.pos as f64, c[1].next.pos as f64]);
    g.reach[i]
        .iter()
        .map(|&j| {
            let other = view.agents[j].track.placed(1);
            // Far neighbours barely count: their cheap bound is close enough.
            let coarse = focal_plane::contact::bound(&g.zones, &me, other);
            let d = if coarse > 3.0 {
                coarse
            } else {
                focal_plane::contact::vertex_distance(&g.zones, &me, other).max(0.05)
            };
            1.0 / (d * d)
        })
        .sum()
}

impl Policy for Scrooge {
    fn propose(&self, view: &View<'_>, i: usize, out: &mut Vec<[ArmStep; 2]>) {
        let a = &view.agents[i];
        let ladder = &view.geometry.ladder;
        // A settled FPU stays, unless it stands in an urgent neighbour's way: then it
        // makes room (evades by phobia) and comes back.
        let making_room = a.evade_until > view.segment;
        if a.settled() && !making_room {
            out.push([a.state[0].brake(ladder), a.state[1].brake(ladder)]);
            return;
        }
        let oa = arm_options(ladder, a.state[0], a.goal[0]);
        let ob = arm_options(ladder, a.state[1], a.goal[1]);
        let mut combos: Vec<([ArmStep; 2], u32, u32)> = Vec::with_capacity(oa.len() * ob.len());
        for &(x, tx) in &oa {
            for &(y, ty) in &ob {
                combos.push(([x, y], tx + ty, tx.max(ty)));
            }
        }
        // Stable: the time-optimal pair stays ahead of its equals.
        combos.sort_by_key(|c| (c.1, c.2));
        // Phobia instead of greed: while evading, or for a blocked FPU of the Markov chain
        // with probability 1 − greed.
        let phobic = a.evade_until > view.segment
            || self.markov.is_some_and(|greed| {
                a.blocked > 0 && {
                    let mut rng = ChaCha8Rng::seed_from_u64(
                        self.seed
                            ^ (view.segment as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
                            ^ (i as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F),
                    );
                    rng.random::<f64>() >= greed
                }
            });
        if phobic {
            let mut by_energy: Vec<([ArmStep; 2], f64)> = combos
                .iter()
                .map(|c| (c.0, energy(view, i, &c.0)))
                .collect();
            by_energy.sort_by(|x, y| x.1.total_cmp(&y.1));
            out.extend(by_energy.into_iter().map(|c| c.0));
            return;
        }
        out.extend(combos.into_iter().map(|c| c.0));
    }

    fn urgent(&self, view: &View<'_>, i: usize) -> bool {
        let a = &view.agents[i];
        if a.fixed || a.settled() {
            return false;
        }
        if a.priority {
            return true;
        }
        let ladder = &view.geometry.ladder;
        let need = a.state[0]
            .time_to_go(ladder, a.goal[0])
            .max(a.state[1].time_to_go(ladder, a.goal[1])) as usize;
        need + self.slack >= self.max_segments.saturating_sub(view.segment)
    }
}

/// Plans `problem` and verifies the result with `verifier`.
pub fn plan(
    g: &Geometry,
    problem: &Problem,
    verifier: &Verifier,
    options: &ScroogeOptions,
) -> Result<Plan, Rejected> {
    let t0 = Instant::now();
    let n = g.len();
    let mut dropped = vec![false; n];
    let mut scripts: Vec<Option<Vec<[ArmStep; 2]>>> = vec![None; n];
    let mut priority = vec![false; n];
    // Target step counts, per FPU: the problem's, or the other parity's after a flip.
    let mut goal: Vec<Option<[i32; 2]>> = problem
        .goals
        .iter()
        .map(|g| match g {
            Goal::Target { steps, .. } => Some(*steps),
            _ => None,
        })
        .collect();
    let mut flipped = vec![false; n];
    // Fixed in the previous round (all fixed FPUs count as unchanged in the first).
    let mut was_fixed: Vec<bool> = (0..n)
        .map(|i| !matches!(problem.goals[i], Goal::Target { .. }))
        .collect();
    let mut round = 0;
    let backward = loop {
        let mut agents: Vec<Agent> = (0..n)
            .map(|i| {
                let s = problem.start[i];
                match goal[i] {
                    Some(steps) if !dropped[i] => {
                        let mut a = Agent::new(g, i, steps, s, false);
                        a.script = scripts[i].take();
                        a.faithful = a.script.is_some();
                        a.priority = priority[i];
                        a
                    }
                    _ => {
                        let mut a = Agent::new(g, i, s, s, true);
                        a.faithful = was_fixed[i];
                        a
                    }
                }
            })
            .collect();
        let engine_segments = options.max_segments.saturating_sub(options.rescue_reserve);
        let policy = Scrooge {
            max_segments: engine_segments,
            slack: options.urgency_slack,
            markov: options.markov,
            seed: options.seed.wrapping_add(round as u64),
        };
        let run = RunOptions {
            max_segments: engine_segments,
            brake_from: engine_segments,
            patience: 24,
            evade_after: options.evade_after,
            evade_for: options.evade_for,
            seed: options.seed.wrapping_add(round as u64),
        };
        let taken = engine::run(g, &mut agents, &policy, run);
        let stuck: Vec<usize> = (0..n).filter(|&i| !agents[i].settled()).collect();
        tracing::debug!(
            round,
            segments = taken.first().map_or(0, Vec::len),
            stuck = stuck.len(),
            dropped = dropped.iter().filter(|&&d| d).count(),
            flipped = flipped.iter().filter(|&&f| f).count(),
            "scrooge round"
        );
        if stuck.is_empty() {
            break taken;
        }
        // Everyone who made it replays this round's choices; around the dropped targets
        // the policy takes over, so each round changes the plan only locally.
        for i in 0..n {
            if agents[i].settled() && !agents[i].fixed {
                scripts[i] = Some(taken[i].clone());
            }
        }
        // A first failure earns priority in the next round (it decides first, and whoever
        // refuses it evades); a second one tries the other parity, a third drops targets.
        // From the last round on every round drops at least one target, so this ends.
        let last = round + 1 >= options.rounds.max(1);
        let mut again: Vec<usize> = stuck.iter().copied().filter(|&i| priority[i]).collect();
        // Before a target is dropped, its other parity gets one chance: the arm comes in
        // from the other side.
        if !last {
            again.retain(|&i| {
                if flipped[i] {
                    return true;
                }
                flipped[i] = true;
                let ends: Vec<[i32; 2]> = (0..n)
                    .map(|j| match goal[j] {
                        Some(s) if !dropped[j] => s,
                        _ => problem.start[j],
                    })
                    .collect();
                match other_parity(g, problem, i, &ends) {
                    Some(steps) => {
                        goal[i] = Some(steps);
                        scripts[i] = None;
                        false
                    }
                    None => true,
                }
            });
        }
        if last {
            for i in drops(g, &stuck, true) {
                dropped[i] = true;
            }
        } else {
            for i in drops(g, &again, false) {
                dropped[i] = true;
            }
        }
        // A first failure earns priority — but among deadlocked neighbours failing for the
        // first time, taken in index order, not for one that a neighbour without priority
        // yet outranks by a longer trip: when both of a mutually blocking pair go first,
        // neither yields.
        let trip = |i: usize| {
            motion_trip(
                &g.ladder,
                goal[i].unwrap_or(problem.start[i]),
                problem.start[i],
            )
        };
        for &i in &stuck {
            let first = !priority[i];
            let outranked = first
                && g.reach[i].iter().any(|&j| {
                    !priority[j] && stuck.binary_search(&j).is_ok() && (trip(j), j) > (trip(i), i)
                });
            if !outranked {
                priority[i] = true;
            }
        }
        for (w, a) in was_fixed.iter_mut().zip(&agents) {
            *w = a.fixed;
        }
        round += 1;
    };
    let backward: Vec<Vec<[i32; 2]>> = backward
        .iter()
        .map(|w| w.iter().map(|c| [c[0].steps, c[1].steps]).collect())
        .collect();
    let mut mv = reverse(&backward, n);
    let wanted_ends = problem.end();
    let stranded: Vec<Stranded> = (0..n)
        .filter(|&i| dropped[i])
        .filter_map(|i| {
            let given = goal[i]?;
            let mut ends = vec![given];
            ends.extend(other_parity(g, problem, i, &wanted_ends).filter(|&o| o != given));
            Some(Stranded { fpu: i, ends })
        })
        .collect();
    // Only locked or broken FPUs may not step aside for a stranded neighbour.
    let movable: Vec<bool> = problem
        .goals
        .iter()
        .map(|goal| !matches!(goal, Goal::Fixed))
        .collect();
    let rescued = rescue(
        g,
        &problem.start,
        &mut mv,
        &stranded,
        &movable,
        options.max_segments,
    );
    tracing::debug!(
        stranded = stranded.len(),
        rescued = rescued.len(),
        "scrooge rescue"
    );
    for (i, _) in rescued {
        dropped[i] = false;
    }
    let results = problem.results(|i| !dropped[i]);
    finish(problem, verifier, mv, results, t0)
}

/// Segments an FPU at rest at `from` needs to reach `to` on its own.
fn motion_trip(l: &Ladder, from: [i32; 2], to: [i32; 2]) -> u32 {
    (0..2)
        .map(|k| ArmState::rest(from[k]).time_to_go(l, to[k]))
        .max()
        .unwrap_or(0)
}

/// FPU `i`'s target with the other beta parity, if that is inside its ranges and clear of
/// every neighbour at `ends` (their planned end positions).
fn other_parity(g: &Geometry, problem: &Problem, i: usize, ends: &[[i32; 2]]) -> Option<[i32; 2]> {
    let Goal::Target { point, .. } = problem.goals[i] else {
        return None;
    };
    let now = crate::check::verify::angles_of(ends[i]);
    let parity = if now.beta >= 0.0 {
        Parity::Left
    } else {
        Parity::Right
    };
    let flipped = g.commanded(i, g.arms[i].inverse(point, parity)?);
    let me = g.placed(i, [flipped[0] as f64, flipped[1] as f64]);
    let clear = g.reach[i].iter().all(|&j| {
        let other = g.placed(j, [ends[j][0] as f64, ends[j][1] as f64]);
        focal_plane::contact::contact(&g.zones, &me, &other).is_none()
    });
    clear.then_some(flipped)
}

/// Deadlocked FPUs whose targets are dropped: on the last round all of them, else one per
/// group of mutually reachable deadlocked FPUs, the one with most deadlocked neighbours.
fn drops(g: &Geometry, stuck: &[usize], all: bool) -> Vec<usize> {
    if all {
        return stuck.to_vec();
    }
    let is_stuck = |j: usize| stuck.binary_search(&j).is_ok();
    let mut seen = vec![false; g.len()];
    let mut out = Vec::new();
    for &s in stuck {
        if seen[s] {
            continue;
        }
        let mut group = vec![s];
        seen[s] = true;
        let mut k = 0;
        while k < group.len() {
            for &j in &g.reach[group[k]] {
                if is_stuck(j) && !seen[j] {
                    seen[j] = true;
                    group.push(j);
                }
            }
            k += 1;
        }
        let worst = group
            .iter()
            .copied()
            .max_by_key(|&i| (g.reach[i].iter().filter(|&&j| is_stuck(j)).count(), i))
            .expect("group is non-empty");
        out.push(worst);
    }
    out
}

/// The forward move of a backward plan: segments in reverse order, signs inverted.
pub fn reverse(backward: &[Vec<[i32; 2]>], n: usize) -> Move {
    let len = backward.first().map_or(0, Vec::len);
    Move {
        waveforms: (0..n)
            .map(|i| {
                backward
                    .get(i)
                    .map(|w| w.iter().rev().map(|s| [-s[0], -s[1]]).collect())
                    .unwrap_or_else(|| vec![[0, 0]; len])
            })
            .collect(),
    }
}
