//! The planners' common engine: every FPU advances on the 125 ms segment grid, a policy
//! proposes its moves in order of preference, and a move is accepted only if the FPU can
//! still brake to rest afterwards without touching any neighbour's committed motion.
//!
//! Safety by induction: each FPU's committed future (this segment, then braking) is
//! compatible with every neighbour's. Braking is always one of the choices and needs no
//! check — decided neighbours checked themselves against it, undecided ones will — so no
//! FPU is ever left without a safe move. FPUs of one colour (no two of them can touch) are
//! decided in parallel, colours one after another, which keeps results independent of the
//! number of threads.
//!
//! A pair of futures is checked with a conservative bound: every arm moves monotonically
//! over a future, no zone point moves further than [`Geometry::displacement`], so if the
//! like-zone clearance at both ends of an interval is at least half the pair's combined
//! displacement over it, the zones cannot meet inside it. Intervals that fail are halved,
//! down to fractions of one segment.

use rayon::prelude::*;

pub use crate::model::geometry::{Geometry, angles};
use crate::model::motion::{ArmState, ArmStep, Ladder, braking_steps};
use crate::model::safety::{Track, pair_safe};

/// One FPU during planning.
#[derive(Debug, Clone, PartialEq)]
pub struct Agent {
    /// Arm states at the start of the current segment.
    pub state: [ArmState; 2],
    /// Where the agent is heading.
    pub goal: [i32; 2],
    /// Never moves (locked, broken, or held back by the planner).
    pub fixed: bool,
    /// Committed steps from the current segment on: braking to rest unless a decision of
    /// this segment replaced them.
    pub future: Vec<[i32; 2]>,
    /// The same motion placed at every segment boundary.
    pub track: Track,
    /// Arm states after the current segment, once decided.
    pub next: [ArmState; 2],
    /// Consecutive segments in which the policy's first choice was refused.
    pub blocked: u32,
    /// Step counts it may move in, per arm `[low, high]`: its travel ranges, widened to
    /// where it starts and where it heads (an FPU beyond a range must be able to return).
    pub bounds: [[i32; 2]; 2],
    /// Until this segment the agent evades: it was blocked too long.
    pub evade_until: usize,
    /// Choices to replay segment by segment (from an earlier run), as long as they stay
    /// safe; the first refusal hands the agent back to the policy for good.
    pub script: Option<Vec<[ArmStep; 2]>>,
    /// Given way to throughout (a policy may treat it as always urgent).
    pub priority: bool,
    /// Doing exactly what it did in the run its script comes from (following the script,
    /// or fixed then as now). Scripted choices were compatible then; while every
    /// neighbour is faithful too they still are, and need no check.
    pub faithful: bool,
}

impl Agent {
    /// At rest at `at`, heading for `goal`.
    pub fn new(g: &Geometry, i: usize, at: [i32; 2], goal: [i32; 2], fixed: bool) -> Agent {
        let state = [ArmState::rest(at[0]), ArmState::rest(at[1])];
        let t = g.travel[i];
        let bounds = [0, 1].map(|arm| {
            [
                t[arm][0].min(at[arm]).min(goal[arm]),
                t[arm][1].max(at[arm]).max(goal[arm]),
            ]
        });
        Agent {
            state,
            goal,
            fixed,
            bounds,
            future: Vec::new(),
            track: Track::new(g, i, at, &[]),
            next: state,
            blocked: 0,
            evade_until: 0,
            script: None,
            priority: false,
            faithful: false,
        }
    }

    /// Step counts at the start of the current segment.
    pub fn at(&self) -> [i32; 2] {
        [self.state[0].pos, self.state[1].pos]
    }

    /// At rest on the goal.
    pub fn settled(&self) -> bool {
        self.state[0].settled(self.goal[0]) && self.state[1].settled(self.goal[1])
    }
}

