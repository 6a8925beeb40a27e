//! Conflict check of a target set (seed §2.1): which FPUs' zones overlap with every FPU
//! on its target, and the beta parity that keeps zones furthest apart where the set leaves
//! it free.

use crate::contact::{self, Placed};
use crate::kinematics::{ArmAngles, Arms, Parity};
use crate::layout::Layout;
use crate::neighbours::Neighbours;
use crate::targets::TargetSet;
use crate::zones::{ZoneKind, ZoneSet};

/// What the check says about one FPU.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// No target: it stays at the rest angles.
    Unassigned,
    /// The target is outside its patrol area or travel limits (for the required parity).
    Unreachable,
    /// On target with no overlap; `clearance` is the exact distance (mm) to the nearest
    /// like zone of a neighbour.
    Clear {
        /// Chosen parity.
        parity: Parity,
        /// Angles on target.
        angles: ArmAngles,
        /// Nearest like-zone distance (mm).
        clearance: f64,
    },
    /// On target but overlapping the listed neighbours (layout ids).
    Conflict {
        /// Chosen parity.
        parity: Parity,
        /// Angles on target.
        angles: ArmAngles,
        /// Layout ids of the FPUs it overlaps.
        with: Vec<u32>,
    },
}

/// One overlapping pair.
#[derive(Debug, Clone, PartialEq)]
pub struct ConflictPair {
    /// Layout ids, `a < b`.
    pub a: u32,
    /// Second FPU.
    pub b: u32,
    /// The overlapping zones (of `a`, of `b`).
    pub zones: (ZoneKind, ZoneKind),
}

/// The check's result.
#[derive(Debug, Clone)]
pub struct ConflictReport {
    /// Per unit, in layout order.
    pub verdicts: Vec<Verdict>,
    /// Every overlapping pair.
    pub pairs: Vec<ConflictPair>,
}

impl ConflictReport {
    /// FPUs with a target that is reached without overlap.
    pub fn clear(&self) -> usize {
        self.verdicts
            .iter()
            .filter(|v| matches!(v, Verdict::Clear { .. }))
            .count()
    }

    /// FPUs in at least one conflict.
    pub fn in_conflict(&self) -> usize {
        self.verdicts
            .iter()
            .filter(|v| matches!(v, Verdict::Conflict { .. }))
            .count()
    }

    /// FPUs whose target is unreachable.
    pub fn unreachable(&self) -> usize {
        self.verdicts
            .iter()
            .filter(|v| matches!(v, Verdict::Unreachable))
            .count()
    }
}

/// Options of the check.
#[derive(Debug, Clone, Copy)]
pub struct CheckOptions {
    /// Angles of FPUs without a target.
    pub rest: ArmAngles,
    /// Ignore the parities in the set and choose all of them.
    pub free_all_parities: bool,
    /// Keep the set's parities, except where one overlaps a neighbour and the other
    /// parity does not: a target is worth more than the parity it was prepared with.
    pub free_in_conflict: bool,
}

impl Default for CheckOptions {
    fn default() -> Self {
        CheckOptions {
            rest: ArmAngles {
                alpha: 0.0,
                beta: 0.0,
            },
            free_all_parities: false,
            free_in_conflict: false,
        }
    }
}

#[derive(Clone)]
enum Choice {
    Rest(ArmAngles),
    Unreachable,
    Target {
        options: Vec<(Parity, ArmAngles)>,
        pick: usize,
    },
}

impl Choice {
    fn angles(&self) -> Option<ArmAngles> {
        match self {
            Choice::Rest(a) => Some(*a),
            Choice::Unreachable => None,
            Choice::Target { options, pick } => Some(options[*pick].1),
        }
    }
}

/// Checks a target set.
///
/// A target is taken with the parity the set gives, or with the other one where the
/// given one is outside the travel limits (it is unreachable only if both are).
///
/// Parities the set leaves free are chosen by coordinate ascent: starting from the given
/// parity (or the right-armed one), each FPU with a choice switches when that strictly
/// increases its smallest like-zone distance to its neighbours' current configurations,
/// until no choice changes (at most 8 rounds). FPUs whose targets are unreachable stay at
/// rest for the neighbours' sake.
pub fn check(
    layout: &Layout,
    zones: &ZoneSet,
    neighbours: &Neighbours,
    set: &TargetSet,
    options: CheckOptions,
) -> ConflictReport {
    check_arms(
        layout,
        &Arms::of_layout(layout),
        zones,
        neighbours,
        set,
        options,
    )
}

