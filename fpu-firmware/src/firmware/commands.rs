//! Command handling by state (spec §5.2).
//!
//! Every handler checks, in order: the state (LOCKED → 4, busy → 3, …), then the
//! parameters (→ 8), then command-specific conditions; a rejected command changes nothing
//! unless the spec says so (EXECUTE with a pending collision enters OBSTACLE_ERROR).

use super::activity::FreeMove;
use super::{Activity, Firmware};
use crate::board::{Arm, Board};
use crate::datum::DatumRun;
use crate::motion::MotionRun;
use crate::wire::{
    Code, DatumFlags, ErrorCode, FpuState, MessageCode, ReplyBody, Request, RequestFrame,
    SegmentFlags, SegmentWord, WaveformError, WireError,
};

type Parsed = Result<Request, WireError>;

use FpuState::*;

/// Stop processing a command with this error reply.
struct Reject(ErrorCode);

impl Firmware {
    pub(super) fn dispatch<B: Board>(&mut self, board: &mut B, frame: &crate::wire::CanFrame) {
        let Ok(id) = frame.identifier() else {
            // Node ids 77..127 address nobody.
            return;
        };
        if !(id.node.is_broadcast() || id.node == self.can_id) {
            return;
        }
        let payload = frame.payload();
        let Ok((seq, raw)) = RequestFrame::header(payload) else {
            // No sequence number or code to answer with.
            self.malformed_count = self.malformed_count.saturating_add(1);
            return;
        };
        let Some(code) = Code::from_u8(raw) else {
            self.reply(seq, raw, ErrorCode::InvalidCommand);
            return;
        };
        let parsed = Request::parse(code, &payload[2..]);
        if parsed.is_err() {
            self.malformed_count = self.malformed_count.saturating_add(1);
        }
        let result = match code {
            Code::ConfigMotion => return self.config_motion(seq, parsed),
            Code::ReadRegister => return self.read_register(seq, parsed),
            Code::GetFirmwareVersion => return self.firmware_version(seq),
            Code::ReadSerialNumber => {
                let serial = self.serial;
                return self.reply_body(seq, raw, ReplyBody::SerialNumber(serial));
            }
            Code::CheckIntegrity => return self.check_integrity(board, seq, parsed),
            Code::ResetFpu => self.reset_fpu(board, seq, parsed),
            Code::ExecuteMotion => self.execute_motion(board, seq, parsed),
            Code::AbortMotion => self.abort_motion(parsed),
            Code::LockUnit => self.lock_unit(parsed),
            Code::UnlockUnit => self.unlock_unit(parsed),
            Code::PingFpu => param(parsed).map(|_| ()),
            Code::FindDatum => self.find_datum(board, seq, parsed),
            Code::ResetStepCounter => self.reset_step_counter(parsed),
            Code::RepeatMotion => self.arm_waveform(parsed, false),
            Code::ReverseMotion => self.arm_waveform(parsed, true),
            Code::EnableBetaCollisionProtection => self.enable_protection(board, parsed, Arm::Beta),
            Code::EnableAlphaLimitProtection => self.enable_protection(board, parsed, Arm::Alpha),
            Code::FreeBetaCollision => self.free(board, seq, parsed, Arm::Beta),
            Code::FreeAlphaLimitBreach => self.free(board, seq, parsed, Arm::Alpha),
            Code::SetUstepLevel | Code::SetTicksPerSegment | Code::SetStepsPerSegment => {
                self.set_parameter(parsed)
            }
            Code::EnableMove => self.enable_move(parsed),
            Code::WriteSerialNumber => self.write_serial(board, parsed),
        };
        match result {
            // Free moves and resets answer when they complete.
            Ok(()) if self.answers_later(code) => {}
            Ok(()) => self.reply(seq, raw, ErrorCode::Ok),
            Err(Reject(e)) => self.reply(seq, raw, e),
        }
        if code == Code::AbortMotion {
            self.after_abort_reply();
        }
    }

