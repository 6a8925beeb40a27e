//! The assignment search: units in priority order take the option that leaves most room
//! (direct placement); then units left out try again, first by moving up to two
//! neighbours that stand in the way to other free options (a short augmenting path), then
//! by evicting lower-weight units when that raises the total (the evicted ones try to
//! find another place at once). Every step keeps the assignment free of conflicts.

use super::board::UnitKind;
use super::rng;
use super::state::State;

/// Most demands a relocation may move out of the way.
const MAX_BLOCKERS: usize = 2;
/// Levels of an augmenting path beyond the first move.
const RELOCATION_DEPTH: usize = 6;
/// Trial moves one relocation may make.
const RELOCATION_BUDGET: usize = 3000;
pub use super::state::TRIALS_PER_PASS;

impl State<'_> {
    /// How good taking option `o` is as things stand (lower is better): resting neighbours
    /// it touches (each must then take a target too), then how many demands compete for
    /// its FPU (leave the contested FPUs to those that need them), then a seeded tie-break.
    fn cost(&self, o: usize) -> f64 {
        let f = self.board.opts[o].fpu;
        let touches = self.rest_touches(o) as f64;
        let pressure = self.board.by_fpu[f].len() as f64;
        let tie = rng::hash(self.seed, o as u64) as f64 / u64::MAX as f64;
        8.0 * touches + pressure + 0.5 * tie
    }

    /// Places demand `d` on its best fitting option, if any.
    pub fn place_direct(&mut self, d: usize) -> bool {
        let best = self.board.demands[d]
            .opts
            .iter()
            .copied()
            .filter(|&o| self.fits(o))
            .map(|o| (self.cost(o), o))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        match best {
            Some((_, o)) => {
                self.set(d, Some(o));
                true
            }
            None => false,
        }
    }

    /// Places every missing demand of unit `u` without moving anyone (a pair jointly).
    pub fn place_unit_direct(&mut self, u: usize) -> bool {
        let ds = self.board.units[u].demands.clone();
        let missing: Vec<usize> = ds
            .iter()
            .copied()
            .filter(|&d| self.placed[d].is_none())
            .collect();
        match missing[..] {
            [] => true,
            [d] => self.place_direct(d),
            [a, b] => {
                let oa: Vec<usize> = self.board.demands[a]
                    .opts
                    .iter()
                    .copied()
                    .filter(|&o| self.fits(o))
                    .collect();
                let ob: Vec<usize> = self.board.demands[b]
                    .opts
                    .iter()
                    .copied()
                    .filter(|&o| self.fits(o))
                    .collect();
                let mut best: Option<(f64, usize, usize)> = None;
                for &x in &oa {
                    let cx = self.cost(x);
                    for &y in &ob {
                        if self.board.opts[x].fpu == self.board.opts[y].fpu
                            || !self.compatible(x, y)
                        {
                            continue;
                        }
                        let c = cx + self.cost(y);
                        if best.is_none_or(|b| c < b.0) {
                            best = Some((c, x, y));
                        }
                    }
                }
                match best {
                    Some((_, x, y)) => {
                        self.set(a, Some(x));
                        self.set(b, Some(y));
                        true
                    }
                    None => false,
                }
            }
            _ => false,
        }
    }

    /// Places demand `d` (of unit `u`) by moving up to [`MAX_BLOCKERS`] placed demands
    /// in its way to other options, each of which may in turn move what is in its way, up
    /// to `depth` levels (an augmenting path through the FPUs), within `budget` trials.
    fn relocate_demand(
        &mut self,
        d: usize,
        u: usize,
        depth: usize,
        budget: &mut usize,
        moving: &mut Vec<usize>,
    ) -> bool {
        let mut tries: Vec<(usize, Vec<usize>)> = self.board.demands[d]
            .opts
            .iter()
            .copied()
            .filter(|o| !self.banned.contains(o))
            .map(|o| (o, self.blockers(o)))
            .filter(|(_, b)| {
                b.len() <= MAX_BLOCKERS
                    && b.iter()
                        .all(|&x| self.board.demands[x].unit != u && !moving.contains(&x))
            })
            .collect();
        tries.sort_by_key(|(o, b)| (b.len(), rng::hash(self.seed, *o as u64)));
        moving.push(d);
        for (o, blockers) in tries {
            if *budget == 0 || self.trials == 0 {
                break;
            }
            *budget -= 1;
            self.trials -= 1;
            let cp = self.checkpoint();
            for &b in &blockers {
                self.set(b, None);
            }
            self.set(d, Some(o));
            let ok = blockers.iter().all(|&b| {
                self.place_direct(b)
                    || (depth > 0 && self.relocate_demand(b, u, depth - 1, budget, moving))
            });
            if ok {
                moving.pop();
                return true;
            }
            self.rollback(cp);
        }
        moving.pop();
        false
    }

    /// Places unit `u` by direct placement or relocation of what is in the way.
    pub fn relocate_unit(&mut self, u: usize) -> bool {
        let cp = self.checkpoint();
        if self.place_unit_direct(u) {
            return true;
        }
        let ds = self.board.units[u].demands.clone();
        for d in ds {
            let mut budget = RELOCATION_BUDGET;
            if self.placed[d].is_some()
                || self.place_direct(d)
                || self.relocate_demand(d, u, RELOCATION_DEPTH, &mut budget, &mut Vec::new())
            {
                continue;
            }
            self.rollback(cp);
            return false;
        }
        true
    }

    /// Places unit `u` by evicting units of less total weight; kept only if the score
    /// rises once the evicted units have tried to find other places.
    pub fn evict_unit(&mut self, u: usize) -> bool {
        let cp = self.checkpoint();
        let before = self.score;
        let w = self.board.units[u].weight;
        let mut evicted: Vec<usize> = Vec::new();
        let ds = self.board.units[u].demands.clone();
        for d in ds {
            if self.placed[d].is_some() || self.place_direct(d) {
                continue;
            }
            let mut best: Option<(f64, usize, Vec<usize>)> = None;
            for &o in &self.board.demands[d].opts {
                if self.banned.contains(&o) {
                    continue;
                }
                let mut units: Vec<usize> = self
                    .blockers(o)
                    .iter()
                    .map(|&x| self.board.demands[x].unit)
                    .collect();
                units.sort_unstable();
                units.dedup();
                if units.contains(&u)
                    || units
                        .iter()
                        .any(|&x| self.board.units[x].kind == UnitKind::Sky)
                {
                    continue;
                }
                let cost: f64 = units.iter().map(|&x| self.board.units[x].weight).sum();
                if cost < w && best.as_ref().is_none_or(|b| cost < b.0) {
                    best = Some((cost, o, units));
                }
            }
            let Some((_, o, units)) = best else {
                self.rollback(cp);
                return false;
            };
            for &x in &units {
                self.unplace(x);
            }
            evicted.extend(units);
            self.set(d, Some(o));
        }
        if !self.complete(u) {
            self.rollback(cp);
            return false;
        }
        evicted.sort_by(|&a, &b| {
            self.board.units[b]
                .weight
                .total_cmp(&self.board.units[a].weight)
        });
        for e in evicted {
            if !self.complete(e) && !self.relocate_unit(e) {
                // Whatever part of it was re-placed is of no use alone.
                self.unplace(e);
            }
        }
        if self.score > before + 1e-9 {
            true
        } else {
            self.rollback(cp);
            false
        }
    }

    /// Units left out try again (direct, relocation, eviction), up to `passes` times
    /// while anything changes, within [`TRIALS_PER_PASS`] trial moves a pass (units in
    /// priority order, so the budget goes to the most valuable first).
    pub fn improve(&mut self, order: &[usize], passes: usize) {
        for _ in 0..passes {
            self.trials = TRIALS_PER_PASS;
            let mut changed = false;
            for &u in order {
                if self.complete(u) {
                    continue;
                }
                if self.relocate_unit(u) || self.evict_unit(u) {
                    changed = true;
                }
            }
            self.commit();
            if !changed {
                break;
            }
        }
    }

    /// The greedy first placement in `order`, then [`State::improve`].
    pub fn solve(&mut self, order: &[usize], passes: usize) {
        for &u in order {
            if !self.complete(u) && !self.place_unit_direct(u) {
                self.unplace(u);
            }
        }
        self.commit();
        self.improve(order, passes);
    }

    /// Units in the order they are offered: priority, then the fewest options (the
    /// hardest to place first), then a seeded tie-break.
    pub fn order(&self, units: impl Iterator<Item = usize>) -> Vec<usize> {
        let mut v: Vec<usize> = units.collect();
        let n_opts = |u: usize| {
            self.board.units[u]
                .demands
                .iter()
                .map(|&d| self.board.demands[d].opts.len())
                .min()
                .unwrap_or(0)
        };
        v.sort_by_key(|&u| {
            (
                self.board.units[u].priority,
                n_opts(u),
                rng::hash(self.seed, u as u64),
            )
        });
        v
    }
}
