//! What an assignment achieved, by priority class (offered, on the plate, reachable,
//! assigned, lost to conflict, lost to planning, on target) and for the plate (FPUs on a
//! science target, on sky, parked; complete XSWITCH pairs), as numbers and as text.

use std::collections::BTreeMap;
use std::time::Duration;

use super::Mode;
use super::board::UnitKind;
use super::replan::Rounds;
use super::state::State;

impl Mode {
    /// As `fps assign` names it: `STARE`, or `XSWITCH, nod 30″ at 45°`.
    pub fn describe(&self) -> String {
        match self {
            Mode::Stare => "STARE".to_string(),
            Mode::Xswitch(o) => format!("XSWITCH, nod {}″ at {}°", o.arcsec, o.pa_deg),
        }
    }
}

/// The line `fps assign` prints before the report: the catalogue, objects read, targets
/// for the FPUs, the mode.
pub fn headline(source: &str, objects: usize, targets: usize, fpus: usize, mode: Mode) -> String {
    format!(
        "{source}: {objects} objects read; {targets} targets for {fpus} FPUs ({})",
        mode.describe()
    )
}

/// One priority class.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ClassRow {
    /// The priority (1 = highest).
    pub priority: u32,
    /// Science objects of this class in the catalogue.
    pub offered: usize,
    /// Of those, on the plate (projected within it).
    pub on_plate: usize,
    /// Of those, reachable: an FPU reaches the object (XSWITCH: two different FPUs reach
    /// the object and the nodded position).
    pub reachable: usize,
    /// Given FPUs in the target file the planner was given.
    pub assigned: usize,
    /// Reachable but not assigned: every way to take them conflicts with more valuable
    /// targets, or their FPUs were needed elsewhere.
    pub lost_to_conflict: usize,
    /// Assigned, but some fibre did not arrive in the plan.
    pub lost_to_planning: usize,
    /// Every fibre on target at the end.
    pub on_target: usize,
}

/// The whole report.
#[derive(Debug, Clone, Default)]
pub struct Report {
    /// By priority, highest first.
    pub classes: Vec<ClassRow>,
    /// FPUs of the layout.
    pub fpus: usize,
    /// FPUs that reach any science object (XSWITCH: either position of a pair).
    pub fpus_in_reach: usize,
    /// FPUs on a science target at the end (XSWITCH: object or nodded position).
    pub on_science: usize,
    /// FPUs on a sky position at the end.
    pub on_sky: usize,
    /// FPUs parked off their start so as not to block a neighbour.
    pub parked: usize,
    /// XSWITCH pairs with both fibres on target.
    pub pairs_complete: usize,
    /// XSWITCH pairs in the target file.
    pub pairs_assigned: usize,
    /// Sky fibres asked for, and placed.
    pub sky: (usize, usize),
    /// Targets the conflict check dropped from the written file (0 unless the
    /// assignment and the check disagree).
    pub check_drops: usize,
    /// Whether the assignment was planned.
    pub planned: bool,
    /// Planning rounds, the best one's number, FPUs re-offered.
    pub rounds: (usize, usize, usize),
    /// Time to assign (before planning).
    pub assign_time: Duration,
    /// Time of the rounds (planning, verification, re-offering).
    pub plan_time: Duration,
}

impl Report {
    /// The highest class's objects on target over those reachable (1 when none is).
    pub fn top_fraction(&self) -> f64 {
        self.classes.first().map_or(1.0, |c| {
            if c.reachable == 0 {
                1.0
            } else {
                c.on_target as f64 / c.reachable as f64
            }
        })
    }

