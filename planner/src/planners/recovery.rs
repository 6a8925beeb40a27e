//! Recovery strategies (seed §4.2), from an arbitrary, possibly collided configuration.
//!
//! Recovery has two stages, as on the instrument (seed Figure 13): first the FPUs in
//! contact are backed out with small free moves (the firmware's FREE_BETA_COLLISION /
//! FREE_ALPHA_LIMIT_BREACH, which run outside the path rules), chosen here as the smallest
//! single-arm moves that separate every touching pair without creating a new contact;
//! then one verified move of a strategy:
//! - SPACE: attraction off, a larger switch-on distance: FPUs spread apart;
//! - FSPACE: each FPU gets, of a set of nearby SAFE-side candidates, the one that is
//!   furthest from its neighbours, and goes there;
//! - SAFE: each FPU folds its beta arm to the nearest SAFE angle (|β| ≤ 20°);
//! - RSAFE: each FPU goes to a random SAFE configuration (bounces FPUs out of deadlock);
//! - DEFAULT: back to just short of the datum (alpha and beta 1° above it), where a
//!   datum search starts: stopping short keeps an arm whose position is known only to
//!   metrology accuracy off the switch below the datum.
//!
//! SPACE runs on DNF (repulsion only); the others have goals where no two FPUs can touch
//! (SAFE, or the datum), the ideal start of a backward plan, so they run on Scrooge.
//!
//! The FPS may datum only once every FPU is SAFE, so SAFE, RSAFE and DEFAULT report which
//! FPUs did not get there.

use focal_plane::contact;
use focal_plane::kinematics::{self, SAFE_BETA_DEG};

use crate::check::pathfile::Outcome;
use crate::check::verify::Verifier;
use crate::planners::dnf::{self, DnfOptions};
use crate::planners::engine::{Agent, Geometry, draw};
use crate::planners::scrooge::{self, ScroogeOptions};
use crate::problem::{Goal, Plan, Problem, Rejected, finish};

/// A recovery strategy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Strategy {
    /// Spread apart.
    Space,
    /// Each FPU to its most spacious candidate.
    FSpace,
    /// Nearest SAFE angles.
    Safe,
    /// Random SAFE angles, from a seed.
    RSafe(u64),
    /// Back to just short of the datum.
    Default,
}

/// A recovery: the free moves that separate touching FPUs, then a verified move.
#[derive(Debug, Clone)]
pub struct Recovery {
    /// `(FPU index, [alpha, beta] steps)` run with the firmware's free commands, in order.
    pub free: Vec<(usize, [i32; 2])>,
    /// Step counts after the free moves: the start of the first move.
    pub start: Vec<[i32; 2]>,
    /// The verified moves of the strategy, run one after the other: FPUs a move leaves
    /// short (deadlocked) try again from where the others ended.
    pub moves: Vec<Plan>,
    /// Step counts at the end.
    pub end: Vec<[i32; 2]>,
    /// FPUs that are SAFE at the end.
    pub safe: Vec<bool>,
}

/// DEFAULT's goal: 1° above the datum on both arms (114 alpha, 42 beta steps).
pub const NEAR_DATUM: [i32; 2] = [114, 42];

/// Most moves a recovery makes.
pub const MAX_MOVES: usize = 4;

/// Why recovery is impossible.
#[derive(Debug, Clone)]
pub enum RecoveryError {
    /// Touching FPUs that no small free move separates (layout indices).
    Entangled(Vec<(usize, usize)>),
    /// The strategy's move failed verification.
    Rejected(Rejected),
}

impl std::fmt::Display for RecoveryError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RecoveryError::Entangled(p) => write!(
                f,
                "{} touching pairs cannot be separated by free moves of up to {FREE_LIMIT} steps: {p:?}",
                p.len()
            ),
            RecoveryError::Rejected(r) => r.fmt(f),
        }
    }
}

impl std::error::Error for RecoveryError {}