    fn answers_later(&self, code: Code) -> bool {
        match code {
            Code::ResetFpu => matches!(self.activity, Activity::Resetting { .. }),
            Code::FreeBetaCollision | Code::FreeAlphaLimitBreach => {
                matches!(self.activity, Activity::Freeing(_))
            }
            _ => false,
        }
    }

    /// An unresolved collision or limit breach rejects motion and enters OBSTACLE_ERROR.
    fn pending_fault(&mut self) -> Result<(), Reject> {
        if self.collided || self.limit_breach {
            self.state = ObstacleError;
            let e = if self.collided {
                ErrorCode::Collision
            } else {
                ErrorCode::LimitBreach
            };
            return Err(Reject(e));
        }
        Ok(())
    }

    /// LOCKED → 4; moving, searching or freeing → 3.
    fn idle_and_unlocked(&self) -> Result<(), Reject> {
        match self.state {
            Locked => Err(Reject(ErrorCode::Ignored)),
            _ if self.busy() => Err(Reject(ErrorCode::InvalidCommand)),
            _ => Ok(()),
        }
    }

    fn busy(&self) -> bool {
        !matches!(self.activity, Activity::Idle)
    }

    fn config_motion(&mut self, seq: u8, parsed: Parsed) {
        let (flags, alpha, beta) = match parsed {
            Ok(Request::ConfigMotion { flags, alpha, beta }) => (flags, alpha, beta),
            // Length errors: nothing to store; answer so the driver sees the fault.
            _ => {
                return self.config_reply(
                    seq,
                    ErrorCode::InvalidParameter,
                    WaveformError::BadValue,
                );
            }
        };
        match self.store_segment(flags, alpha, beta) {
            Ok(()) if flags.confirm => self.config_reply(seq, ErrorCode::Ok, WaveformError::Ok),
            Ok(()) => {}
            Err((error, detail)) if flags.confirm => self.config_reply(seq, error, detail),
            Err(_) => {}
        }
    }

    fn store_segment(
        &mut self,
        flags: SegmentFlags,
        alpha: SegmentWord,
        beta: SegmentWord,
    ) -> Result<(), (ErrorCode, WaveformError)> {
        match self.state {
            Locked => return Err((ErrorCode::Ignored, WaveformError::Undefined)),
            AtDatum | Loading | ReadyForward | ReadyReverse | Resting if !self.busy() => {}
            _ => return Err((ErrorCode::InvalidCommand, WaveformError::Undefined)),
        }
        if flags.first {
            self.waveform.begin();
            self.waveform_error = WaveformError::Ok;
            self.state = Loading;
        } else if self.state != Loading {
            self.waveform_error = WaveformError::Sequence;
            return Err((ErrorCode::WaveformRejected, WaveformError::Sequence));
        }
        let too_large = |w: SegmentWord| !w.pause && w.magnitude > self.max_steps;
        let stored = if too_large(alpha) || too_large(beta) {
            Err(WaveformError::BadValue)
        } else {
            // Both magnitudes fit in 14 bits, hence in i16.
            self.waveform
                .push(alpha.steps() as i16, beta.steps() as i16)
        };
        if let Err(detail) = stored {
            self.waveform.invalidate();
            self.waveform_error = detail;
            self.state = Resting;
            return Err((ErrorCode::WaveformRejected, detail));
        }
        if flags.last {
            self.waveform.finish();
            self.state = ReadyForward;
        }
        Ok(())
    }

    fn config_reply(&mut self, seq: u8, error: ErrorCode, waveform_error: WaveformError) {
        let body = ReplyBody::ConfigMotion {
            state: self.state,
            error,
            // One byte on the wire: a full 256-segment table reads as 255 (spec §6.2).
            segments: self.waveform.len().min(255) as u8,
            waveform_error,
        };
        self.reply_body(seq, Code::ConfigMotion.get(), body);
    }

