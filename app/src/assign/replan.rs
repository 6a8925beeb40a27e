//! Planning the assignment and offering again what the planner could not bring: each
//! round writes the target set, builds the problem exactly as `fps plan` does (the
//! conflict check is the judge), plans with Scrooge and verifies; the options of FPUs
//! that did not arrive are banned (that FPU with that parity, for that point), their units
//! are offered again (another FPU, the other parity, another object for the FPU), and the
//! next round plans again — while rounds are left, the time budget allows one more round
//! (judged by the last round's time), and the last round lost something. The best round
//! (the most weight on target) is kept.

use std::time::{Duration, Instant};

use focal_plane::targets::{Target, TargetSet};
use planner::check::pathfile::Outcome;
use planner::instrument::Planner;
use planner::problem::Goal;
use planner::{Plan, Problem};

use super::board::UnitKind;
use super::repair;
use super::state::State;

/// What one FPU does in an assignment.
pub type Snapshot = Vec<Option<usize>>;

/// One planned round.
pub struct Round {
    /// The options taken, per FPU.
    pub at: Snapshot,
    /// The target set written.
    pub set: TargetSet,
    /// The problem it makes.
    pub problem: Problem,
    /// The verified plan (`None` if planning was skipped or refused).
    pub plan: Option<Plan>,
    /// Per FPU: on its target at the end (with no plan: kept by the conflict check).
    pub reached: Vec<bool>,
    /// Weight of the units with every fibre on target.
    pub score: f64,
}

/// The target set of the current assignment: every placed FPU with its point and parity;
/// XSWITCH pairs numbered from 1 in layout order of their first FPU.
pub fn target_set(state: &State) -> TargetSet {
    let mut set = TargetSet::new(&state.inst.layout);
    let mut pair_of: std::collections::HashMap<usize, u32> = Default::default();
    for (f, o) in state.at.iter().enumerate() {
        let Some(o) = *o else { continue };
        let opt = &state.board.opts[o];
        let d = &state.board.demands[opt.demand];
        let unit = &state.board.units[d.unit];
        let pair = (unit.kind == UnitKind::Pair).then(|| {
            let next = pair_of.len() as u32 + 1;
            *pair_of.entry(d.unit).or_insert(next)
        });
        set.targets.push(Target {
            fpu: state.inst.layout.units[f].id,
            x_mm: d.point.x,
            y_mm: d.point.y,
            parity: Some(opt.parity),
            priority: unit.priority,
            pair,
        });
    }
    set
}

/// Writes, checks and (with `plan`) plans the current assignment.
pub fn round(state: &State, plan: bool, seed: u64) -> Round {
    let set = target_set(state);
    let problem = state.inst.problem(&set);
    let planned = if plan {
        state.inst.plan(&problem, Planner::Scrooge, seed).ok()
    } else {
        None
    };
    let reached: Vec<bool> = (0..state.at.len())
        .map(|i| match &planned {
            Some(p) => p.results[i].outcome == Outcome::Reached,
            None if plan => false,
            None => matches!(problem.goals[i], Goal::Target { .. }),
        })
        .collect();
    let mut score = 0.0;
    for (u, unit) in state.board.units.iter().enumerate() {
        if state.complete(u)
            && unit.demands.iter().all(|&d| {
                let o = state.placed[d].expect("complete");
                reached[state.board.opts[o].fpu]
            })
        {
            score += unit.weight;
        }
    }
    Round {
        at: state.at.clone(),
        set,
        problem,
        plan: planned,
        reached,
        score,
    }
}

/// How the rounds went.
pub struct Rounds {
    /// The best round.
    pub best: Round,
    /// Rounds planned.
    pub count: usize,
    /// The best round's number (1-based).
    pub best_index: usize,
    /// FPUs re-offered over all rounds.
    pub reoffered: usize,
}

/// How the rounds of [`run`] go: what every round and re-offer shares.
#[derive(Debug, Clone, Copy)]
pub struct RoundOptions {
    /// The start of the assignment: the time budget counts from it.
    pub t0: Instant,
    /// Whether to plan (else the conflict check alone judges, and one round is all).
    pub plan: bool,
    /// At most this many rounds.
    pub max_rounds: usize,
    /// No round begins that the time left since `t0` would not allow (judged by the last).
    pub budget: Duration,
    /// The planner's seed.
    pub seed: u64,
    /// Improvement passes of each re-offer.
    pub passes: usize,
}

/// Plans up to `max_rounds` rounds, re-offering after each, while the time since `t0`
/// (the start of the assignment) stays within `budget`.
pub fn run(state: &mut State, order: &[usize], options: &RoundOptions) -> Rounds {
    let RoundOptions {
        t0,
        plan,
        max_rounds,
        budget,
        seed,
        passes,
    } = *options;
    let mut best: Option<(Round, usize)> = None;
    let mut count = 0;
    let mut reoffered = 0;
    loop {
        let t = Instant::now();
        let r = round(state, plan, seed);
        count += 1;
        let took = t.elapsed();
        // FPUs with a target that did not arrive (dropped by the check or stopped).
        let failed: Vec<usize> = (0..state.at.len())
            .filter(|&f| state.at[f].is_some() && !r.reached[f])
            .collect();
        let better = best.as_ref().is_none_or(|(b, _)| r.score > b.score + 1e-9);
        let planned = r.plan.is_some();
        if better {
            best = Some((r, count));
        }
        let time_left = budget.saturating_sub(t0.elapsed());
        if !plan || !planned || failed.is_empty() || count >= max_rounds || time_left < took {
            break;
        }
        reoffered += failed.len();
        reoffer(state, &failed, order, passes);
    }
    let (best, best_index) = best.expect("at least one round");
    Rounds {
        best,
        count,
        best_index,
        reoffered,
    }
}

/// Offers again what the FPUs in `failed` held: the option each took is banned (that FPU,
/// that parity, that point), its unit is taken off whole, and the search runs again —
/// the unit may come back on another FPU or with the other parity, and the FPU may take
/// another object.
pub fn reoffer(state: &mut State, failed: &[usize], order: &[usize], passes: usize) {
    for &f in failed {
        let Some(o) = state.at[f] else { continue };
        state.banned.insert(o);
        let u = state.board.demands[state.board.opts[o].demand].unit;
        state.unplace(u);
    }
    state.commit();
    state.improve(order, passes);
    repair::rest(state);
}