/// Largest free move tried per arm (steps).
pub const FREE_LIMIT: i32 = 2_000;

/// Separation (mm) a free move must reach.
pub const FREE_CLEARANCE: f64 = 0.05;

/// Separation (mm) below which two FPUs touch in the model (the padded zones overlap):
/// only the firmware's free commands may part them. Pairs apart but nearer than
/// [`FREE_CLEARANCE`] (a move cut short can leave them 0.02 mm apart) are parted by a
/// small verified move: the planners' conservative engine cannot start that close.
pub const TOUCHING: f64 = 1e-9;

/// The model's separation (mm) of FPU `i` at `p` and FPU `j` at `q`.
pub fn separation(g: &Geometry, i: usize, p: [i32; 2], j: usize, q: [i32; 2]) -> f64 {
    let (a, b) = (
        g.placed(i, [p[0] as f64, p[1] as f64]),
        g.placed(j, [q[0] as f64, q[1] as f64]),
    );
    contact::distance(&g.zones, &a, &b)
}

pub(crate) fn nearest(g: &Geometry, at: &[[i32; 2]], i: usize, p: [i32; 2]) -> f64 {
    g.reach[i]
        .iter()
        .map(|&j| separation(g, i, p, j, at[j]))
        .fold(f64::INFINITY, f64::min)
}

/// Whether `p` is inside FPU `i`'s travel ranges, or no further outside than `from`.
pub(crate) fn in_travel(g: &Geometry, i: usize, from: [i32; 2], p: [i32; 2]) -> bool {
    let t = &g.travel[i];
    (0..2).all(|k| (t[k][0].min(from[k])..=t[k][1].max(from[k])).contains(&p[k]))
}

/// Free moves separating every touching pair, smallest first (beta before alpha).
pub fn free_moves(
    g: &Geometry,
    at: &mut [[i32; 2]],
    fixed: &[bool],
) -> Result<Vec<(usize, [i32; 2])>, RecoveryError> {
    free_moves_avoiding(g, at, fixed, &[])
}

/// [`free_moves`], never moving an FPU in a direction of `avoid` (`(fpu, [±1, 0])` or
/// `(fpu, [0, ±1])`: where the grid showed a contact the model did not have).
pub fn free_moves_avoiding(
    g: &Geometry,
    at: &mut [[i32; 2]],
    fixed: &[bool],
    avoid: &[(usize, [i32; 2])],
) -> Result<Vec<(usize, [i32; 2])>, RecoveryError> {
    let touching = |at: &[[i32; 2]]| -> Vec<(usize, usize)> {
        (0..g.len())
            .flat_map(|i| g.reach[i].iter().map(move |&j| (i, j)))
            .filter(|&(i, j)| i < j && separation(g, i, at[i], j, at[j]) < FREE_CLEARANCE)
            .collect()
    };
    let mut moves = Vec::new();
    let mut left = touching(at);
    let mut rounds = 0;
    while !left.is_empty() && rounds < 4 * g.len() {
        rounds += 1;
        let (a, b) = left[0];
        let mut best: Option<(usize, [i32; 2])> = None;
        'search: for size in (50..=FREE_LIMIT).step_by(50) {
            for &who in &[a, b] {
                if fixed[who] {
                    continue;
                }
                for d in [[0, size], [0, -size], [size, 0], [-size, 0]] {
                    if avoid.contains(&(who, d.map(i32::signum))) {
                        continue;
                    }
                    let p = [at[who][0] + d[0], at[who][1] + d[1]];
                    if in_travel(g, who, at[who], p) && nearest(g, at, who, p) >= FREE_CLEARANCE {
                        best = Some((who, d));
                        break 'search;
                    }
                }
            }
        }
        let Some((who, d)) = best else {
            return Err(RecoveryError::Entangled(left));
        };
        at[who] = [at[who][0] + d[0], at[who][1] + d[1]];
        moves.push((who, d));
        left = touching(at);
    }
    if left.is_empty() {
        Ok(moves)
    } else {
        Err(RecoveryError::Entangled(left))
    }
}