    fn read_register(&mut self, seq: u8, parsed: Parsed) {
        let (address, error) = match parsed {
            Ok(Request::ReadRegister { address }) => (address, ErrorCode::Ok),
            _ => (0, ErrorCode::InvalidParameter),
        };
        let value = if error == ErrorCode::Ok {
            self.register(address)
        } else {
            0xFF
        };
        let body = ReplyBody::Register {
            state: self.state,
            error,
            address,
            value,
        };
        self.reply_body(seq, Code::ReadRegister.get(), body);
    }

    fn firmware_version(&mut self, seq: u8) {
        let v = self.config.version;
        let body = ReplyBody::FirmwareVersion {
            major: v.major,
            minor: v.minor,
            patch: v.patch,
            date: v.date,
        };
        self.reply_body(seq, Code::GetFirmwareVersion.get(), body);
    }

    fn check_integrity<B: Board>(&mut self, board: &B, seq: u8, parsed: Parsed) {
        let error = match (self.state, &parsed) {
            (Moving | DatumSearch | ReadyForward | ReadyReverse, _) => ErrorCode::InvalidCommand,
            (_, Err(_)) => ErrorCode::InvalidParameter,
            _ => ErrorCode::Ok,
        };
        let crc32 = if error == ErrorCode::Ok {
            crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(board.program_image())
        } else {
            0
        };
        let body = ReplyBody::Integrity {
            state: self.state,
            error,
            crc32,
        };
        self.reply_body(seq, Code::CheckIntegrity.get(), body);
    }

    fn reset_fpu<B: Board>(
        &mut self,
        board: &mut B,
        seq: u8,
        parsed: Parsed,
    ) -> Result<(), Reject> {
        param(parsed)?;
        self.activity = Activity::Resetting {
            seq,
            until: board.now() + self.config.reset_duration,
        };
        Ok(())
    }

    fn execute_motion<B: Board>(
        &mut self,
        board: &mut B,
        seq: u8,
        parsed: Parsed,
    ) -> Result<(), Reject> {
        if self.state == Locked {
            return Err(Reject(ErrorCode::Ignored));
        }
        self.pending_fault()?;
        match self.state {
            ReadyForward | ReadyReverse if !self.busy() => {}
            Uninitialized | AtDatum | Loading | Resting => {
                return Err(Reject(ErrorCode::WaveformNotReady));
            }
            _ => return Err(Reject(ErrorCode::InvalidCommand)),
        }
        param(parsed)?;
        if !(self.waveform.ready() && self.waveform.valid()) {
            return Err(Reject(ErrorCode::WaveformRejected));
        }
        board.set_motor_power(true);
        let start = board.now() + self.config.start_latency;
        self.activity = Activity::Moving(MotionRun::new(seq, start));
        self.state = Moving;
        Ok(())
    }

    fn abort_motion(&mut self, parsed: Parsed) -> Result<(), Reject> {
        param(parsed)?;
        match self.state {
            Moving | DatumSearch => {
                // The motion task sees the abort at once: no further steps.
                self.aborted = Some(match &self.activity {
                    Activity::Datum(run) => (run.seq, MessageCode::FinishedDatum),
                    Activity::Moving(run) => (run.seq, MessageCode::FinishedMotion),
                    _ => (0, MessageCode::FinishedMotion),
                });
                self.activity = Activity::Idle;
                self.referenced = false;
                self.waveform.invalidate();
                self.state = Aborted;
                Ok(())
            }
            Loading | ReadyForward | ReadyReverse => {
                self.waveform.invalidate();
                self.state = Resting;
                Ok(())
            }
            Resting => {
                self.waveform.invalidate();
                Ok(())
            }
            _ => Err(Reject(ErrorCode::Ignored)),
        }
    }

    /// FINISHED follows the ABORT reply of an aborted motion or search (spec §4.3).
    fn after_abort_reply(&mut self) {
        if let Some((seq, code)) = self.aborted.take() {
            self.send_finished(seq, code, ErrorCode::Ok);
        }
    }