/// What a policy sees.
pub struct View<'a> {
    /// The geometry.
    pub geometry: &'a Geometry,
    /// Every agent (neighbours of an undecided colour still show their braking future).
    pub agents: &'a [Agent],
    /// The segment being decided.
    pub segment: usize,
}

/// Proposes an FPU's moves for one segment.
pub trait Policy: Sync {
    /// Choices for agent `i`, best first; the engine takes the first that is safe, and
    /// brakes if none is.
    fn propose(&self, view: &View<'_>, i: usize, out: &mut Vec<[ArmStep; 2]>);

    /// Whether agent `i` decides before the others this segment, and makes whoever
    /// refuses its first choice evade.
    fn urgent(&self, _view: &View<'_>, _i: usize) -> bool {
        false
    }
}

/// Options of a run.
#[derive(Debug, Clone, Copy)]
pub struct RunOptions {
    /// At most this many segments.
    pub max_segments: usize,
    /// From this segment on nobody is asked: every FPU brakes to rest.
    pub brake_from: usize,
    /// Stop after this many segments in which nothing moved.
    pub patience: usize,
    /// After this many consecutive refusals an agent evades (0: never)…
    pub evade_after: u32,
    /// …for this many segments, plus a pseudo-random share of as many again.
    pub evade_for: usize,
    /// Seed of the evasion lengths.
    pub seed: u64,
}

/// A pseudo-random number from a seed and two indices (splitmix64 finaliser), so that
/// draws do not depend on the order or thread in which agents are decided.
pub fn draw(seed: u64, a: u64, b: u64) -> u64 {
    let mut z =
        seed ^ a.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ b.wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Runs agents until all are settled, nothing moves for `patience` segments, or the
/// segment limit; returns each agent's choices per segment (all of the same length).
pub fn run<P: Policy>(
    g: &Geometry,
    agents: &mut [Agent],
    policy: &P,
    options: RunOptions,
) -> Vec<Vec<[ArmStep; 2]>> {
    let mut steps: Vec<Vec<[ArmStep; 2]>> = vec![Vec::new(); agents.len()];
    let mut still = 0;
    for k in 0..options.max_segments {
        if agents.iter().all(Agent::settled) || still >= options.patience {
            break;
        }
        for a in agents.iter_mut() {
            a.next = [a.state[0].brake(&g.ladder), a.state[1].brake(&g.ladder)].map(|s| s.next);
        }
        if k < options.brake_from {
            let urgent: Vec<bool> = {
                let view = View {
                    geometry: g,
                    agents,
                    segment: k,
                };
                // Too little work per agent to be worth waking the thread pool.
                (0..agents.len()).map(|i| policy.urgent(&view, i)).collect()
            };
            let segment = Segment {
                g,
                policy,
                options: &options,
                k,
            };
            // Urgent agents first; whoever stands in an urgent agent's way evades.
            for pass in [true, false] {
                for c in 0..g.colours.len() {
                    let colour: Vec<usize> = g.colours[(c + k) % g.colours.len()]
                        .iter()
                        .copied()
                        .filter(|&i| urgent[i] == pass)
                        .collect();
                    if !colour.is_empty() {
                        segment.decide_colour(agents, &colour, pass);
                    }
                }
            }
        }
        let mut moved = false;
        for (a, s) in agents.iter_mut().zip(steps.iter_mut()) {
            let now = if a.future.is_empty() {
                [0, 0]
            } else {
                a.future.remove(0)
            };
            a.track.advance();
            moved |= now != [0, 0];
            s.push([0, 1].map(|arm| ArmStep {
                steps: now[arm],
                next: a.next[arm],
            }));
            a.state = a.next;
        }
        still = if moved { 0 } else { still + 1 };
    }
    // Trailing segments where nothing moved are dropped.
    let len = steps.first().map_or(0, Vec::len);
    let used = (0..len)
        .rev()
        .find(|&k| {
            steps
                .iter()
                .any(|s| s[k][0].steps != 0 || s[k][1].steps != 0)
        })
        .map_or(0, |k| k + 1);
    for s in &mut steps {
        s.truncate(used);
    }
    steps
}

/// Colours with fewer FPUs than this still moving are decided on the calling thread.
const SERIAL_BELOW: usize = 16;

/// One segment being decided: what the decisions of each of its colours share.
struct Segment<'a, P> {
    g: &'a Geometry,
    policy: &'a P,
    options: &'a RunOptions,
    /// The segment's index.
    k: usize,
}

impl<P: Policy> Segment<'_, P> {
    /// Decides the agents of one colour (`urgent` ones, or the others) and commits their
    /// choices; with `urgent`, whoever refused an agent's first choice evades.
    fn decide_colour(&self, agents: &mut [Agent], colour: &[usize], urgent: bool) {
        let Segment {
            g,
            policy,
            options,
            k,
        } = *self;
        let view = View {
            geometry: g,
            agents,
            segment: k,
        };
        // Most of a move, few FPUs of a colour have anything to decide (settled, or replaying
        // a script with nothing to check): waking the thread pool for them costs more than
        // deciding them here (the results are the same either way).
        let busy = colour
            .iter()
            .filter(|&&i| {
                let a = &view.agents[i];
                !a.fixed && (!a.settled() || a.evade_until > k) && !replays_unchanged(&view, i)
            })
            .count();
        let decisions: Vec<Decision> = if busy < SERIAL_BELOW {
            let mut buf = Vec::new();
            colour
                .iter()
                .map(|&i| decide(&view, policy, i, &mut buf))
                .collect()
        } else {
            colour
                .par_iter()
                .with_min_len(24)
                .map_init(Vec::new, |buf, &i| decide(&view, policy, i, buf))
                .collect()
        };
        for (&i, d) in colour.iter().zip(decisions) {
            let a = &mut agents[i];
            a.next = d.next;
            if let Some((future, track)) = d.motion {
                a.future = future;
                a.track = track;
            }
            a.blocked = if d.first { 0 } else { a.blocked + 1 };
            if d.unscripted {
                a.script = None;
                a.faithful = false;
            }
            if options.evade_after > 0 && a.blocked >= options.evade_after {
                let extra = draw(options.seed, i as u64, k as u64) % (options.evade_for as u64 + 1);
                a.evade_until = k + 1 + options.evade_for + extra as usize;
                a.blocked = 0;
            }
            if urgent && let Some(b) = d.blocker {
                let other = &mut agents[b];
                if !other.fixed {
                    other.evade_until = other.evade_until.max(k + 1 + options.evade_for);
                }
            }
        }
    }
}