/// Whether moving FPU `i` from `at[i]` by `d` (one arm) takes it steadily away from
/// neighbour `j`: the model's separation, sampled every 10 steps (a free command's
/// size), never falls on the way.
pub fn parts_steadily(g: &Geometry, at: &[[i32; 2]], i: usize, d: [i32; 2], j: usize) -> bool {
    let n = (d[0].abs().max(d[1].abs()) / 10).max(1);
    let mut last = separation(g, i, at[i], j, at[j]);
    for k in 1..=n {
        let p = [at[i][0] + d[0] * k / n, at[i][1] + d[1] * k / n];
        let now = separation(g, i, p, j, at[j]);
        if now + 1e-9 < last {
            return false;
        }
        last = now;
    }
    true
}

/// The neighbours FPU `i` touches in the model (separation below [`TOUCHING`]).
pub fn touching_neighbours(g: &Geometry, at: &[[i32; 2]], i: usize) -> Vec<usize> {
    g.reach[i]
        .iter()
        .copied()
        .filter(|&j| separation(g, i, at[i], j, at[j]) < TOUCHING)
        .collect()
}

/// The model's separation (mm) of FPU `i` from its nearest neighbour.
pub fn clearance_of(g: &Geometry, at: &[[i32; 2]], i: usize) -> f64 {
    nearest(g, at, i, at[i])
}

/// Steps one free command moves its arm (spec: FREE_BETA_COLLISION and
/// FREE_ALPHA_LIMIT_BREACH move 10 steps with protection off).
pub const FREE_COMMAND_STEPS: i32 = 10;

/// Separation (mm) within which a free command must not bring an arm to a neighbour it
/// was not touching: the camera places each FPU to about 0.012 mm, so the model may see
/// twice that where the two already touch (the protection is off during free commands).
pub const FREE_APPROACH: f64 = 0.025;

/// How far (steps) a free series is looked ahead when choosing its direction.
const FREE_LOOKAHEAD: i32 = 200;

/// Which way (+1 or −1 steps) one arm (`arm`: 0 alpha, 1 beta) of FPU `i` should be
/// freed, by the model. Touching in the model: the direction that reaches the free
/// clearance from every neighbour in the fewest steps (up to [`FREE_LIMIT`]), or else
/// the one that ends furthest from them. Otherwise `rule` (the caller's way out when
/// the model sees no contact), unless its first [`FREE_LOOKAHEAD`] steps take the arm
/// nearer a neighbour than [`FREE_CLEARANCE`] and the other way does not (a circuit may
/// stay closed after the neighbour it touched moved off: folding may lead into it).
pub fn free_direction(g: &Geometry, at: &[[i32; 2]], i: usize, arm: usize, rule: i32) -> i32 {
    let moved = |sign: i32, size: i32| {
        let mut p = at[i];
        p[arm] += sign * size;
        p
    };
    // Beyond its travel the arm goes back in: out there beta's collision circuit is
    // closed by the range itself (spec §5), and no neighbour parts it.
    let [lo, hi] = g.travel[i][arm];
    if at[i][arm] > hi {
        return -1;
    }
    if at[i][arm] < lo {
        return 1;
    }
    let inside = |sign: i32, size: i32| in_travel(g, i, at[i], moved(sign, size));
    if nearest(g, at, i, at[i]) >= FREE_CLEARANCE {
        // The nearest approach along the first steps each way.
        let closest = |sign: i32| {
            (1..=FREE_LOOKAHEAD / FREE_COMMAND_STEPS)
                .map(|k| nearest(g, at, i, moved(sign, k * FREE_COMMAND_STEPS)))
                .fold(f64::INFINITY, f64::min)
        };
        let (ruled, other) = (closest(rule), closest(-rule));
        return if ruled < FREE_CLEARANCE && other > ruled {
            -rule
        } else {
            rule
        };
    }
    let clear_at = |sign: i32| {
        (50..=FREE_LIMIT)
            .step_by(50)
            .take_while(|&s| inside(sign, s))
            .find(|&s| nearest(g, at, i, moved(sign, s)) >= FREE_CLEARANCE)
    };
    match (clear_at(1), clear_at(-1)) {
        (Some(up), Some(down)) => {
            if up <= down {
                1
            } else {
                -1
            }
        }
        (Some(_), None) => 1,
        (None, Some(_)) => -1,
        (None, None) => {
            // The furthest from the neighbours that stays within the travel.
            let end = |sign: i32| {
                let size = (FREE_COMMAND_STEPS..=FREE_LIMIT)
                    .step_by(FREE_COMMAND_STEPS as usize)
                    .take_while(|&s| inside(sign, s))
                    .last();
                size.map_or(f64::NEG_INFINITY, |s| nearest(g, at, i, moved(sign, s)))
            };
            if end(1) >= end(-1) { 1 } else { -1 }
        }
    }
}

