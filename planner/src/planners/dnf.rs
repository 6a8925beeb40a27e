//! DNF, the discretised navigation function (seed §3.1), with the tiptoe final phase
//! (seed §3.2), planned forwards from the start.
//!
//! Each segment every FPU's potential Ψ = attraction to its target + Σ over neighbours of
//! the repulsion between key points (fibre holder, metrology zone, elbow, datum actuator:
//! the ten pairs of the seed's eq. 3) is differentiated by chain derivatives of the
//! kinematics into motor demands (∂Ψ/∂α, ∂Ψ/∂β), and the moves on the speed ladder are
//! ranked by how far they descend: the attraction in time, the repulsion linearised along
//! the demand. The engine takes the best move that keeps the FPU able to brake without
//! touching anyone, so plans are collision-free by construction.
//!
//! The attraction is the segment in which the FPU would be done, i.e. when its later arm
//! arrives, with ties going to alpha progress and to a beta arm that stays still. So an
//! FPU turns alpha first with beta folded (where it sweeps little of its neighbours'
//! patrol areas) and unfolds beta only when it must to finish with alpha (`beta_lead`).
//! Without it both arms race to their targets and unfolded betas block those still
//! turning: about 58 % of the real fields' targets are reached, with it about 76 %.
//!
//! Time is the other resource: a fresh field's longest alpha turns take about two thirds
//! of the 255 segments. An FPU at rest waits to set off until it needs `start_slack`
//! segments less than the longest move would take unobstructed, so that FPUs arrive
//! together near the end instead of the short moves parking unfolded early in the way of
//! the long ones (about 88 %). An FPU that can no longer arrive before everyone brakes
//! stops for good rather than wander in others' way.
//!
//! An FPU refused its best move `evade_after` segments in a row gives way for a while
//! (attraction off, repulsion only, like SPACE). Within `tiptoe_segments` of its target
//! the repulsion is switched off and the FPU heads straight in, slowly; the engine's
//! braking check is the tiptoe collision zone (larger than the stopping distance) and
//! stops any FPU whose zone would overlap. The seed's pincer freeze (an FPU with two or
//! more neighbours inside the switch-on distance D only brakes) is available but off:
//! the braking check already excludes pincer collisions, and freezing costs targets.
//!
//! The repulsive term is eq. 2's min(0, (r² − D²)/(r² − d²)), squared so that it grows
//! from 0 at D to infinity at d. With the engine guaranteeing safety it only has to steer
//! FPUs apart; a light weight (λ = 1 segment) does that best, a heavy one makes them
//! dawdle.

use std::time::Instant;

use focal_plane::contact::Placed;
use focal_plane::geometry::Point;
use focal_plane::zones::{Core, ZoneKind};

use crate::check::verify::Verifier;
use crate::model::motion::{ArmState, ArmStep};
use crate::model::waveform::Move;
use crate::planners::engine::{self, Agent, Geometry, Policy, RunOptions, View};
use crate::problem::{Goal, Plan, Problem, Rejected, finish};

/// Tunable constants of the navigation function.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DnfOptions {
    /// Weight of the attraction (per segment still needed).
    pub lambda_attract: f64,
    /// Weight of each repulsive key-point pair.
    pub lambda_repel: f64,
    /// Switch-on distance of the repulsion (mm, between key points).
    pub d_on: f64,
    /// Safety distance where the repulsion becomes infinite (mm).
    pub d_safe: f64,
    /// Freeze an FPU with at least this many encroaching neighbours (0: never). The
    /// seed needs it against pincer collisions; here the engine's braking check already
    /// excludes them, and freezing costs targets (see the planner benchmark), so it is
    /// off by default.
    pub pincer: usize,
    /// Tiptoe when the target is at most this many segments away.
    pub tiptoe_segments: u32,
    /// Fastest rung while tiptoeing.
    pub tiptoe_rung: i8,
    /// Longest move (segments).
    pub max_segments: usize,
    /// Attraction off: FPUs only spread apart (the SPACE recovery strategy).
    pub attraction: bool,
    /// An FPU refused this many segments in a row gives way (0: never)…
    pub evade_after: u32,
    /// …for this many segments plus a random share of as many again.
    pub evade_for: usize,
    /// Beta stays still until alpha needs at most this many segments more than beta
    /// (`None`: both arms head for the target at once, attraction as their sum of
    /// segments to go).
    pub beta_lead: Option<u32>,
    /// An FPU at rest waits until it needs at most this many segments less than are left
    /// before the longest move would end unobstructed (`None`: everyone sets off at
    /// once).
    pub start_slack: Option<u32>,
}

