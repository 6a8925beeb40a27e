//! The physical focal plane: decides, from the arms' true positions, which FPUs touch, and
//! drives the collision-protection inputs.
//!
//! Contact is the instrument model's exact test (parry2d) on like zones. Pairs are not all
//! checked every tick: a pair with clearance `c` cannot touch before its arms have moved
//! `c` at their fastest, so it is next looked at after `c / v_max` (conservative
//! advancement, with the fast clearance as the lower bound). Touching pairs are checked
//! every tick until they part.

use focal_plane::contact::{self, Placed};
use focal_plane::kinematics::Arms;
use focal_plane::layout::Layout;
use focal_plane::neighbours::Neighbours;
use focal_plane::zones::{ZoneKind, ZoneSet};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

use fpu_firmware::Ticks;

use crate::node::Node;

/// Fastest a motor can step (steps/s): 251 steps per 125 ms segment, with margin.
pub const MAX_STEP_RATE: f64 = 2100.0;

/// A contact between two FPUs, as logged.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactEvent {
    /// When it was first seen.
    pub at: Ticks,
    /// Driver FPU ids (layout indices), `a < b`.
    pub a: usize,
    /// Second FPU.
    pub b: usize,
    /// Which zones touch.
    pub zones: (ZoneKind, ZoneKind),
    /// Whether the protection circuit could see it (different voltages).
    pub detected: bool,
}

#[derive(Debug, Clone)]
struct Pair {
    a: usize,
    b: usize,
    recheck_at: Ticks,
    touching: bool,
    /// A contact imposed by fault injection, whatever the geometry says.
    forced: bool,
    /// Both FPUs' arm steps when last evaluated: unmoved arms cannot change anything.
    seen: [[i64; 2]; 2],
    /// Clearance found at the last evaluation (mm).
    clearance: f64,
}

/// The world's geometry and contact bookkeeping.
pub struct World {
    zones: ZoneSet,
    arms: Vec<Arms>,
    pairs: Vec<Pair>,
    /// Pairs by the time they are due (entries whose time no longer matches the pair's
    /// `recheck_at` are stale and skipped).
    due: BinaryHeap<Reverse<(Ticks, usize)>>,
    /// Pairs looked at every update: touching or forced.
    hot: Vec<usize>,
    voltages: Vec<u8>,
    /// Upper bound of any zone point's speed (mm per tick) for one FPU.
    speed: f64,
    /// Every contact seen, in order.
    pub contacts: Vec<ContactEvent>,
    /// Exact and fast pair evaluations done (for benchmarks).
    pub evaluations: u64,
}

impl World {
    /// The world for a layout.
    pub fn new(layout: &Layout, zones: ZoneSet, voltages: Vec<u8>) -> World {
        let neighbours = Neighbours::of(layout);
        let arms = Arms::of_layout(layout);
        let pairs: Vec<Pair> = neighbours
            .pairs()
            .map(|(a, b)| Pair {
                a,
                b,
                recheck_at: 0,
                touching: false,
                forced: false,
                seen: [[i64::MIN; 2]; 2],
                clearance: 0.0,
            })
            .collect();
        let rad_per_tick =
            |steps_per_degree: f64| (MAX_STEP_RATE / steps_per_degree).to_radians() / 1e7;
        let speed = zones.extent_from_centre
            * rad_per_tick(focal_plane::kinematics::ALPHA_STEPS_PER_DEGREE)
            + zones.beta_extent_from_elbow
                * rad_per_tick(focal_plane::kinematics::BETA_STEPS_PER_DEGREE);
        let due = (0..pairs.len()).map(|i| Reverse((0, i))).collect();
        World {
            zones,
            arms,
            pairs,
            due,
            hot: Vec::new(),
            voltages,
            speed,
            contacts: Vec::new(),
            evaluations: 0,
        }
    }

