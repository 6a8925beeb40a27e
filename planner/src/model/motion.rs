//! One arm's motion on the speed ladder, the planners' unit of decision.
//!
//! Both rule sets (seed §2.3 and the driver's rule set 5) are satisfied by construction
//! when an arm only ever moves on the ladder 0, MIN, MIN + 50, …, MAX steps per segment,
//! one rung per segment, reversing only between ±MIN, and finishes with one short element
//! of at most [`SEED_START`] steps after MIN or rest. A state is the rung just run, so an
//! arm can always brake: it steps down the ladder to rest. The planners check every
//! candidate move together with that braking tail, which keeps every FPU able to stop
//! without touching anyone, whatever its neighbours do next (they can brake too).

use crate::model::rules::{Limits, SEED_CHANGE, SEED_START};

/// The speed ladder.
#[derive(Debug, Clone, PartialEq)]
pub struct Ladder {
    /// Steps per segment of each rung; rung 0 is rest.
    pub speeds: Vec<u32>,
    /// Steps an arm still travels when it brakes from each rung.
    pub braking: Vec<u32>,
    /// Largest short final element.
    pub tail: u32,
    /// Below this an element is short (run at the minimum rate, stopping early).
    pub min: u32,
}

impl Ladder {
    /// The ladder of a set of motor limits.
    pub fn new(l: &Limits) -> Ladder {
        let mut speeds = vec![0, l.min];
        while *speeds.last().expect("non-empty") < l.max {
            let next = (speeds.last().expect("non-empty") + SEED_CHANGE).min(l.max);
            speeds.push(next);
        }
        let mut braking = vec![0; speeds.len()];
        for k in 2..speeds.len() {
            braking[k] = braking[k - 1] + speeds[k - 1];
        }
        Ladder {
            speeds,
            braking,
            tail: SEED_START.min(l.start),
            min: l.min,
        }
    }

    /// The top rung.
    pub fn top(&self) -> i8 {
        (self.speeds.len() - 1) as i8
    }

    /// Signed steps of a signed rung.
    pub fn steps(&self, rung: i8) -> i32 {
        rung.signum() as i32 * self.speeds[rung.unsigned_abs() as usize] as i32
    }

    /// Signed travel of braking from a signed rung.
    pub fn brake_travel(&self, rung: i8) -> i32 {
        rung.signum() as i32 * self.braking[rung.unsigned_abs() as usize] as i32
    }
}

/// One arm between segments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ArmState {
    /// Step count.
    pub pos: i32,
    /// Signed rung of the segment just run.
    pub rung: i8,
    /// Sign of a short element just run after motion: continuing that way at once would
    /// make it an inner element, which the seed rules forbid.
    pub hold_off: i8,
}

/// One arm's choice for a segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ArmStep {
    /// Signed steps in the segment.
    pub steps: i32,
    /// State afterwards.
    pub next: ArmState,
}

impl ArmState {
    /// At rest at `pos`.
    pub fn rest(pos: i32) -> ArmState {
        ArmState {
            pos,
            rung: 0,
            hold_off: 0,
        }
    }

    /// Whether at rest on `goal`.
    pub fn settled(&self, goal: i32) -> bool {
        self.pos == goal && self.rung == 0
    }

    fn step_to(&self, steps: i32, rung: i8, hold_off: i8) -> ArmStep {
        ArmStep {
            steps,
            next: ArmState {
                pos: self.pos + steps,
                rung,
                hold_off,
            },
        }
    }

    /// The braking choice: one rung down (or stay at rest).
    pub fn brake(&self, ladder: &Ladder) -> ArmStep {
        let rung = self.rung - self.rung.signum();
        self.step_to(ladder.steps(rung), rung, 0)
    }