impl Default for DnfOptions {
    fn default() -> Self {
        DnfOptions {
            lambda_attract: 1.0,
            lambda_repel: 1.0,
            d_on: 9.0,
            d_safe: 2.0,
            pincer: 0,
            tiptoe_segments: 12,
            tiptoe_rung: 2,
            max_segments: crate::model::waveform::MAX_SEGMENTS,
            attraction: true,
            evade_after: 4,
            evade_for: 12,
            beta_lead: Some(0),
            start_slack: Some(15),
        }
    }
}

/// The four key points of an FPU type, in the beta frame (elbow at (l2, 0)).
#[derive(Debug, Clone, Copy)]
struct KeyPoints {
    metrology: Point,
    datum: Point,
    elbow: Point,
}

fn centroid(core: &Core) -> Point {
    match core {
        Core::Point(p) => *p,
        Core::Polygon(v) => {
            let s = v.iter().fold(Point::default(), |a, &p| a + p);
            s * (1.0 / v.len() as f64)
        }
    }
}

impl KeyPoints {
    fn of(g: &Geometry) -> KeyPoints {
        let find = |k: ZoneKind, default: Point| {
            g.zones
                .zones
                .iter()
                .find(|z| z.kind == k)
                .map_or(default, |z| centroid(&z.core))
        };
        let l2 = g.zones.l2;
        KeyPoints {
            metrology: find(ZoneKind::Metrology, Point::new(2.0, 0.0)),
            datum: find(ZoneKind::Datum, Point::new(l2 - 1.0, 0.0)),
            elbow: Point::new(l2, 0.0),
        }
    }
}

/// Key points of one placed FPU in the focal plane: fibre, metrology, elbow, datum.
fn key_points(kp: &KeyPoints, p: &Placed) -> [Point; 4] {
    [
        p.beta.apply(Point::default()),
        p.beta.apply(kp.metrology),
        p.beta.apply(kp.elbow),
        p.beta.apply(kp.datum),
    ]
}

/// Weight of alpha's own segments to go in the attraction, beside the completion time.
const ALPHA_PROGRESS: f64 = 0.5;
/// Cost per rung of beta speed in the attraction: small, it only breaks ties, yet without
/// it beta unfolds at once and half the targets are lost.
const BETA_MOTION: f64 = 0.05;

/// The key-point pairs of eq. 3 (indices into [`key_points`]).
const PAIRS: [(usize, usize); 10] = [
    (0, 0),
    (0, 1),
    (1, 0),
    (1, 1),
    (2, 1),
    (1, 2),
    (3, 3),
    (3, 2),
    (2, 3),
    (2, 2),
];

struct Dnf {
    o: DnfOptions,
    /// The segment from which everyone brakes.
    brake_from: usize,
    /// The segment the waiting FPUs time their start against.
    deadline: usize,
    kp: KeyPoints,
}

impl Dnf {
    /// Repulsion of distance `r` and its derivative dR/dr.
    fn repulsion(&self, r: f64) -> (f64, f64) {
        let (dd, ds) = (self.o.d_on, self.o.d_safe.min(self.o.d_on * 0.99));
        if r >= dd {
            return (0.0, 0.0);
        }
        let r = r.max(ds + 1e-3);
        let (r2, d2, s2) = (r * r, dd * dd, ds * ds);
        let f = (r2 - d2) / (r2 - s2);
        // d f / d r = 2r (d2 − s2) / (r2 − s2)²
        let df = 2.0 * r * (d2 - s2) / ((r2 - s2) * (r2 - s2));
        (f * f, 2.0 * f * df)
    }

