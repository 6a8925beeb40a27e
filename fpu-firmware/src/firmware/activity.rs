//! Time-driven work: waveform execution, datum search, free moves, reset, and the
//! protection inputs.

use super::{Activity, Firmware};
use crate::board::{Arm, Board, Ticks};
use crate::datum::{ArmSearch, DatumProgress};
use crate::motion::MotionProgress;
use crate::wire::{Code, ErrorCode, FpuState, MessageCode, ReplyBody};

/// A FREE_BETA_COLLISION / FREE_ALPHA_LIMIT_BREACH move in progress.
#[derive(Debug, Clone)]
pub(crate) struct FreeMove {
    pub seq: u8,
    pub arm: Arm,
    pub dir: i32,
    pub remaining: u8,
    pub next_step: Ticks,
}

/// Why a motion or datum search stopped early.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fault {
    Collision,
    LimitBreach,
}

impl Firmware {
    pub(super) fn advance_activity<B: Board>(&mut self, board: &mut B) {
        match core::mem::replace(&mut self.activity, Activity::Idle) {
            Activity::Idle => {}
            // `poll` completes a reset before anything else runs.
            Activity::Resetting { seq, until } => {
                self.activity = Activity::Resetting { seq, until }
            }
            Activity::Moving(mut run) => {
                if let Some(fault) = self.motion_fault(board) {
                    self.stop_on_fault(board, fault, run.seq, MessageCode::FinishedMotion);
                    return;
                }
                let timing = self.timing();
                let now = board.now();
                let counts = &mut self.counts;
                let last_clockwise = &mut self.last_clockwise;
                let progress = run.advance(now, &self.waveform, &timing, |arm, steps| {
                    board.step(arm, steps);
                    let i = arm.index();
                    counts[i] = counts[i].saturating_add(steps);
                    last_clockwise[i] = steps < 0;
                });
                match progress {
                    MotionProgress::Running => self.activity = Activity::Moving(run),
                    MotionProgress::Complete => {
                        self.waveform.consume();
                        self.state = FpuState::Resting;
                        self.message(run.seq, MessageCode::FinishedMotion, ErrorCode::Ok);
                    }
                    MotionProgress::StepTimingError => {
                        self.waveform.invalidate();
                        self.state = FpuState::Aborted;
                        self.message(run.seq, MessageCode::FinishedMotion, ErrorCode::StepTiming);
                    }
                }
            }
            Activity::Datum(mut run) => {
                if self.collision_protection && board.collision_sense() {
                    let seq = run.seq;
                    self.stop_on_fault(board, Fault::Collision, seq, MessageCode::FinishedDatum);
                    return;
                }
                let before = self.counts;
                let interval = self.config.datum_step_interval;
                let progress =
                    run.advance(board, interval, &mut self.counts, self.collision_protection);
                for i in Arm::BOTH.map(Arm::index) {
                    if self.counts[i] != before[i] && run.arms[i] != ArmSearch::Skipped {
                        // A found edge zeroes the counter; the last search step was
                        // anti-clockwise (the release phase) in every case.
                        self.last_clockwise[i] =
                            matches!(run.arms[i], ArmSearch::Seek { dir } if dir < 0);
                    }
                }
                self.switches = board.switches();
                match progress {
                    DatumProgress::Running => self.activity = Activity::Datum(run),
                    DatumProgress::Complete => self.finish_datum(&run.arms, run.seq),
                    DatumProgress::Collision => self.stop_on_fault(
                        board,
                        Fault::Collision,
                        run.seq,
                        MessageCode::FinishedDatum,
                    ),
                }
            }
            Activity::Freeing(mut free) => {
                while free.remaining > 0 && free.next_step <= board.now() {
                    self.step(board, free.arm, free.dir);
                    free.remaining -= 1;
                    free.next_step += self.config.free_step_interval;
                }
                if free.remaining > 0 {
                    self.activity = Activity::Freeing(free);
                    return;
                }
                self.switches = board.switches();
                let code = match free.arm {
                    Arm::Beta => {
                        self.collided = board.collision_sense();
                        Code::FreeBetaCollision
                    }
                    Arm::Alpha => {
                        self.limit_breach = self.switches.alpha;
                        Code::FreeAlphaLimitBreach
                    }
                };
                self.reply(free.seq, code.get(), ErrorCode::Ok);
            }
        }
    }
}