    fn lock_unit(&mut self, parsed: Parsed) -> Result<(), Reject> {
        self.idle_and_unlocked()?;
        param(parsed)?;
        if self.state == Aborted {
            self.referenced = false;
            self.waveform.invalidate();
        }
        self.state = Locked;
        Ok(())
    }

    fn unlock_unit(&mut self, parsed: Parsed) -> Result<(), Reject> {
        if self.state != Locked {
            return Err(Reject(ErrorCode::Ignored));
        }
        param(parsed)?;
        self.state = if self.collided || self.limit_breach {
            self.referenced = false;
            ObstacleError
        } else if !self.referenced {
            Uninitialized
        } else if self.waveform.ready() && self.waveform.valid() {
            if self.waveform.reversed() {
                ReadyReverse
            } else {
                ReadyForward
            }
        } else if self.counts == [0, 0] {
            AtDatum
        } else {
            Resting
        };
        Ok(())
    }

    fn find_datum<B: Board>(
        &mut self,
        board: &mut B,
        seq: u8,
        parsed: Parsed,
    ) -> Result<(), Reject> {
        match self.state {
            Locked => return Err(Reject(ErrorCode::Ignored)),
            Uninitialized | AtDatum | ReadyForward | ReadyReverse | Resting if !self.busy() => {}
            _ => return Err(Reject(ErrorCode::InvalidCommand)),
        }
        self.pending_fault()?;
        let flags = match param(parsed)? {
            Request::FindDatum(f) if !(f.skip_alpha && f.skip_beta) => f,
            _ => return Err(Reject(ErrorCode::InvalidParameter)),
        };
        if flags.auto && !self.referenced {
            self.state = Uninitialized;
            return Err(Reject(ErrorCode::AutoDatumUninitialized));
        }
        if !flags.skip_alpha && self.switches.alpha {
            self.state = Uninitialized;
            return Err(Reject(ErrorCode::DatumOnLimitSwitch));
        }
        let dirs = [
            (!flags.skip_alpha).then_some(-1),
            (!flags.skip_beta).then_some(self.beta_search_direction(flags)),
        ];
        let limits = (!flags.no_timeout)
            .then_some([self.config.alpha_datum_limit, self.config.beta_datum_limit]);
        board.set_motor_power(true);
        self.referenced = false;
        self.waveform.invalidate();
        self.state = DatumSearch;
        self.activity =
            Activity::Datum(DatumRun::new(seq, dirs, self.switches, limits, board.now()));
        Ok(())
    }

    fn beta_search_direction(&self, flags: DatumFlags) -> i8 {
        if flags.auto {
            if self.counts[1] < 0 { 1 } else { -1 }
        } else if flags.beta_anticlockwise {
            1
        } else {
            -1
        }
    }

    fn reset_step_counter(&mut self, parsed: Parsed) -> Result<(), Reject> {
        self.idle_and_unlocked()?;
        let Request::ResetStepCounter { alpha, beta } = param(parsed)? else {
            return Err(Reject(ErrorCode::InvalidParameter));
        };
        self.counts = [alpha, beta];
        self.referenced = false;
        if self.state == AtDatum {
            self.state = Resting;
        }
        Ok(())
    }

    /// REPEAT_MOTION (`reversed` false) and REVERSE_MOTION (true).
    fn arm_waveform(&mut self, parsed: Parsed, reversed: bool) -> Result<(), Reject> {
        let (already, from) = if reversed {
            (ReadyReverse, ReadyForward)
        } else {
            (ReadyForward, ReadyReverse)
        };
        match self.state {
            Locked => return Err(Reject(ErrorCode::Ignored)),
            s if s == already => return Err(Reject(ErrorCode::Ignored)),
            s if (s == from || s == Resting) && !self.busy() => {}
            _ => return Err(Reject(ErrorCode::InvalidCommand)),
        }
        if !self.waveform.valid() {
            return Err(Reject(ErrorCode::WaveformNotReady));
        }
        param(parsed)?;
        self.waveform.arm(reversed);
        self.state = already;
        Ok(())
    }

