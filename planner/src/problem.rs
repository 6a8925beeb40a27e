//! The planners' common frame: a problem (start, goals, fixed FPUs) and a plan (the move,
//! every FPU's outcome and why, and the independent verification's report).

use std::time::{Duration, Instant};

use focal_plane::conflict::{self, CheckOptions, Verdict};
use focal_plane::geometry::Point;
use focal_plane::kinematics::{self, ArmAngles, Arms};
use focal_plane::layout::Layout;
use focal_plane::neighbours::Neighbours;
use focal_plane::targets::TargetSet;
use focal_plane::zones::ZoneSet;

use crate::check::outcomes::Claim;
use crate::check::pathfile::{FpuPath, Outcome, PathFile, TargetPoint};
use crate::check::verify::{Report, Verifier};
use crate::model::waveform::Move;

/// Where one FPU should go.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Goal {
    /// No target: stay where it starts.
    Stay,
    /// Locked or broken: a fixed obstacle.
    Fixed,
    /// A fibre target, as step counts.
    Target {
        /// Alpha and beta step counts on target.
        steps: [i32; 2],
        /// The fibre position (mm).
        point: Point,
    },
}

/// Why an FPU does not end on a target.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Why {
    /// No target was given.
    NoTarget,
    /// The target is outside its patrol area or limits.
    OutOfReach,
    /// On target it would overlap a neighbour's target; the other one was kept.
    TargetConflict,
    /// The planner could not bring it to the target without risking a contact.
    Deadlock,
    /// It is fixed.
    Fixed,
}

/// A planning problem.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// Start step counts, per FPU in layout order.
    pub start: Vec<[i32; 2]>,
    /// Goals, per FPU.
    pub goals: Vec<Goal>,
    /// Targets dropped before planning (unreachable or conflicting), per FPU.
    pub rejected: Vec<Option<Why>>,
    /// The fibre target each FPU was given, kept or dropped (mm).
    pub wanted: Vec<Option<Point>>,
    /// For a target dropped in conflict: the FPU (layout index) it conflicted with, so
    /// that reports can say "conflict with FPU 213" (reporting only; planners ignore it).
    pub conflict_with: Vec<Option<usize>>,
}

/// Steps of conventional angles.
pub fn steps_of(a: ArmAngles) -> [i32; 2] {
    [
        kinematics::alpha_steps(a.alpha),
        kinematics::beta_steps(a.beta),
    ]
}

/// Home: both arms at their datums.
pub const DATUM: [i32; 2] = [0, 0];

impl Problem {
    /// Every FPU from `start` to the targets of `set`, after the conflict check: of each
    /// overlapping group the FPU with most overlaps is dropped first (then the lower
    /// priority, then the higher id) until no overlap remains; unreachable targets are
    /// dropped (outside `arms`' limits, the ranges plans keep to); `fixed` lists layout
    /// indices that must not move.
    pub fn from_targets(
        layout: &Layout,
        arms: &[Arms],
        zones: &ZoneSet,
        neighbours: &Neighbours,
        set: &TargetSet,
        start: Vec<[i32; 2]>,
        fixed: &[usize],
    ) -> Problem {
        let n = layout.units.len();
        let rest = start.first().copied().unwrap_or(DATUM);
        let options = CheckOptions {
            rest: ArmAngles {
                alpha: kinematics::alpha_deg(rest[0]),
                beta: kinematics::beta_deg(rest[1]),
            },
            free_all_parities: false,
            free_in_conflict: true,
        };
        let report = conflict::check_arms(layout, arms, zones, neighbours, set, options);
        let mut goals = vec![Goal::Stay; n];
        let mut rejected = vec![None; n];
        let mut conflict_with = vec![None; n];
        let mut overlaps: Vec<Vec<usize>> = vec![Vec::new(); n];
        let point_of = |i: usize| {
            let id = layout.units[i].id;
            set.targets
                .iter()
                .find(|t| t.fpu == id)
                .map(|t| (t.position(), t.priority))
        };
        let wanted: Vec<Option<Point>> = (0..n).map(|i| point_of(i).map(|p| p.0)).collect();
        for (i, v) in report.verdicts.iter().enumerate() {
            match v {
                Verdict::Unassigned => rejected[i] = Some(Why::NoTarget),
                Verdict::Unreachable => rejected[i] = Some(Why::OutOfReach),
                Verdict::Clear { angles, .. } | Verdict::Conflict { angles, .. } => {
                    let point = point_of(i).map_or(Point::new(0.0, 0.0), |p| p.0);
                    goals[i] = Goal::Target {
                        steps: crate::model::ranges::counts_inside(&arms[i], steps_of(*angles)),
                        point,
                    };
                    if let Verdict::Conflict { with, .. } = v {
                        overlaps[i] = with.iter().filter_map(|&id| layout.index_of(id)).collect();
                    }
                }
            }
        }
        // Drop the most-overlapping FPU until no overlap remains.
        loop {
            let worst = (0..n)
                .filter(|&i| !overlaps[i].is_empty())
                .max_by_key(|&i| {
                    let prio = point_of(i).map_or(u32::MAX, |p| p.1);
                    (overlaps[i].len(), prio, std::cmp::Reverse(usize::MAX - i))
                });
            let Some(w) = worst else { break };
            conflict_with[w] = overlaps[w].first().copied();
            for j in std::mem::take(&mut overlaps[w]) {
                overlaps[j].retain(|&k| k != w);
            }
            goals[w] = Goal::Stay;
            rejected[w] = Some(Why::TargetConflict);
        }
        for &i in fixed {
            goals[i] = Goal::Fixed;
            rejected[i] = Some(Why::Fixed);
        }
        drop_targets_on_resting(
            arms,
            zones,
            neighbours,
            &start,
            &mut goals,
            &mut rejected,
            &mut conflict_with,
        );
        Problem {
            start,
            goals,
            rejected,
            wanted,
            conflict_with,
        }
    }