    /// Builds the report of the best round.
    pub fn of(state: &State, rounds: &Rounds, offered: &super::Counts) -> Report {
        let r = &rounds.best;
        let b = &state.board;
        let mut classes: BTreeMap<u32, ClassRow> = offered
            .iter()
            .map(|(&p, &(offered, on_plate))| {
                (
                    p,
                    ClassRow {
                        priority: p,
                        offered,
                        on_plate,
                        ..ClassRow::default()
                    },
                )
            })
            .collect();
        // Which units the best round placed, and whether every fibre arrived.
        let mut fibres: Vec<(usize, usize)> = vec![(0, 0); b.units.len()];
        let mut rep = Report {
            fpus: state.inst.layout.units.len(),
            planned: r.plan.is_some(),
            rounds: (rounds.count, rounds.best_index, rounds.reoffered),
            ..Report::default()
        };
        for (f, o) in r.at.iter().enumerate() {
            let Some(o) = *o else { continue };
            let u = b.demands[b.opts[o].demand].unit;
            fibres[u].0 += 1;
            if r.reached[f] {
                fibres[u].1 += 1;
                match b.units[u].kind {
                    UnitKind::Science | UnitKind::Pair => rep.on_science += 1,
                    UnitKind::Sky => rep.on_sky += 1,
                    UnitKind::Parked => rep.parked += 1,
                }
            }
        }
        let mut in_reach = vec![false; rep.fpus];
        for (u, unit) in b.units.iter().enumerate() {
            if !matches!(unit.kind, UnitKind::Science | UnitKind::Pair) {
                if unit.kind == UnitKind::Sky && fibres[u].0 > 0 {
                    rep.sky.1 += 1;
                }
                continue;
            }
            for &d in &unit.demands {
                for &o in &b.demands[d].opts {
                    in_reach[b.opts[o].fpu] = true;
                }
            }
            let row = classes.entry(unit.priority).or_default();
            let n = unit.demands.len();
            if b.reachable(u) {
                row.reachable += 1;
                if fibres[u].0 == n {
                    row.assigned += 1;
                    if fibres[u].1 == n {
                        row.on_target += 1;
                    } else {
                        row.lost_to_planning += 1;
                    }
                } else {
                    row.lost_to_conflict += 1;
                }
            }
            if unit.kind == UnitKind::Pair && fibres[u].0 == 2 {
                rep.pairs_assigned += 1;
                if fibres[u].1 == 2 {
                    rep.pairs_complete += 1;
                }
            }
        }
        rep.fpus_in_reach = in_reach.iter().filter(|&&x| x).count();
        rep.check_drops = r
            .problem
            .rejected
            .iter()
            .filter(|w| matches!(w, Some(planner::problem::Why::TargetConflict)))
            .count();
        rep.classes = classes.into_values().collect();
        rep
    }
}

impl std::fmt::Display for Report {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let plan = |v: usize| {
            if self.planned {
                v.to_string()
            } else {
                "-".into()
            }
        };
        writeln!(
            f,
            "{:>8} {:>8} {:>8} {:>9} {:>8} {:>9} {:>9} {:>9}",
            "priority",
            "offered",
            "on plate",
            "reachable",
            "assigned",
            "conflict",
            "planning",
            "on target"
        )?;
        for c in &self.classes {
            writeln!(
                f,
                "{:>8} {:>8} {:>8} {:>9} {:>8} {:>9} {:>9} {:>9}",
                c.priority,
                c.offered,
                c.on_plate,
                c.reachable,
                c.assigned,
                c.lost_to_conflict,
                plan(c.lost_to_planning),
                plan(c.on_target)
            )?;
        }
        let pct = |a: usize, b: usize| {
            if b == 0 {
                0.0
            } else {
                100.0 * a as f64 / b as f64
            }
        };
        write!(
            f,
            "FPUs: {} in the layout, {} with a science object in reach; {}: {} science ({:.1} % of those in reach), {} sky ({} of {} asked), {} parked",
            self.fpus,
            self.fpus_in_reach,
            if self.planned {
                "on target"
            } else {
                "assigned"
            },
            self.on_science,
            pct(self.on_science, self.fpus_in_reach),
            self.on_sky,
            self.sky.1,
            self.sky.0,
            self.parked
        )?;
        if self.pairs_assigned > 0 {
            write!(
                f,
                "\nXSWITCH pairs: {} complete of {} assigned; {} FPUs in complete pairs ({:.1} % of those in reach)",
                self.pairs_complete,
                self.pairs_assigned,
                2 * self.pairs_complete,
                pct(2 * self.pairs_complete, self.fpus_in_reach)
            )?;
        }
        if self.check_drops > 0 {
            write!(
                f,
                "\nthe conflict check dropped {} targets",
                self.check_drops
            )?;
        }
        write!(
            f,
            "\nassignment {:.2} s; {} {:.2} s",
            self.assign_time.as_secs_f64(),
            if self.planned {
                format!(
                    "{} planning round(s) (best: {}, {} FPUs re-offered)",
                    self.rounds.0, self.rounds.1, self.rounds.2
                )
            } else {
                "not planned:".into()
            },
            self.plan_time.as_secs_f64()
        )
    }
}