/// The first neighbour of FPU `i` (other than those in `touching`) that one more free
/// command of `arm` in direction `sign` would bring nearer than [`FREE_APPROACH`] while
/// closing on it: the command is not sent.
pub fn free_would_reach(
    g: &Geometry,
    at: &[[i32; 2]],
    i: usize,
    arm: usize,
    sign: i32,
    touching: &[usize],
) -> Option<usize> {
    let mut next = at[i];
    next[arm] += sign * FREE_COMMAND_STEPS;
    g.reach[i].iter().copied().find(|&j| {
        !touching.contains(&j) && {
            let after = separation(g, i, next, j, at[j]);
            after < FREE_APPROACH && after < separation(g, i, at[i], j, at[j])
        }
    })
}

/// How neighbour `j` (freed, its circuit open, still in OBSTACLE_ERROR) can make way for
/// FPU `i`, whose next free step to `next` would bring it within [`FREE_APPROACH`] of
/// `j` (an FPU caught between two: the first freed stands just beyond the clearance, on
/// the second's way out). The direction (+1 or −1) of one free command of `j`'s beta
/// that takes `j` furthest from `i` at `next`, without bringing it within
/// [`FREE_APPROACH`] of another neighbour or out of its travel; `None` if neither does.
pub fn make_way_direction(
    g: &Geometry,
    at: &[[i32; 2]],
    j: usize,
    i: usize,
    next: [i32; 2],
) -> Option<i32> {
    let now = separation(g, i, next, j, at[j]);
    [1, -1]
        .into_iter()
        .filter(|&s| {
            free_would_reach(g, at, j, 1, s, &[i]).is_none()
                && !free_would_leave_travel(g, at, j, 1, s)
        })
        .map(|s| {
            let mut q = at[j];
            q[1] += s * FREE_COMMAND_STEPS;
            (s, separation(g, i, next, j, q))
        })
        .filter(|&(_, d)| d > now)
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(s, _)| s)
}

/// Whether one more free command of `arm` in direction `sign` would take FPU `i` out of
/// its travel (or further out): the command is not sent.
pub fn free_would_leave_travel(
    g: &Geometry,
    at: &[[i32; 2]],
    i: usize,
    arm: usize,
    sign: i32,
) -> bool {
    let mut next = at[i];
    next[arm] += sign * FREE_COMMAND_STEPS;
    !in_travel(g, i, at[i], next)
}

/// Recovers from `start` with `strategy`; `fixed` FPUs never move.
pub fn recover(
    g: &Geometry,
    verifier: &Verifier,
    start: &[[i32; 2]],
    fixed: &[bool],
    strategy: Strategy,
) -> Result<Recovery, RecoveryError> {
    recover_within(g, verifier, start, fixed, strategy, None)
}

/// Per FPU, the positions (steps, `[[alpha lo, hi], [beta lo, hi]]`) its firmware can
/// report: an FPU whose counters restarted away from the datum (a power cycle, then
/// metrology) counts from there, and its counters saturate at the wire's markers (alpha
/// −10000..55535, beta ±32767) long before the datum may be reached.
pub type CountWindows = [[[i32; 2]; 2]];