    /// Where each FPU should end.
    pub fn end(&self) -> Vec<[i32; 2]> {
        self.goals
            .iter()
            .zip(&self.start)
            .map(|(g, s)| match g {
                Goal::Target { steps, .. } => *steps,
                Goal::Stay | Goal::Fixed => *s,
            })
            .collect()
    }

    /// Every FPU's result, given which FPUs with a target reached it.
    pub fn results(&self, reached: impl Fn(usize) -> bool) -> Vec<FpuResult> {
        let r = |outcome, why| FpuResult { outcome, why };
        (0..self.goals.len())
            .map(|i| match (self.goals[i], self.rejected[i]) {
                (Goal::Target { .. }, _) if reached(i) => r(Outcome::Reached, None),
                (Goal::Target { .. }, _) => r(Outcome::Stopped, Some(Why::Deadlock)),
                (Goal::Fixed, _) => r(Outcome::Fixed, Some(Why::Fixed)),
                (Goal::Stay, Some(Why::OutOfReach)) => {
                    r(Outcome::Unreachable, Some(Why::OutOfReach))
                }
                (Goal::Stay, Some(Why::TargetConflict)) => {
                    r(Outcome::Stopped, Some(Why::TargetConflict))
                }
                (Goal::Stay, _) => r(Outcome::NotAssigned, Some(Why::NoTarget)),
            })
            .collect()
    }

    /// The fibre target FPU `i` was given (the kept goal's, else the dropped one's).
    pub fn target(&self, i: usize) -> Option<Point> {
        match self.goals[i] {
            Goal::Target { point, .. } => Some(point),
            _ => self.wanted[i],
        }
    }

    /// FPUs with a target to plan for.
    pub fn assigned(&self) -> usize {
        self.goals
            .iter()
            .filter(|g| matches!(g, Goal::Target { .. }))
            .count()
    }
}