impl Firmware {
    /// A protection input that stops the current motion.
    fn motion_fault<B: Board>(&mut self, board: &B) -> Option<Fault> {
        if self.collision_protection && board.collision_sense() {
            Some(Fault::Collision)
        } else if self.limit_protection && self.switches.alpha {
            Some(Fault::LimitBreach)
        } else {
            None
        }
    }

    /// Cuts motor power and reports a collision or limit breach: the warning (state still
    /// MOVING / DATUM_SEARCH), then the FINISHED message in OBSTACLE_ERROR.
    fn stop_on_fault<B: Board>(
        &mut self,
        board: &mut B,
        fault: Fault,
        seq: u8,
        finished: MessageCode,
    ) {
        let (warning, error) = match fault {
            Fault::Collision => {
                self.collided = true;
                (MessageCode::WarnCollisionBeta, ErrorCode::Collision)
            }
            Fault::LimitBreach => {
                self.limit_breach = true;
                (MessageCode::WarnLimitAlpha, ErrorCode::LimitBreach)
            }
        };
        self.power_off_after_fault(board);
        self.message(seq, warning, error);
        self.state = FpuState::ObstacleError;
        self.activity = Activity::Idle;
        self.send_finished(seq, finished, error);
    }

    fn power_off_after_fault<B: Board>(&mut self, board: &mut B) {
        self.referenced = false;
        self.waveform.invalidate();
        board.set_motor_power(false);
    }

    /// FINISHED_MOTION carries counts; FINISHED_DATUM carries deviations, which are zero
    /// when the search did not complete.
    pub(super) fn send_finished(&mut self, seq: u8, code: MessageCode, error: ErrorCode) {
        if code == MessageCode::FinishedDatum {
            self.send_datum_finished(seq, error, [0, 0]);
        } else {
            self.message(seq, code, error);
        }
    }

    fn send_datum_finished(&mut self, seq: u8, error: ErrorCode, deviation: [i32; 2]) {
        let clamp = |d: i32| d.clamp(i16::MIN as i32, i16::MAX as i32) as i16;
        let body = ReplyBody::Datum {
            state: self.state,
            error,
            alpha_deviation: clamp(deviation[0]),
            beta_deviation: clamp(deviation[1]),
        };
        self.reply_body(seq, MessageCode::FinishedDatum.get(), body);
    }

    fn finish_datum(&mut self, arms: &[ArmSearch; 2], seq: u8) {
        let found = |a: ArmSearch| match a {
            ArmSearch::Found { deviation } => Some(deviation),
            _ => None,
        };
        let timed_out = arms.contains(&ArmSearch::TimedOut);
        let dev = [found(arms[0]), found(arms[1])];
        let error = match (timed_out, dev, arms) {
            (true, _, _) => ErrorCode::DatumTimeout,
            (_, [Some(_), Some(_)], _) => ErrorCode::Ok,
            (_, [Some(_), None], _) => ErrorCode::DatumAlphaOnly,
            _ => ErrorCode::DatumBetaOnly,
        };
        if error == ErrorCode::Ok {
            self.referenced = true;
            self.state = FpuState::AtDatum;
        } else {
            self.state = FpuState::Uninitialized;
        }
        self.send_datum_finished(seq, error, [dev[0].unwrap_or(0), dev[1].unwrap_or(0)]);
    }

    /// A collision input that appears while nothing moves (a neighbour ran into this FPU)
    /// is reported once, on its rising edge.
    pub(super) fn watch_inputs_at_rest<B: Board>(&mut self, board: &mut B) {
        let input = board.collision_sense();
        let rising = input && !self.collision_input;
        self.collision_input = input;
        if !rising || !self.collision_protection || !matches!(self.activity, Activity::Idle) {
            return;
        }
        if self.collided {
            return;
        }
        self.collided = true;
        self.power_off_after_fault(board);
        if self.state != FpuState::Locked {
            self.state = FpuState::ObstacleError;
        }
        self.message(0, MessageCode::WarnCollisionBeta, ErrorCode::Collision);
    }

    pub(super) fn finish_reset<B: Board>(&mut self, board: &mut B, seq: u8) {
        *self = Firmware::boot(self.can_id, self.config, board);
        self.reply(seq, Code::ResetFpu.get(), ErrorCode::Ok);
    }
}