/// [`recover`], no arm sent to a goal outside `windows` (it stays where it is: the
/// datum search takes it the rest of the way).
pub fn recover_within(
    g: &Geometry,
    verifier: &Verifier,
    start: &[[i32; 2]],
    fixed: &[bool],
    strategy: Strategy,
    windows: Option<&CountWindows>,
) -> Result<Recovery, RecoveryError> {
    let mut at = start.to_vec();
    let free = free_moves(g, &mut at, fixed)?;
    let first = at.clone();
    let mut moves = Vec::new();
    // DEFAULT folds everyone to SAFE first: from there no move to the datum can touch.
    let phases: &[Strategy] = if strategy == Strategy::Default {
        &[Strategy::Safe, Strategy::Default]
    } else {
        std::slice::from_ref(&strategy)
    };
    for &phase in phases {
        let mut short = rounds(g, verifier, &mut at, fixed, phase, windows, &mut moves)?;
        // A deadlock the SAFE rounds cannot untie (arms interlocked, each waiting for the
        // other): spread the grid apart, or bounce it to random SAFE places, and fold again.
        let escapes = [Strategy::Space, Strategy::RSafe(1), Strategy::RSafe(2)];
        for escape in escapes {
            if short == 0 || phase != Strategy::Safe {
                break;
            }
            rounds(g, verifier, &mut at, fixed, escape, windows, &mut moves)?;
            short = rounds(g, verifier, &mut at, fixed, phase, windows, &mut moves)?;
        }
    }
    let safe = at
        .iter()
        .map(|&p| kinematics::is_safe(crate::check::verify::angles_of(p)))
        .collect();
    Ok(Recovery {
        free,
        start: first,
        moves,
        end: at,
        safe,
    })
}

/// Up to [`MAX_MOVES`] moves of one strategy from `at` (FPUs a move leaves short, and
/// their neighbours, try more spacious goals the next time, so that the neighbours can
/// make room), appended to `moves`; `at` follows. Returns how many the last one left short.
fn rounds(
    g: &Geometry,
    verifier: &Verifier,
    at: &mut [[i32; 2]],
    fixed: &[bool],
    phase: Strategy,
    windows: Option<&CountWindows>,
    moves: &mut Vec<Plan>,
) -> Result<usize, RecoveryError> {
    let mut retry = vec![false; g.len()];
    let mut short = 0;
    for round in 0..MAX_MOVES {
        let plan = strategy_move(g, verifier, at, fixed, phase, &retry, windows)?;
        let net = plan.mv.net();
        for (p, d) in at.iter_mut().zip(&net) {
            *p = [p[0] + d[0], p[1] + d[1]];
        }
        short = plan
            .results
            .iter()
            .filter(|r| r.outcome == Outcome::Stopped)
            .count();
        let moved = net.iter().any(|d| *d != [0, 0]);
        retry = vec![false; g.len()];
        for (i, p) in plan.results.iter().enumerate() {
            if p.outcome == Outcome::Stopped {
                retry[i] = true;
                for &j in &g.reach[i] {
                    retry[j] = true;
                }
            }
        }
        if moved {
            moves.push(plan);
        }
        if short == 0
            || (!moved && round > 0)
            || matches!(phase, Strategy::Space | Strategy::RSafe(_))
        {
            break;
        }
    }
    Ok(short)
}