/// [`check`] with the given arms (one per unit, in layout order), e.g. limited to
/// narrower travel ranges than the layout's: a target outside them is unreachable.
pub fn check_arms(
    layout: &Layout,
    arms: &[Arms],
    zones: &ZoneSet,
    neighbours: &Neighbours,
    set: &TargetSet,
    options: CheckOptions,
) -> ConflictReport {
    let mut choice: Vec<Choice> = vec![Choice::Rest(options.rest); layout.units.len()];
    // Parities the set gives, which only an overlap may change.
    let mut given = vec![false; layout.units.len()];
    for t in &set.targets {
        let Some(i) = layout.index_of(t.fpu) else {
            continue;
        };
        // A given parity comes first: freed, it is the starting point of the search.
        let parities = match t.parity {
            Some(p) if options.free_in_conflict && !options.free_all_parities => {
                given[i] = true;
                vec![p, p.other()]
            }
            Some(p) if !options.free_all_parities => vec![p],
            Some(Parity::Left) => vec![Parity::Left, Parity::Right],
            _ => vec![Parity::Right, Parity::Left],
        };
        let mut opts: Vec<(Parity, ArmAngles)> = parities
            .iter()
            .filter_map(|&p| arms[i].inverse(t.position(), p).map(|a| (p, a)))
            .collect();
        // A given parity outside the travel ranges (narrower ones than the set was prepared
        // for, say): the other parity, where it reaches, rather than losing the target.
        if let (true, Some(p)) = (opts.is_empty(), t.parity) {
            opts.extend(
                arms[i]
                    .inverse(t.position(), p.other())
                    .map(|a| (p.other(), a)),
            );
        }
        choice[i] = if opts.is_empty() {
            Choice::Unreachable
        } else {
            Choice::Target {
                options: opts,
                pick: 0,
            }
        };
    }
    let placed = |i: usize, a: ArmAngles| Placed::new(&arms[i], a);
    // Coordinate ascent on the free parities.
    for _ in 0..8 {
        let mut changed = false;
        for i in 0..choice.len() {
            let Choice::Target {
                options: opts,
                pick,
            } = &choice[i]
            else {
                continue;
            };
            if opts.len() < 2 {
                continue;
            }
            let score = |a: ArmAngles| {
                let me = placed(i, a);
                neighbours.reach[i].iter().fold(f64::INFINITY, |best, &j| {
                    let other = placed(j, choice[j].angles().unwrap_or(options.rest));
                    nearer(zones, &me, &other, best)
                })
            };
            // Move only on a strict improvement of this FPU's nearest distance: that can never
            // create an overlap (every distance of the FPU grows past its old minimum), so the
            // search ends no worse than where it started.
            let current = score(opts[*pick].1);
            if given[i] && current > 0.0 {
                continue;
            }
            let other = 1 - *pick;
            if score(opts[other].1) > current {
                let best = other;
                let opts = opts.clone();
                choice[i] = Choice::Target {
                    options: opts,
                    pick: best,
                };
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    // Final exact check of every neighbour pair.
    let config: Vec<Placed> = (0..choice.len())
        .map(|i| placed(i, choice[i].angles().unwrap_or(options.rest)))
        .collect();
    let mut pairs = Vec::new();
    let mut with: Vec<Vec<u32>> = vec![Vec::new(); choice.len()];
    let mut nearest = vec![f64::INFINITY; choice.len()];
    for i in 0..choice.len() {
        for &j in neighbours.reach[i].iter().filter(|&&j| j > i) {
            let (ui, uj) = (layout.units[i].id, layout.units[j].id);
            // The fast clearance is a lower bound: positive means no contact.
            let fast = contact::clearance(zones, &config[i], &config[j]);
            let touching = fast <= 0.0 && contact::contact(zones, &config[i], &config[j]).is_some();
            if touching {
                let z = contact::contact(zones, &config[i], &config[j]).expect("just found");
                pairs.push(ConflictPair {
                    a: ui,
                    b: uj,
                    zones: z,
                });
                with[i].push(uj);
                with[j].push(ui);
            } else if fast < nearest[i].max(nearest[j]) {
                let d = contact::distance(zones, &config[i], &config[j]);
                nearest[i] = nearest[i].min(d);
                nearest[j] = nearest[j].min(d);
            }
        }
    }
    let verdicts = choice
        .iter()
        .enumerate()
        .map(|(i, c)| match c {
            Choice::Rest(_) => Verdict::Unassigned,
            Choice::Unreachable => Verdict::Unreachable,
            Choice::Target { options: o, pick } => {
                let (parity, angles) = o[*pick];
                if with[i].is_empty() {
                    Verdict::Clear {
                        parity,
                        angles,
                        clearance: nearest[i],
                    }
                } else {
                    Verdict::Conflict {
                        parity,
                        angles,
                        with: with[i].clone(),
                    }
                }
            }
        })
        .collect();
    ConflictReport { verdicts, pairs }
}

/// `min(best, exact distance)`, skipping the exact computation when the fast lower bound
/// already shows it cannot be smaller.
fn nearer(zones: &ZoneSet, a: &Placed, b: &Placed, best: f64) -> f64 {
    if contact::clearance(zones, a, b) >= best {
        best
    } else {
        best.min(contact::distance(zones, a, b))
    }
}
