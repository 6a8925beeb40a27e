//! FPUs left without a target rest at the start, and the conflict check drops any
//! neighbour's target that touches a resting arm. Such an FPU is given work instead: an
//! object it reaches that is still free, else a parking place clear of everyone; only if
//! neither fits does the touching neighbour give up its target (the lowest weight first).

use super::board::UnitKind;
use super::sky;
use super::state::State;

/// Rounds of repair (each can leave a new FPU resting).
const ROUNDS: usize = 6;

/// Repairs every resting FPU a neighbour's target touches. Returns the units dropped.
pub fn rest(state: &mut State) -> usize {
    let mut dropped = 0;
    for _ in 0..ROUNDS {
        let mut changed = false;
        for r in 0..state.at.len() {
            if state.at[r].is_some() || state.touching_rest(r).is_empty() {
                continue;
            }
            changed = true;
            if take_free_object(state, r) || park(state, r) {
                continue;
            }
            let mut units: Vec<usize> = state
                .touching_rest(r)
                .iter()
                .map(|&o| state.board.demands[state.board.opts[o].demand].unit)
                .collect();
            units.sort_unstable();
            units.dedup();
            units.sort_by(|&a, &b| {
                state.board.units[a]
                    .weight
                    .total_cmp(&state.board.units[b].weight)
            });
            for u in units {
                state.unplace(u);
                dropped += 1;
                if state.touching_rest(r).is_empty() {
                    break;
                }
            }
        }
        state.commit();
        if !changed {
            break;
        }
    }
    dropped
}

/// Gives resting FPU `r` the most valuable free single-demand unit it can take.
fn take_free_object(state: &mut State, r: usize) -> bool {
    if state.inst.layout.units[r].locked {
        return false;
    }
    let mut opts: Vec<usize> = state.board.by_fpu[r]
        .iter()
        .copied()
        .filter(|&o| {
            let u = state.board.demands[state.board.opts[o].demand].unit;
            state.board.units[u].demands.len() == 1
                && state.done[u] == 0
                && state.fits(o)
                && state.rest_touches(o) == 0
        })
        .collect();
    let w = |o: usize| {
        let u = state.board.demands[state.board.opts[o].demand].unit;
        state.board.units[u].weight
    };
    opts.sort_by(|&a, &b| w(b).total_cmp(&w(a)));
    match opts.first() {
        Some(&o) => {
            let d = state.board.opts[o].demand;
            state.set(d, Some(o));
            true
        }
        None => false,
    }
}

/// Parks resting FPU `r` somewhere in its patrol area clear of everyone.
fn park(state: &mut State, r: usize) -> bool {
    if state.inst.layout.units[r].locked {
        return false;
    }
    let points = sky::ring_points(state, r);
    match sky::free_pose(state, r, &points) {
        Some((p, par)) => {
            state.add_and_place(UnitKind::Parked, p, r, par, 0.0, PARKED_PRIORITY);
            true
        }
        None => false,
    }
}

/// The priority parked FPUs are written with: below any catalogue class, so that the
/// conflict check drops them first should it ever have to.
pub const PARKED_PRIORITY: u32 = 1_000_000;
