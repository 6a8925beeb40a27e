//! The assignments the search is measured against (the benchmark's rows):
//!
//! * tie to a random FPU — each object in catalogue order to a random free FPU that
//!   reaches it (XSWITCH: the object and the nodded position to two), as the generated
//!   fields were made; conflicts are left for the conflict check to drop;
//! * priority-greedy with the conflict check — objects in priority order, each to the
//!   first free FPU (and parity) that conflicts with nothing placed so far, the way a
//!   fiberassign-like assigner without look-ahead works.

use focal_plane::targets::TargetSet;
use planner::instrument::Instrument;

use super::board::{Board, UnitKind};
use super::rng::Rng;
use super::state::State;
use super::{Mode, Options, catalogue::Kind, catalogue::Object};

fn board(inst: &Instrument, objects: &[Object], options: &Options) -> Result<Board, String> {
    let (on_plate, _) = super::project(inst, objects, options)?;
    let nod = match options.mode {
        Mode::Stare => None,
        Mode::Xswitch(off) => {
            Some(off.on_plate(options.field.map_or(0.0, |f| f.pa_deg), options.plate_scale))
        }
    };
    let mut b = Board::new(inst);
    for p in on_plate {
        let o = &objects[p.index];
        if o.kind != Kind::Science {
            continue;
        }
        let (kind, points) = match nod {
            None => (UnitKind::Science, vec![p.point]),
            Some(v) => (UnitKind::Pair, vec![p.point, p.point + v]),
        };
        let spec = super::board::Spec {
            kind,
            weight: 1.0,
            priority: o.priority,
            object: Some(p.index),
        };
        b.add(inst, spec, &points, None);
    }
    Ok(b)
}

/// Each object to a random free FPU that reaches it; the parity left free.
pub fn random_ties(
    inst: &Instrument,
    objects: &[Object],
    options: &Options,
) -> Result<TargetSet, String> {
    let b = board(inst, objects, options)?;
    let mut rng = Rng::new(options.seed);
    let mut taken = vec![false; inst.layout.units.len()];
    let mut set = TargetSet::new(&inst.layout);
    let mut pair = 0;
    for unit in &b.units {
        let mut fpus = Vec::new();
        for &d in &unit.demands {
            let mut c: Vec<usize> = b.demands[d]
                .opts
                .iter()
                .map(|&o| b.opts[o].fpu)
                .filter(|&f| !taken[f] && !fpus.contains(&f))
                .collect();
            c.dedup();
            if c.is_empty() {
                break;
            }
            fpus.push(c[rng.below(c.len())]);
        }
        if fpus.len() < unit.demands.len() {
            continue;
        }
        let p = (unit.kind == UnitKind::Pair).then(|| {
            pair += 1;
            pair
        });
        for (&d, &f) in unit.demands.iter().zip(&fpus) {
            taken[f] = true;
            let pt = b.demands[d].point;
            set.targets.push(focal_plane::targets::Target {
                fpu: inst.layout.units[f].id,
                x_mm: pt.x,
                y_mm: pt.y,
                parity: None,
                priority: unit.priority,
                pair: p,
            });
        }
    }
    Ok(set)
}

/// Objects in priority order (catalogue order within a class), each on the first free
/// FPU and parity clear of everything placed so far.
pub fn priority_greedy(
    inst: &Instrument,
    objects: &[Object],
    options: &Options,
) -> Result<TargetSet, String> {
    let b = board(inst, objects, options)?;
    let mut order: Vec<usize> = (0..b.units.len()).collect();
    order.sort_by_key(|&u| b.units[u].priority);
    let mut state = State::new(inst, b, options.seed);
    for u in order {
        let cp = state.checkpoint();
        let ds = state.board.units[u].demands.clone();
        for d in ds {
            let first = state.board.demands[d]
                .opts
                .iter()
                .copied()
                .find(|&o| state.fits(o));
            match first {
                Some(o) => state.set(d, Some(o)),
                None => {
                    state.rollback(cp);
                    break;
                }
            }
        }
        state.commit();
    }
    Ok(super::replan::target_set(&state))
}
