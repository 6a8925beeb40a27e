//! The assignment being built: which option each demand takes, with an undo log so that a
//! trial move (relocating a neighbour, evicting a lower-priority object) can be taken back,
//! and the conflict test — the exact like-zone contact of the conflict check, zone (i) as
//! one zone — cached per pair of options.

use std::cell::RefCell;
use std::collections::{HashMap, HashSet};
use std::hash::{BuildHasherDefault, Hasher};

use focal_plane::contact::{self, Placed};
use focal_plane::kinematics;
use planner::instrument::Instrument;
use planner::problem::DATUM;

use super::board::Board;

/// Trial moves of one improvement pass (a full plate's worth of short paths; bounds the
/// time dense catalogues take, where most objects cannot be placed at all).
pub const TRIALS_PER_PASS: usize = 60_000;

/// The assignment: options taken, the score of complete units, the undo log.
pub struct State<'a> {
    /// The instrument (arms within the ranges, zones with the margin, neighbours).
    pub inst: &'a Instrument,
    /// Units, demands, options.
    pub board: Board,
    /// Per FPU, the option it takes.
    pub at: Vec<Option<usize>>,
    /// Per demand, the option taking it.
    pub placed: Vec<Option<usize>>,
    /// Per unit, how many of its demands are placed.
    pub done: Vec<usize>,
    /// Sum of the weights of complete units.
    pub score: f64,
    /// Options never to take again (the planner could not bring them).
    pub banned: HashSet<usize>,
    /// Seed of the tie-breaks.
    pub seed: u64,
    log: Vec<(usize, Option<usize>)>,
    rest: Vec<Placed>,
    pair_cache: RefCell<HashMap<u64, bool, Fast>>,
    rest_cache: RefCell<HashMap<u64, bool, Fast>>,
    /// Trial moves the search may still make (see [`State::improve`]).
    pub trials: usize,
}

/// A multiplicative hash for the caches' integer keys: the standard hasher's resistance
/// to chosen keys is not needed here, and the caches are the search's inner loop.
#[derive(Default)]
pub struct FastHasher(u64);

impl Hasher for FastHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0.rotate_left(5) ^ u64::from(b)).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
        }
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

type Fast = BuildHasherDefault<FastHasher>;

fn key(a: usize, b: usize) -> u64 {
    ((a as u64) << 32) | b as u64
}