/// An FPU that stays where it starts (its target dropped, or none, or fixed) may stand on
/// a neighbour's target: that target cannot be reached either. Drops such targets until
/// none is left (each drop leaves one more FPU resting, which may stand on another).
fn drop_targets_on_resting(
    arms: &[Arms],
    zones: &ZoneSet,
    neighbours: &Neighbours,
    start: &[[i32; 2]],
    goals: &mut [Goal],
    rejected: &mut [Option<Why>],
    conflict_with: &mut [Option<usize>],
) {
    use focal_plane::contact::{self, Placed};
    let placed =
        |i: usize, steps: [i32; 2]| Placed::new(&arms[i], crate::check::verify::angles_of(steps));
    loop {
        let mut dropped = false;
        for i in 0..goals.len() {
            let Goal::Target { steps, .. } = goals[i] else {
                continue;
            };
            let me = placed(i, steps);
            let blocker = neighbours.reach[i].iter().copied().find(|&j| {
                !matches!(goals[j], Goal::Target { .. })
                    && contact::contact(zones, &me, &placed(j, start[j])).is_some()
            });
            if let Some(j) = blocker {
                goals[i] = Goal::Stay;
                rejected[i] = Some(Why::TargetConflict);
                conflict_with[i] = Some(j);
                dropped = true;
            }
        }
        if !dropped {
            break;
        }
    }
}

/// One FPU's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FpuResult {
    /// What happened.
    pub outcome: Outcome,
    /// Why, when it is not on a target.
    pub why: Option<Why>,
}

/// A planned and verified move.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The forward waveforms from the problem's start.
    pub mv: Move,
    /// Per FPU.
    pub results: Vec<FpuResult>,
    /// Independent verification of `mv`.
    pub report: Report,
    /// Time spent planning (including waveform generation).
    pub planning: Duration,
    /// Time spent in verification.
    pub verification: Duration,
}

impl Plan {
    /// FPUs that end on their targets.
    pub fn reached(&self) -> usize {
        self.results
            .iter()
            .filter(|r| r.outcome == Outcome::Reached)
            .count()
    }

    /// XSWITCH pairs of `set` with both fibres on target, and all its pairs; `None` when
    /// the set has no pairs.
    pub fn pairs(&self, layout: &Layout, set: &TargetSet) -> Option<(usize, usize)> {
        self.pairs_where(layout, set, |_| true)
    }

    /// Like [`Plan::pairs`], over the pairs both of whose targets `problem` kept.
    pub fn kept_pairs(
        &self,
        layout: &Layout,
        set: &TargetSet,
        problem: &Problem,
    ) -> Option<(usize, usize)> {
        self.pairs_where(layout, set, |i| {
            matches!(problem.goals[i], Goal::Target { .. })
        })
    }

    fn pairs_where(
        &self,
        layout: &Layout,
        set: &TargetSet,
        keep: impl Fn(usize) -> bool,
    ) -> Option<(usize, usize)> {
        let mut by_pair: std::collections::BTreeMap<u32, Vec<usize>> = Default::default();
        for t in &set.targets {
            if let (Some(p), Some(i)) = (t.pair, layout.index_of(t.fpu)) {
                by_pair.entry(p).or_default().push(i);
            }
        }
        by_pair.retain(|_, v| v.iter().all(|&i| keep(i)));
        (!by_pair.is_empty()).then(|| {
            let both = by_pair
                .values()
                .filter(|v| {
                    v.iter()
                        .all(|&i| self.results[i].outcome == Outcome::Reached)
                })
                .count();
            (both, by_pair.len())
        })
    }

    /// Why FPU `i` does not end on a target, in words for the path file ("conflict with
    /// FPU 213", "beyond reach"); `None` when it is on target.
    pub fn why(&self, layout: &Layout, problem: &Problem, i: usize) -> Option<String> {
        let r = self.results[i];
        if r.outcome == Outcome::Reached {
            return None;
        }
        Some(match r.why? {
            Why::NoTarget => "no target".into(),
            Why::OutOfReach => "beyond reach".into(),
            Why::TargetConflict => match problem.conflict_with.get(i).copied().flatten() {
                Some(j) => format!("conflict with FPU {}", layout.units[j].id),
                None => "conflict with a neighbour".into(),
            },
            Why::Deadlock => "stopped short: no collision-free way to the target found".into(),
            Why::Fixed => "fixed: locked or broken".into(),
        })
    }

    /// The path file of this plan.
    pub fn to_path_file(&self, layout: &Layout, problem: &Problem, source: &str) -> PathFile {
        let fpus = layout
            .units
            .iter()
            .enumerate()
            .map(|(i, u)| FpuPath {
                fpu: u.id,
                start_steps: problem.start[i],
                target: problem.target(i).map(|p| TargetPoint {
                    x_mm: p.x,
                    y_mm: p.y,
                }),
                outcome: self.results[i].outcome,
                why: self.why(layout, problem, i),
                segments: self.mv.waveforms[i].clone(),
            })
            .collect();
        PathFile {
            format: crate::check::pathfile::FORMAT.into(),
            version: crate::check::pathfile::VERSION,
            layout: source.into(),
            segment_ms: 125.0,
            fpus,
        }
    }
}