/// Whether agent `i` replays its script with every neighbour doing as in the script's run
/// (nothing to check: cheap to decide).
fn replays_unchanged(view: &View<'_>, i: usize) -> bool {
    let a = &view.agents[i];
    a.script.is_some()
        && a.faithful
        && view.geometry.reach[i]
            .iter()
            .all(|&j| view.agents[j].faithful)
}

struct Decision {
    next: [ArmState; 2],
    /// A new committed motion (steps and track), unless the old one goes on.
    motion: Option<(Vec<[i32; 2]>, Track)>,
    /// Whether it was the first choice (the script's, else the policy's).
    first: bool,
    /// The script was refused.
    unscripted: bool,
    /// The neighbour that refused the first choice.
    blocker: Option<usize>,
}

fn decide<P: Policy>(
    view: &View<'_>,
    policy: &P,
    i: usize,
    buf: &mut Vec<[ArmStep; 2]>,
) -> Decision {
    let a = &view.agents[i];
    let keep = Decision {
        next: a.next,
        motion: None,
        first: false,
        unscripted: false,
        blocker: None,
    };
    if a.fixed {
        return Decision {
            first: true,
            ..keep
        };
    }
    let g = view.geometry;
    let default = [a.state[0].brake(&g.ladder), a.state[1].brake(&g.ladder)];
    // `Ok(None)`: accepted, the old motion goes on; `Ok(Some(..))`: a new motion;
    // `Err(who)`: refused by a neighbour (or by the travel limits).
    type Accepted = Result<Option<(Vec<[i32; 2]>, Track)>, Option<usize>>;
    // `ask_first`: a neighbour to test before the others (the last one that refused).
    let accept = |c: &[ArmStep; 2], ask_first: Option<usize>| -> Accepted {
        if *c == default {
            return Ok(None);
        }
        let future = future_of(&g.ladder, c);
        if !within_bounds(&a.bounds, a.at(), &future) {
            return Err(None);
        }
        let track = Track::new(g, i, a.at(), &future);
        match refuser(view, i, &track, ask_first) {
            None => Ok(Some((future, track))),
            Some(j) => Err(Some(j)),
        }
    };
    let mut unscripted = false;
    if let Some(c) = a.script.as_ref().and_then(|s| s.get(view.segment)) {
        let unchanged = replays_unchanged(view, i);
        if unchanged {
            let motion = (*c != default).then(|| {
                let future = future_of(&g.ladder, c);
                let track = Track::new(g, i, a.at(), &future);
                (future, track)
            });
            return Decision {
                next: [c[0].next, c[1].next],
                motion,
                ..keep
            }
            .first();
        }
        if let Ok(motion) = accept(c, None) {
            return Decision {
                next: [c[0].next, c[1].next],
                motion,
                ..keep
            }
            .first();
        }
        unscripted = true;
    }
    buf.clear();
    policy.propose(view, i, buf);
    let mut blocker = None;
    // The first choice learns who refuses it in neighbour order (that one is asked to make
    // room); later ones only whether anyone does, so the last refuser is asked first.
    let mut last = None;
    for (rank, c) in buf.iter().enumerate() {
        match accept(c, last) {
            Ok(motion) => {
                return Decision {
                    next: [c[0].next, c[1].next],
                    motion,
                    first: rank == 0,
                    unscripted,
                    blocker,
                };
            }
            Err(who) => {
                if rank == 0 {
                    blocker = who;
                }
                last = who.or(last);
            }
        }
    }
    Decision {
        unscripted,
        blocker,
        ..keep
    }
}