impl<'a> State<'a> {
    /// Nothing placed yet.
    pub fn new(inst: &'a Instrument, board: Board, seed: u64) -> State<'a> {
        let n = inst.layout.units.len();
        let rest_angles = kinematics::angles_of_steps(DATUM);
        let rest = (0..n)
            .map(|i| Placed::new(&inst.geometry.arms[i], rest_angles))
            .collect();
        State {
            inst,
            at: vec![None; n],
            placed: vec![None; board.demands.len()],
            done: vec![0; board.units.len()],
            board,
            score: 0.0,
            banned: HashSet::new(),
            seed,
            log: Vec::new(),
            rest,
            pair_cache: Default::default(),
            rest_cache: Default::default(),
            trials: TRIALS_PER_PASS,
        }
    }

    /// Makes room for units added to the board after the state was built.
    pub fn grow(&mut self) {
        self.placed.resize(self.board.demands.len(), None);
        self.done.resize(self.board.units.len(), 0);
    }

    /// Whether unit `u` has every demand placed.
    pub fn complete(&self, u: usize) -> bool {
        self.done[u] == self.board.units[u].demands.len()
    }

    /// Puts demand `d` on option `o` (or takes it off with `None`), logged.
    pub fn set(&mut self, d: usize, o: Option<usize>) {
        let old = self.placed[d];
        if old == o {
            return;
        }
        self.log.push((d, old));
        self.apply(d, o);
    }

    fn apply(&mut self, d: usize, o: Option<usize>) {
        let u = self.board.demands[d].unit;
        let w = self.board.units[u].weight;
        if let Some(old) = self.placed[d] {
            if self.complete(u) {
                self.score -= w;
            }
            self.at[self.board.opts[old].fpu] = None;
            self.done[u] -= 1;
        }
        if let Some(new) = o {
            debug_assert!(self.at[self.board.opts[new].fpu].is_none());
            self.at[self.board.opts[new].fpu] = Some(new);
            self.done[u] += 1;
            if self.complete(u) {
                self.score += w;
            }
        }
        self.placed[d] = o;
    }

    /// A point to roll back to.
    pub fn checkpoint(&self) -> usize {
        self.log.len()
    }

    /// Undoes every change since `cp`.
    pub fn rollback(&mut self, cp: usize) {
        while self.log.len() > cp {
            let (d, old) = self.log.pop().expect("log longer than cp");
            self.apply(d, old);
        }
    }

    /// Forgets the undo log (after a committed pass).
    pub fn commit(&mut self) {
        self.log.clear();
    }

    /// Takes every demand of unit `u` off.
    pub fn unplace(&mut self, u: usize) {
        for k in 0..self.board.units[u].demands.len() {
            let d = self.board.units[u].demands[k];
            self.set(d, None);
        }
    }

    /// Whether options `a` and `b` (on different FPUs) can both be taken: no like zones
    /// overlap.
    pub fn compatible(&self, a: usize, b: usize) -> bool {
        let key = key(a.min(b), a.max(b));
        if let Some(&v) = self.pair_cache.borrow().get(&key) {
            return v;
        }
        let (pa, pb) = (&self.board.opts[a].placed, &self.board.opts[b].placed);
        let v = self.clear(pa, pb);
        self.pair_cache.borrow_mut().insert(key, v);
        v
    }

    /// Whether option `o` leaves FPU `j`, resting at the start, untouched.
    pub fn clear_of_rest(&self, o: usize, j: usize) -> bool {
        if let Some(&v) = self.rest_cache.borrow().get(&key(o, j)) {
            return v;
        }
        let v = self.clear(&self.board.opts[o].placed, &self.rest[j]);
        self.rest_cache.borrow_mut().insert(key(o, j), v);
        v
    }

    fn clear(&self, a: &Placed, b: &Placed) -> bool {
        let zones = &self.inst.zones;
        contact::clearance(zones, a, b) > 0.0 || contact::contact(zones, a, b).is_none()
    }

    /// The demands placed on neighbours of option `o`'s FPU that conflict with it.
    pub fn blockers(&self, o: usize) -> Vec<usize> {
        let f = self.board.opts[o].fpu;
        let mut out: Vec<usize> = self.at[f]
            .map(|x| self.board.opts[x].demand)
            .into_iter()
            .collect();
        for &j in &self.inst.neighbours.reach[f] {
            if let Some(x) = self.at[j]
                && !self.compatible(o, x)
            {
                out.push(self.board.opts[x].demand);
            }
        }
        out
    }

    /// Whether option `o` can be taken as things stand: not banned, its FPU free, no
    /// conflict with a placed neighbour.
    pub fn fits(&self, o: usize) -> bool {
        let f = self.board.opts[o].fpu;
        !self.banned.contains(&o)
            && self.at[f].is_none()
            && self.inst.neighbours.reach[f]
                .iter()
                .all(|&j| self.at[j].is_none_or(|x| self.compatible(o, x)))
    }

    /// Resting neighbours option `o` would touch (each must then move too).
    pub fn rest_touches(&self, o: usize) -> usize {
        let f = self.board.opts[o].fpu;
        self.inst.neighbours.reach[f]
            .iter()
            .filter(|&&j| self.at[j].is_none() && !self.clear_of_rest(o, j))
            .count()
    }

    /// Whether FPU `r`, resting, is touched by a placed neighbour; which ones.
    pub fn touching_rest(&self, r: usize) -> Vec<usize> {
        self.inst.neighbours.reach[r]
            .iter()
            .filter_map(|&j| self.at[j])
            .filter(|&x| !self.clear_of_rest(x, r))
            .collect()
    }
}

impl State<'_> {
    /// Whether FPU `f` could stand at `pose` as things stand: free, no conflict with a
    /// placed neighbour, and (with `rest_too`) touching no resting one.
    pub fn fits_pose(&self, f: usize, pose: &Placed, rest_too: bool) -> bool {
        self.at[f].is_none()
            && self.inst.neighbours.reach[f]
                .iter()
                .all(|&j| match self.at[j] {
                    Some(x) => self.clear(pose, &self.board.opts[x].placed),
                    None => !rest_too || self.clear(pose, &self.rest[j]),
                })
    }

    /// Adds a unit of one demand at `p` to the board (options on every FPU that reaches
    /// it) and places it on FPU `f` with `parity`.
    pub fn add_and_place(
        &mut self,
        kind: super::board::UnitKind,
        p: focal_plane::geometry::Point,
        f: usize,
        parity: focal_plane::kinematics::Parity,
        weight: f64,
        priority: u32,
    ) -> usize {
        let only = (kind == super::board::UnitKind::Parked).then_some(f);
        let spec = super::board::Spec {
            kind,
            weight,
            priority,
            object: None,
        };
        let u = self.board.add(self.inst, spec, &[p], only);
        self.grow();
        let d = self.board.units[u].demands[0];
        let o = self.board.demands[d]
            .opts
            .iter()
            .copied()
            .find(|&o| self.board.opts[o].fpu == f && self.board.opts[o].parity == parity)
            .expect("the pose was computed from this FPU's arms");
        self.set(d, Some(o));
        u
    }
}