/// A plan that failed the independent verification: never executed.
#[derive(Debug, Clone)]
pub struct Rejected {
    /// What verification found (boxed: a `Result`'s error stays small).
    pub report: Box<Report>,
    /// Which pose, arm, value and limit of each limit breach the report counts.
    pub breaches: Vec<crate::check::verify::Breach>,
}

impl std::fmt::Display for Rejected {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the plan failed independent verification: {} collisions, {} limit breaches, {} rule violations, {} false outcome labels{}",
            self.report.collisions.len(),
            self.report.limits.len(),
            self.report.rules.len(),
            self.report.outcomes.len(),
            self.report
                .shape
                .as_ref()
                .map_or(String::new(), |s| format!(", {s}"))
        )?;
        // (Driver ids: the layout is not at hand here.)
        if let Some(b) = self.breaches.first() {
            write!(
                f,
                "; first limit breach: {}",
                b.describe(b.fpu as u32, "the ranges plans keep to")
                    .replacen("FPU ", "FPU driver id ", 1)
            )?;
        }
        if let Some(c) = self.report.collisions.first() {
            write!(
                f,
                "; first collision: FPU driver ids {} and {} in segment {} at {:.2}",
                c.a, c.b, c.segment, c.at
            )?;
        }
        if let Some((i, v)) = self.report.rules.first() {
            write!(
                f,
                "; first rule violation: FPU driver id {i}, {} segment {}: {:?}",
                crate::check::verify::ARM_NAMES[v.arm],
                v.segment,
                v.rule
            )?;
        }
        if let Some((i, why)) = self.report.outcomes.first() {
            write!(f, "; first false label, FPU driver id {i}: {why}")?;
        }
        Ok(())
    }
}

impl std::error::Error for Rejected {}

/// An FPU labelled stopped whose fibre ends within the positioning tolerance of its target
/// after all is on it: reached (a planner that stopped it a step or two short of its goal
/// steps, or a conflict that kept it where its target already lay).
/// Labels follow where FPUs end, as the verification judges them.
fn on_target_is_reached(
    problem: &Problem,
    verifier: &Verifier,
    mv: &Move,
    mut results: Vec<FpuResult>,
) -> Vec<FpuResult> {
    let net = mv.net();
    for (i, r) in results.iter_mut().enumerate() {
        let (Outcome::Stopped, Some(target), Some(arms), Some(d)) = (
            r.outcome,
            problem.target(i),
            verifier.arms().get(i),
            net.get(i),
        ) else {
            continue;
        };
        let end = [problem.start[i][0] + d[0], problem.start[i][1] + d[1]];
        if arms
            .fibre(kinematics::angles_of_steps(end))
            .distance(target)
            <= verifier.tolerance_mm()
        {
            *r = FpuResult {
                outcome: Outcome::Reached,
                why: None,
            };
        }
    }
    results
}

/// Verifies a planned move and wraps it up; a move that fails is never returned as a plan.
pub fn finish(
    problem: &Problem,
    verifier: &Verifier,
    mv: Move,
    results: Vec<FpuResult>,
    t0: Instant,
) -> Result<Plan, Rejected> {
    let planning = t0.elapsed();
    let results = on_target_is_reached(problem, verifier, &mv, results);
    let t1 = Instant::now();
    let claims: Vec<Claim> = results
        .iter()
        .enumerate()
        .map(|(i, r)| Claim {
            outcome: r.outcome,
            target: problem.target(i),
        })
        .collect();
    let report = verifier.verify_claims(&problem.start, &mv, &claims);
    let verification = t1.elapsed();
    if !report.ok() {
        let breaches = if report.limits.is_empty() {
            Vec::new()
        } else {
            verifier.range_findings(&problem.start, &mv).breaches
        };
        return Err(Rejected {
            report: Box::new(report),
            breaches,
        });
    }
    Ok(Plan {
        mv,
        results,
        report,
        planning,
        verification,
    })
}