    /// Looks at every pair that is due at `now` and sets each node's collision input.
    pub fn update(&mut self, now: Ticks, nodes: &mut [Node]) {
        let mut batch = std::mem::take(&mut self.hot);
        while let Some(&Reverse((at, i))) = self.due.peek() {
            if at > now {
                break;
            }
            self.due.pop();
            if self.pairs[i].recheck_at == at {
                batch.push(i);
            }
        }
        batch.sort_unstable();
        batch.dedup();
        let mut changed = false;
        for i in batch {
            changed |= self.evaluate(i, now, nodes);
            let p = &self.pairs[i];
            if p.touching || p.forced {
                self.hot.push(i);
            } else {
                self.due.push(Reverse((p.recheck_at, i)));
            }
        }
        if changed {
            for n in nodes.iter_mut() {
                n.physical.collision_input = false;
            }
            for p in self.pairs.iter().filter(|p| p.touching) {
                if self.voltages[p.a] != self.voltages[p.b] {
                    nodes[p.a].physical.collision_input = true;
                    nodes[p.b].physical.collision_input = true;
                }
            }
        }
    }

    /// Evaluates one pair; returns whether its touching state changed.
    fn evaluate(&mut self, i: usize, now: Ticks, nodes: &[Node]) -> bool {
        let p = &mut self.pairs[i];
        let (na, nb) = (&nodes[p.a], &nodes[p.b]);
        let now_seen = [na.physical.steps, nb.physical.steps];
        if now_seen == p.seen && p.touching == p.forced {
            // Nothing moved since the last look: the clearance is what it was.
            p.recheck_at = now + (p.clearance / (2.0 * self.speed)).max(1.0) as Ticks;
            return false;
        }
        p.seen = now_seen;
        let pa = Placed::new(&self.arms[p.a], na.physical.angles());
        let pb = Placed::new(&self.arms[p.b], nb.physical.angles());
        self.evaluations += 1;
        let fast = contact::clearance(&self.zones, &pa, &pb);
        let touch = if p.forced {
            Some((ZoneKind::Fibre, ZoneKind::Fibre))
        } else if fast > 0.0 {
            None
        } else {
            contact::contact(&self.zones, &pa, &pb)
        };
        let was = p.touching;
        p.touching = touch.is_some();
        if let Some(zones) = touch {
            if !was {
                self.contacts.push(ContactEvent {
                    at: now,
                    a: p.a,
                    b: p.b,
                    zones,
                    detected: self.voltages[p.a] != self.voltages[p.b],
                });
            }
            p.clearance = 0.0;
            p.recheck_at = now;
        } else {
            p.clearance = if fast > 0.0 {
                fast
            } else {
                contact::distance(&self.zones, &pa, &pb)
            };
            // Both may move at full speed towards each other.
            p.recheck_at = now + (p.clearance / (2.0 * self.speed)).max(1.0) as Ticks;
        }
        was != p.touching
    }

    /// Forces every pair involving `i` to be looked at on the next update (after a jump
    /// in position that the speed bound does not cover, e.g. a forced move).
    pub fn invalidate(&mut self, i: usize) {
        for (k, p) in self
            .pairs
            .iter_mut()
            .enumerate()
            .filter(|(_, p)| p.a == i || p.b == i)
        {
            p.recheck_at = 0;
            p.seen = [[i64::MIN; 2]; 2];
            self.due.push(Reverse((0, k)));
        }
    }

    /// Imposes (or lifts) a contact between neighbours `a` and `b`, as if their
    /// conductive parts touched. `false` if they are not neighbours.
    pub fn force_contact(&mut self, a: usize, b: usize, on: bool) -> bool {
        let (a, b) = (a.min(b), a.max(b));
        match self.pairs.iter().position(|p| p.a == a && p.b == b) {
            Some(k) => {
                self.pairs[k].forced = on;
                self.pairs[k].recheck_at = 0;
                self.hot.push(k);
                true
            }
            None => false,
        }
    }

    /// The true geometry of every FPU (its centre as the plate truly holds it).
    pub fn arms(&self) -> &[Arms] {
        &self.arms
    }

    /// Replaces the FPUs' true geometry (thermal expansion moved the centres): every pair
    /// is looked at again on the next update.
    pub fn set_arms(&mut self, arms: Vec<Arms>) {
        assert_eq!(arms.len(), self.arms.len(), "one Arms per FPU");
        self.arms = arms;
        for (k, p) in self.pairs.iter_mut().enumerate() {
            p.recheck_at = 0;
            p.seen = [[i64::MIN; 2]; 2];
            self.due.push(Reverse((0, k)));
        }
    }

    /// Pairs currently touching.
    pub fn touching(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.pairs.iter().filter(|p| p.touching).map(|p| (p.a, p.b))
    }
}