/// One move of a strategy from `at`.
fn strategy_move(
    g: &Geometry,
    verifier: &Verifier,
    at: &[[i32; 2]],
    fixed: &[bool],
    strategy: Strategy,
    retry: &[bool],
    windows: Option<&CountWindows>,
) -> Result<Plan, RecoveryError> {
    let t0 = std::time::Instant::now();
    let safe_steps = (SAFE_BETA_DEG * kinematics::BETA_STEPS_PER_DEGREE).floor() as i32;
    let goals: Vec<[i32; 2]> = (0..g.len())
        .map(|i| {
            let p = at[i];
            if retry[i] && !matches!(strategy, Strategy::Space | Strategy::Default) {
                return most_spacious(g, at, i, safe_steps);
            }
            match strategy {
                Strategy::Space => p,
                Strategy::Default => NEAR_DATUM,
                Strategy::Safe => [p[0], p[1].clamp(-safe_steps, safe_steps)],
                Strategy::RSafe(seed) => {
                    let t = &g.travel[i];
                    let r = |k: u64| draw(seed, i as u64, k);
                    let span = (t[0][1] - t[0][0]).max(1) as u64;
                    let alpha = t[0][0] + (r(0) % span) as i32;
                    let beta = (r(1) % (2 * safe_steps as u64 + 1)) as i32 - safe_steps;
                    [alpha, beta.clamp(t[1][0], t[1][1])]
                }
                Strategy::FSpace => most_spacious(g, at, i, safe_steps),
            }
        })
        .enumerate()
        .map(|(i, goal)| match windows.and_then(|w| w.get(i)) {
            // An arm whose goal its counters cannot report stays where it is (the datum
            // search takes it the rest of the way).
            Some(w) => [0, 1].map(|k| {
                if (w[k][0]..=w[k][1]).contains(&goal[k]) {
                    goal[k]
                } else {
                    at[i][k]
                }
            }),
            None => goal,
        })
        .collect();
    let problem = Problem {
        start: at.to_vec(),
        goals: (0..g.len())
            .map(|i| {
                if fixed[i] {
                    Goal::Fixed
                } else if goals[i] == at[i] {
                    Goal::Stay
                } else {
                    Goal::Target {
                        steps: goals[i],
                        point: g.true_fibre(i, goals[i]),
                    }
                }
            })
            .collect(),
        rejected: vec![None; g.len()],
        conflict_with: vec![None; g.len()],
        wanted: vec![None; g.len()],
    };
    match strategy {
        // Every goal but SPACE's is SAFE (or the datum), where no two FPUs can touch: the
        // ideal start for a backward plan.
        Strategy::Default | Strategy::Safe | Strategy::RSafe(_) | Strategy::FSpace => {
            scrooge::plan(g, &problem, verifier, &ScroogeOptions::default())
                .map_err(RecoveryError::Rejected)
        }
        Strategy::Space => {
            let options = DnfOptions {
                attraction: false,
                d_on: 14.0,
                max_segments: 48,
                ..DnfOptions::default()
            };
            let mut agents: Vec<Agent> = (0..g.len())
                .map(|i| Agent::new(g, i, at[i], at[i], fixed[i]))
                .collect();
            let (mv, settled) = dnf::run(g, &mut agents, &options, g.len());
            let results = problem.results(|i| settled[i]);
            finish(&problem, verifier, mv, results, t0).map_err(RecoveryError::Rejected)
        }
    }
}

/// FSPACE's goal for FPU `i`: of its current angles with beta folded to SAFE and alpha
/// turned by multiples of 30°, the one whose nearest neighbour is furthest.
/// (Neighbours are taken where they are now, so two FPUs may pick clashing goals; the
/// planner then keeps them apart and one of them stops short.)
fn most_spacious(g: &Geometry, at: &[[i32; 2]], i: usize, safe_steps: i32) -> [i32; 2] {
    let a30 = (30.0 * kinematics::ALPHA_STEPS_PER_DEGREE).round() as i32;
    let mut best = (f64::NEG_INFINITY, at[i]);
    for k in -3..=3 {
        for beta in [-safe_steps, 0, safe_steps] {
            let p = [at[i][0] + k * a30, beta];
            if !in_travel(g, i, at[i], p) {
                continue;
            }
            let d = nearest(g, at, i, p);
            if d > best.0 {
                best = (d, p);
            }
        }
    }
    best.1
}
