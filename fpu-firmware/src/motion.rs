//! Execution of the waveform table in real time.
//!
//! Steps of a segment are spread evenly over it; a segment with fewer steps than the
//! minimum runs at the minimum rate and stops early (seed §2.3: the first and last
//! elements may be short). The run is advanced by polling with the current time, so the
//! board sees steps as they fall due and a simulator can read positions inside a segment.

use crate::board::{Arm, Ticks};
use crate::waveform::WaveformTable;

/// Segment timing parameters in force when a motion runs.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Timing {
    pub ticks_per_segment: u32,
    pub min_steps: u16,
    pub ustep_level: u8,
    pub max_pulse_rate_hz: u32,
}

impl Timing {
    /// Steps per segment that set the pace of a segment with `n` steps.
    fn pace(&self, n: u32) -> u32 {
        n.max(self.min_steps as u32)
    }

    /// Steps of a segment with `n` steps that are due `elapsed` ticks into it.
    fn due(&self, n: u32, elapsed: Ticks) -> u32 {
        if n == 0 {
            return 0;
        }
        let t = self.ticks_per_segment as u64;
        let d = elapsed.min(t) * self.pace(n) as u64 / t;
        (d as u32).min(n)
    }

    /// Time into the segment at which step number `j` (1-based) of `n` falls due.
    fn step_time(&self, n: u32, j: u32) -> Ticks {
        let t = self.ticks_per_segment as u64;
        (j as u64 * t).div_ceil(self.pace(n) as u64)
    }

    /// Whether `n` steps in one segment exceed the pulse rate at this microstep level.
    fn too_fast(&self, n: u32) -> bool {
        if n == 0 {
            return false;
        }
        let pulses = self.pace(n) as u64 * self.ustep_level as u64 * 10_000_000;
        pulses > self.max_pulse_rate_hz as u64 * self.ticks_per_segment as u64
    }
}

/// How a poll left the motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum MotionProgress {
    /// Still running.
    Running,
    /// Every segment completed.
    Complete,
    /// The next segment needs a pulse rate the driver cannot give.
    StepTimingError,
}

/// A running waveform.
#[derive(Debug, Clone)]
pub(crate) struct MotionRun {
    /// Sequence number of the EXECUTE_MOTION that started it (echoed by FINISHED_MOTION).
    pub seq: u8,
    start: Ticks,
    segment: u16,
    emitted: [u32; 2],
    checked: bool,
}

impl MotionRun {
    pub fn new(seq: u8, start: Ticks) -> MotionRun {
        MotionRun {
            seq,
            start,
            segment: 0,
            emitted: [0, 0],
            checked: false,
        }
    }

    fn segment_start(&self, timing: &Timing) -> Ticks {
        self.start + self.segment as u64 * timing.ticks_per_segment as u64
    }

    /// Emits every step due by `now` through `step` (signed, per arm).
    pub fn advance(
        &mut self,
        now: Ticks,
        table: &WaveformTable,
        timing: &Timing,
        mut step: impl FnMut(Arm, i32),
    ) -> MotionProgress {
        loop {
            if self.segment as usize >= table.len() {
                return MotionProgress::Complete;
            }
            let seg_start = self.segment_start(timing);
            if now < seg_start {
                return MotionProgress::Running;
            }
            let seg = table.executed_segment(self.segment as usize);
            if !self.checked {
                if seg.iter().any(|s| timing.too_fast(s.unsigned_abs())) {
                    return MotionProgress::StepTimingError;
                }
                self.checked = true;
            }
            let elapsed = now - seg_start;
            for arm in Arm::BOTH {
                let i = arm.index();
                let n = seg[i].unsigned_abs();
                let due = timing.due(n, elapsed);
                if due > self.emitted[i] {
                    step(arm, seg[i].signum() * (due - self.emitted[i]) as i32);
                    self.emitted[i] = due;
                }
            }
            if elapsed < timing.ticks_per_segment as u64 {
                return MotionProgress::Running;
            }
            self.segment += 1;
            self.emitted = [0, 0];
            self.checked = false;
        }
    }

    /// When the next step or segment boundary falls due.
    pub fn next_event(&self, table: &WaveformTable, timing: &Timing) -> Ticks {
        let seg_start = self.segment_start(timing);
        if self.segment as usize >= table.len() {
            return seg_start;
        }
        let seg = table.executed_segment(self.segment as usize);
        let mut next = seg_start + timing.ticks_per_segment as u64;
        for (s, &done) in seg.iter().zip(&self.emitted) {
            let n = s.unsigned_abs();
            if done < n {
                next = next.min(seg_start + timing.step_time(n, done + 1));
            }
        }
        next
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: Timing = Timing {
        ticks_per_segment: 1_250_000,
        min_steps: 62,
        ustep_level: 1,
        max_pulse_rate_hz: 8000,
    };

    #[test]
    fn steps_spread_evenly_and_complete_at_segment_end() {
        assert_eq!(T.due(100, 0), 0);
        assert_eq!(T.due(100, 625_000), 50);
        assert_eq!(T.due(100, 1_250_000), 100);
        // Short segments run at the minimum rate: 31 steps take half a segment.
        assert_eq!(T.due(31, 625_000), 31);
        assert_eq!(T.due(31, 312_500), 15);
    }

    #[test]
    fn step_time_is_the_first_instant_a_step_is_due() {
        for n in [1u32, 30, 62, 100, 250] {
            for j in 1..=n {
                let t = T.step_time(n, j);
                assert_eq!(T.due(n, t), j, "n={n} j={j}");
                assert!(T.due(n, t - 1) < j);
            }
        }
    }

    #[test]
    fn pulse_rate_rule_depends_on_microstep_level() {
        let mut t = T;
        assert!(!t.too_fast(250));
        t.ustep_level = 4;
        assert!(!t.too_fast(250));
        t.ustep_level = 8;
        assert!(t.too_fast(250));
        assert!(!t.too_fast(125));
    }
}