    /// ∂Ψ_rep/∂(alpha steps, beta steps) and the number of encroaching neighbours.
    fn repulsive_gradient(&self, view: &View<'_>, i: usize) -> ([f64; 2], usize) {
        let g = view.geometry;
        let a = &view.agents[i];
        // The tracks hold the placements already: now for this FPU, after the
        // neighbour's committed next segment for the others.
        let mine = key_points(&self.kp, a.track.placed(0));
        let centre = g.arms[i].centre;
        let elbow = mine[2];
        let per_alpha = (1.0 / focal_plane::kinematics::ALPHA_STEPS_PER_DEGREE).to_radians();
        let per_beta = (1.0 / focal_plane::kinematics::BETA_STEPS_PER_DEGREE).to_radians();
        // Angles turn clockwise in the layout frame: a point p moves by −perp(p − pivot).
        let d_alpha = |p: Point| {
            let v = p - centre;
            Point::new(v.y, -v.x) * per_alpha
        };
        let d_beta = |p: Point, k: usize| {
            if k == 2 {
                return Point::default();
            }
            let v = p - elbow;
            Point::new(v.y, -v.x) * per_beta
        };
        let mut grad = [0.0, 0.0];
        let mut close = 0;
        for &j in &g.reach[i] {
            let b = &view.agents[j];
            let other = key_points(&self.kp, b.track.placed(1));
            let mut near = false;
            for &(ki, kj) in &PAIRS {
                let diff = mine[ki] - other[kj];
                let r = diff.norm();
                if r >= self.o.d_on || r == 0.0 {
                    continue;
                }
                near = true;
                let (_, dr) = self.repulsion(r);
                let u = diff * (1.0 / r);
                let (da, db) = (d_alpha(mine[ki]), d_beta(mine[ki], ki));
                grad[0] += self.o.lambda_repel * dr * (u.x * da.x + u.y * da.y);
                grad[1] += self.o.lambda_repel * dr * (u.x * db.x + u.y * db.y);
            }
            close += usize::from(near);
        }
        (grad, close)
    }

    /// Attraction of a choice, from each arm's segments to go after it (`ta`, `tb`) and
    /// beta's state after it. With a beta lead the FPU is done when its later arm is;
    /// among choices done equally soon alpha progress counts, and a beta arm that moves
    /// (sweeping the neighbours' patrol areas) costs a little, so beta stays folded
    /// until alpha's remaining turn calls for it.
    fn attraction(&self, ta: u32, tb: u32, y: ArmState) -> f64 {
        match self.o.beta_lead {
            None => (ta + tb) as f64,
            Some(m) => {
                let done = ta.max(tb + m) as f64;
                done + ALPHA_PROGRESS * ta as f64 + BETA_MOTION * f64::from(y.rung.unsigned_abs())
            }
        }
    }

    /// Whether agent `i`, needing `need` more segments, stays at rest for now: it has
    /// time to spare and, set off late, it does not stand in the way of those with far
    /// to go.
    fn waits(&self, view: &View<'_>, i: usize, need: u32) -> bool {
        let Some(slack) = self.o.start_slack else {
            return false;
        };
        let a = &view.agents[i];
        let at_rest = a.state[0].rung == 0 && a.state[1].rung == 0;
        let left = self.deadline.saturating_sub(view.segment);
        at_rest && (need + slack) as usize <= left
    }
}

