//! Datum search of one or both arms.
//!
//! Each datum switch is active over a short band on the clockwise side of its datum. A
//! search drives its arm until the switch becomes active, then anti-clockwise until it
//! releases: that release edge is the datum. Approaching from either side therefore ends
//! on the same edge, and the arm ends off the switch. The residual count at the edge (the
//! "deviation") tells how far the counter had drifted; the counter then becomes zero.

use crate::board::{Arm, Board, Switches, Ticks};

/// Search progress of one arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ArmSearch {
    /// Not searched in this command.
    Skipped,
    /// Moving in `dir` (±1) until the switch becomes active.
    Seek { dir: i8 },
    /// Moving anti-clockwise until the switch releases.
    Release,
    /// Edge found; the counter was `deviation` there.
    Found { deviation: i32 },
    /// Travel limit exceeded.
    TimedOut,
}

impl ArmSearch {
    fn active(self) -> bool {
        matches!(self, ArmSearch::Seek { .. } | ArmSearch::Release)
    }

    fn direction(self) -> i32 {
        match self {
            ArmSearch::Seek { dir } => dir as i32,
            ArmSearch::Release => 1,
            _ => 0,
        }
    }
}

/// A running datum search.
#[derive(Debug, Clone)]
pub(crate) struct DatumRun {
    /// Sequence number of the FIND_DATUM (echoed by FINISHED_DATUM).
    pub seq: u8,
    pub arms: [ArmSearch; 2],
    travelled: [u32; 2],
    limits: Option<[u32; 2]>,
    next_step: Ticks,
}

/// Outcome of a step of the search.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum DatumProgress {
    Running,
    Complete,
    Collision,
}

impl DatumRun {
    /// A search starting now; `switches` are the inputs at the start, so an arm already
    /// on its switch goes straight to the release phase.
    pub fn new(
        seq: u8,
        arms: [Option<i8>; 2],
        switches: Switches,
        limits: Option<[u32; 2]>,
        now: Ticks,
    ) -> DatumRun {
        let on = [switches.alpha, switches.beta];
        let mut state = [ArmSearch::Skipped; 2];
        for i in 0..2 {
            if let Some(dir) = arms[i] {
                state[i] = if on[i] {
                    ArmSearch::Release
                } else {
                    ArmSearch::Seek { dir }
                };
            }
        }
        DatumRun {
            seq,
            arms: state,
            travelled: [0, 0],
            limits,
            next_step: now,
        }
    }

    /// When the next step falls due.
    pub fn next_event(&self) -> Ticks {
        self.next_step
    }

    /// Performs every step due by `now` on `board`, keeping `counts` (the firmware's step
    /// counters) in step. Stops early, without stepping, when `collision_check` is set and
    /// the collision input is active; the caller reports that.
    pub fn advance<B: Board>(
        &mut self,
        board: &mut B,
        interval: Ticks,
        counts: &mut [i32; 2],
        collision_check: bool,
    ) -> DatumProgress {
        let now = board.now();
        while self.next_step <= now {
            if collision_check && board.collision_sense() {
                return DatumProgress::Collision;
            }
            for arm in Arm::BOTH {
                let i = arm.index();
                if !self.arms[i].active() {
                    continue;
                }
                let dir = self.arms[i].direction();
                board.step(arm, dir);
                let sw = board.switches();
                counts[i] = counts[i].saturating_add(dir);
                self.travelled[i] += 1;
                let on = if i == 0 { sw.alpha } else { sw.beta };
                self.arms[i] = match self.arms[i] {
                    ArmSearch::Seek { .. } if on => ArmSearch::Release,
                    ArmSearch::Release if !on => {
                        let deviation = counts[i];
                        counts[i] = 0;
                        ArmSearch::Found { deviation }
                    }
                    s => s,
                };
                if let Some(limits) = self.limits
                    && self.arms[i].active()
                    && self.travelled[i] >= limits[i]
                {
                    self.arms[i] = ArmSearch::TimedOut;
                }
            }
            self.next_step += interval;
            if !self.arms.iter().any(|a| a.active()) {
                return DatumProgress::Complete;
            }
        }
        DatumProgress::Running
    }
}