impl Decision {
    fn first(self) -> Decision {
        Decision {
            first: true,
            ..self
        }
    }
}

/// This segment's steps followed by braking to rest.
pub fn future_of(ladder: &Ladder, c: &[ArmStep; 2]) -> Vec<[i32; 2]> {
    let mut tails = [Vec::new(), Vec::new()];
    for arm in 0..2 {
        braking_steps(ladder, c[arm].next, &mut tails[arm]);
    }
    let n = 1 + tails[0].len().max(tails[1].len());
    let mut f = Vec::with_capacity(n);
    f.push([c[0].steps, c[1].steps]);
    for k in 0..n - 1 {
        f.push([
            tails[0].get(k).copied().unwrap_or(0),
            tails[1].get(k).copied().unwrap_or(0),
        ]);
    }
    f
}

/// Whether a future stays inside an agent's bounds.
fn within_bounds(t: &[[i32; 2]; 2], at: [i32; 2], future: &[[i32; 2]]) -> bool {
    let mut p = at;
    future.iter().all(|s| {
        p = [p[0] + s[0], p[1] + s[1]];
        (0..2).all(|arm| (t[arm][0]..=t[arm][1]).contains(&p[arm]))
    })
}

/// A neighbour whose committed track agent `i` on `track` could touch: `ask_first` if it
/// does, else the first in neighbour order.
fn refuser(view: &View<'_>, i: usize, track: &Track, ask_first: Option<usize>) -> Option<usize> {
    let g = view.geometry;
    let refuses = |j: usize| !pair_safe(g, track, &view.agents[j].track);
    if let Some(j) = ask_first
        && refuses(j)
    {
        return Some(j);
    }
    g.reach[i]
        .iter()
        .copied()
        .filter(|&j| Some(j) != ask_first)
        .find(|&j| refuses(j))
}