impl Policy for Dnf {
    fn propose(&self, view: &View<'_>, i: usize, out: &mut Vec<[ArmStep; 2]>) {
        let a = &view.agents[i];
        let ladder = &view.geometry.ladder;
        let brake = [a.state[0].brake(ladder), a.state[1].brake(ladder)];
        if a.settled() && self.o.attraction {
            out.push(brake);
            return;
        }
        let to_go = [0, 1].map(|k| a.state[k].time_to_go(ladder, a.goal[k]));
        // A blocked FPU gives way for a while: attraction off, like SPACE.
        let attraction = self.o.attraction && a.evade_until <= view.segment;
        let need = to_go[0].max(to_go[1]);
        let tiptoe = attraction && need <= self.o.tiptoe_segments;
        if attraction && need as usize > self.brake_from.saturating_sub(view.segment) {
            // Too late to arrive: it stops for good rather than wander in others' way.
            out.push(brake);
            return;
        }
        if attraction && self.waits(view, i, need) {
            out.push(brake);
            return;
        }
        let (grad, close) = if tiptoe {
            ([0.0, 0.0], 0)
        } else {
            self.repulsive_gradient(view, i)
        };
        if !tiptoe && self.o.pincer > 0 && close >= self.o.pincer {
            out.push(brake);
            return;
        }
        let mut opts = [Vec::new(), Vec::new()];
        for (k, o) in opts.iter_mut().enumerate() {
            a.state[k].options(ladder, a.goal[k], o);
            if tiptoe {
                o.retain(|o| o.next.rung.abs() <= self.o.tiptoe_rung);
            }
        }
        // Each arm's segments to go after each of its choices, computed once.
        let times = [0, 1].map(|k| {
            opts[k]
                .iter()
                .map(|o| o.next.time_to_go(ladder, a.goal[k]))
                .collect::<Vec<u32>>()
        });
        let mut scored: Vec<([ArmStep; 2], f64)> = Vec::with_capacity(25);
        for (&x, &ta) in opts[0].iter().zip(&times[0]) {
            for (&y, &tb) in opts[1].iter().zip(&times[1]) {
                let attract = if attraction {
                    self.attraction(ta, tb, y.next)
                } else {
                    0.0
                };
                // Where braking from the choice would leave the arms: the displacement the
                // repulsion is linearised along.
                let da = (x.next.stopping_point(ladder) - a.state[0].pos) as f64;
                let db = (y.next.stopping_point(ladder) - a.state[1].pos) as f64;
                let repel = grad[0] * da + grad[1] * db;
                scored.push(([x, y], self.o.lambda_attract * attract + repel));
            }
        }
        scored.sort_by(|p, q| p.1.total_cmp(&q.1));
        out.extend(scored.into_iter().map(|s| s.0));
    }
}

/// Plans `problem` forwards with DNF and tiptoe, and verifies the result.
pub fn plan(
    g: &Geometry,
    problem: &Problem,
    verifier: &Verifier,
    options: &DnfOptions,
) -> Result<Plan, Rejected> {
    let t0 = Instant::now();
    let end = problem.end();
    let mut agents: Vec<Agent> = (0..g.len())
        .map(|i| {
            let fixed = matches!(problem.goals[i], Goal::Fixed);
            Agent::new(g, i, problem.start[i], end[i], fixed)
        })
        .collect();
    let (mv, settled) = run(g, &mut agents, options, end.len());
    let results = problem.results(|i| settled[i]);
    finish(problem, verifier, mv, results, t0)
}

/// The segment waiting FPUs time their start against: when the longest move would end if
/// nothing were in its way (so that it sets off at once), at most when everyone brakes.
fn deadline(g: &Geometry, agents: &[Agent], o: &DnfOptions, brake_from: usize) -> usize {
    if o.start_slack.is_none() {
        return brake_from;
    }
    let need = agents
        .iter()
        .filter(|a| !a.fixed)
        .map(|a| {
            (0..2)
                .map(|k| a.state[k].time_to_go(&g.ladder, a.goal[k]))
                .max()
                .unwrap_or(0)
        })
        .max()
        .unwrap_or(0);
    brake_from.min(need as usize)
}

/// Runs DNF agents forwards; every FPU brakes to rest before the segment limit. Returns
/// the move and which agents ended settled on their goals.
pub(crate) fn run(
    g: &Geometry,
    agents: &mut [Agent],
    options: &DnfOptions,
    n: usize,
) -> (Move, Vec<bool>) {
    let brake_from = options
        .max_segments
        .saturating_sub(g.ladder.top() as usize + 1);
    let policy = Dnf {
        o: *options,
        kp: KeyPoints::of(g),
        deadline: deadline(g, agents, options, brake_from),
        brake_from,
    };
    let run = RunOptions {
        max_segments: options.max_segments,
        brake_from,
        patience: 16,
        evade_after: options.evade_after,
        evade_for: options.evade_for,
        seed: 0,
    };
    let taken = engine::run(g, agents, &policy, run);
    let mv = Move {
        waveforms: (0..n)
            .map(|i| taken[i].iter().map(|c| [c[0].steps, c[1].steps]).collect())
            .collect(),
    };
    (mv, agents.iter().map(Agent::settled).collect())
}