    /// Every legal choice: a rung up, the same, a rung down, a reversal at MIN, and the
    /// short element that lands on `goal` when it is near.
    pub fn options(&self, ladder: &Ladder, goal: i32, out: &mut Vec<ArmStep>) {
        out.clear();
        let top = ladder.top();
        let mut rungs: [i8; 4] = [self.rung - 1, self.rung, self.rung + 1, 0];
        let mut n = 3;
        if self.rung.abs() == 1 {
            rungs[3] = -self.rung;
            n = 4;
        }
        for &r in &rungs[..n] {
            if r.abs() > top || (r != 0 && r.signum() == self.hold_off) {
                continue;
            }
            out.push(self.step_to(ladder.steps(r), r, 0));
        }
        if let Some(t) = self.landing(ladder, goal) {
            out.push(t);
        }
    }

    /// The short element that lands exactly on `goal`, if one is legal now.
    pub fn landing(&self, ladder: &Ladder, goal: i32) -> Option<ArmStep> {
        let d = goal - self.pos;
        let legal = d != 0
            && d.unsigned_abs() <= ladder.tail
            && self.rung.abs() <= 1
            && (d.signum() as i8) != self.hold_off;
        legal.then(|| {
            let short = d.unsigned_abs() < ladder.min;
            self.step_to(d, 0, if short { d.signum() as i8 } else { 0 })
        })
    }

    /// The time-optimal choice towards `goal`: speed up while it can still brake in time,
    /// hold, else slow down; land with a short element; turn back after an overshoot.
    pub fn direct(&self, ladder: &Ladder, goal: i32) -> ArmStep {
        let d = goal - self.pos;
        if d == 0 && self.rung == 0 {
            return self.step_to(0, 0, 0);
        }
        if let Some(t) = self.landing(ladder, goal) {
            return t;
        }
        let dir = d.signum() as i8;
        let moving_away = self.rung != 0 && self.rung.signum() != dir;
        let overshoots =
            self.rung != 0 && ladder.braking[self.rung.unsigned_abs() as usize] > d.unsigned_abs();
        if moving_away || overshoots || d == 0 {
            // Turn round at MIN, else brake.
            if self.rung.abs() == 1 && d != 0 && dir != self.hold_off {
                return self.step_to(ladder.steps(dir), dir, 0);
            }
            return self.brake(ladder);
        }
        if self.hold_off == dir {
            return self.step_to(0, 0, 0);
        }
        let v = self.rung.abs();
        let fits = |r: i8| {
            let s = ladder.speeds[r as usize];
            s <= d.unsigned_abs() && d.unsigned_abs() - s >= ladder.braking[r as usize]
        };
        for r in [v + 1, v, v - 1] {
            if r >= 1 && r <= ladder.top() && fits(r) {
                return self.step_to(ladder.steps(dir * r), dir * r, 0);
            }
        }
        self.brake(ladder)
    }

    /// Segments the time-optimal choices need to settle on `goal` (an estimate when the
    /// arm must first brake or turn).
    pub fn time_to_go(&self, ladder: &Ladder, goal: i32) -> u32 {
        let mut s = *self;
        let mut t = 0;
        let top = ladder.top();
        let top_speed = ladder.speeds[top as usize] as i32;
        while !s.settled(goal) && t < 4096 {
            let d = goal - s.pos;
            // Cruise at the top in one go.
            if s.rung.abs() == top && s.rung.signum() as i32 == d.signum() {
                let spare = d.abs() - ladder.braking[top as usize] as i32 - top_speed;
                if spare > top_speed {
                    let k = spare / top_speed;
                    s.pos += s.rung.signum() as i32 * k * top_speed;
                    t += k as u32;
                    continue;
                }
            }
            s = s.direct(ladder, goal).next;
            t += 1;
        }
        t
    }

    /// Signed steps the arm travels if it brakes now.
    pub fn stopping_point(&self, ladder: &Ladder) -> i32 {
        self.pos + ladder.brake_travel(self.rung)
    }
}

/// The steps an arm runs after `state` while braking to rest, appended to `out`.
pub fn braking_steps(ladder: &Ladder, state: ArmState, out: &mut Vec<i32>) {
    let mut r = state.rung;
    while r != 0 {
        r -= r.signum();
        if r != 0 {
            out.push(ladder.steps(r));
        }
    }
}