    /// ENABLE_BETA_COLLISION_PROTECTION (`Arm::Beta`) / ENABLE_ALPHA_LIMIT_PROTECTION.
    /// Accepted in every state because the driver sends it to all FPUs; it only changes
    /// the state of an FPU in OBSTACLE_ERROR whose last fault is now cleared.
    fn enable_protection<B: Board>(
        &mut self,
        board: &mut B,
        parsed: Parsed,
        arm: Arm,
    ) -> Result<(), Reject> {
        param(parsed)?;
        match arm {
            Arm::Beta => {
                self.collision_protection = true;
                self.collided = false;
            }
            Arm::Alpha => {
                self.limit_protection = true;
                self.limit_breach = false;
            }
        }
        if self.state == ObstacleError && !self.busy() && !self.collided && !self.limit_breach {
            self.waveform.invalidate();
            self.state = Resting;
            board.set_motor_power(true);
        }
        Ok(())
    }

    fn free<B: Board>(
        &mut self,
        board: &mut B,
        seq: u8,
        parsed: Parsed,
        arm: Arm,
    ) -> Result<(), Reject> {
        match self.state {
            Locked => return Err(Reject(ErrorCode::Ignored)),
            ObstacleError if !self.busy() => {}
            _ => return Err(Reject(ErrorCode::InvalidCommand)),
        }
        let dir = match (param(parsed)?, arm) {
            (Request::FreeBetaCollision(d), Arm::Beta)
            | (Request::FreeAlphaLimitBreach(d), Arm::Alpha) => d,
            _ => return Err(Reject(ErrorCode::InvalidParameter)),
        };
        match arm {
            Arm::Beta => self.collision_protection = false,
            Arm::Alpha => self.limit_protection = false,
        }
        board.set_motor_power(true);
        self.activity = Activity::Freeing(FreeMove {
            seq,
            arm,
            dir: dir.sign(),
            remaining: self.config.free_move_steps,
            next_step: board.now(),
        });
        Ok(())
    }

    fn set_parameter(&mut self, parsed: Parsed) -> Result<(), Reject> {
        if self.state != Uninitialized || self.busy() {
            return Err(Reject(ErrorCode::Ignored));
        }
        match param(parsed)? {
            Request::SetUstepLevel(level) => self.ustep_level = level,
            Request::SetTicksPerSegment(ticks) => self.ticks_per_segment = ticks,
            Request::SetStepsPerSegment { min, max } => {
                self.min_steps = min;
                self.max_steps = max;
            }
            _ => return Err(Reject(ErrorCode::InvalidParameter)),
        }
        Ok(())
    }

    fn enable_move(&mut self, parsed: Parsed) -> Result<(), Reject> {
        match self.state {
            Moving | DatumSearch => return Err(Reject(ErrorCode::InvalidCommand)),
            Aborted | Uninitialized | Resting | ReadyForward | ReadyReverse if !self.busy() => {}
            _ => return Err(Reject(ErrorCode::Ignored)),
        }
        param(parsed)?;
        self.waveform.consume();
        self.state = Resting;
        Ok(())
    }

    fn write_serial<B: Board>(&mut self, board: &mut B, parsed: Parsed) -> Result<(), Reject> {
        let Request::WriteSerialNumber(serial) = param(parsed)? else {
            return Err(Reject(ErrorCode::InvalidParameter));
        };
        board.store_serial(serial);
        self.serial = serial;
        Ok(())
    }
}

/// A malformed parameter block is answered with error 8.
fn param(parsed: Parsed) -> Result<Request, Reject> {
    parsed.map_err(|_| Reject(ErrorCode::InvalidParameter))
}
