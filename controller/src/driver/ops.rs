//! The high-level operations of spec §7.3, as async functions: preconditions checked on
//! the mirrors before anything is sent, then the commands, then the outcome (§7.5).
//!
//! An FPU selection is a list of driver ids; an empty list means every FPU.

use fpu_firmware::wire::{Code, DatumFlags, Direction, FpuState, MessageCode, Request, StatusWord};

use super::classify::outcome;
use super::core::{Driver, Event};
use super::error::DriverError;
use super::link::GridDriver;
use super::mirror::GridState;

use FpuState as S;

/// How EXECUTE_MOTION / ABORT_MOTION reach the FPUs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Dispatch {
    /// The gateways' SYNC slot: every bus of every gateway at once (all FPUs selected).
    #[default]
    Sync,
    /// One CAN broadcast per populated bus (all FPUs selected).
    Broadcast,
    /// One command per selected FPU.
    Unicast,
}

/// Which way the beta arm searches its datum.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SearchMode {
    /// Towards decreasing counts (from positive beta).
    #[default]
    Clockwise,
    /// Towards increasing counts (from negative beta).
    AntiClockwise,
    /// The firmware decides from its (referenced) step counter.
    Auto,
    /// Leave this FPU out.
    Skip,
}

/// Which arms a datum search moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ArmSelection {
    /// Both.
    #[default]
    Both,
    /// Alpha only.
    Alpha,
    /// Beta only.
    Beta,
}

/// Options of a datum search.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DatumOptions {
    /// The mode of every selected FPU not in `modes`.
    pub mode: SearchMode,
    /// Per-FPU modes.
    pub modes: Vec<(usize, SearchMode)>,
    /// Arms to search.
    pub arms: ArmSelection,
    /// Switch the firmware's own search time-out off.
    pub no_firmware_timeout: bool,
    /// Skip the driver's count protection (the caller checked the direction against
    /// positions it trusts more than the counters).
    pub no_count_protection: bool,
}

/// Beta counts below this make a clockwise search run away from the datum (−5°).
pub const CLOCKWISE_BETA_FLOOR: i32 = -421;

const BUSY: [FpuState; 2] = [S::Moving, S::DatumSearch];

impl GridDriver {
    /// The selection (empty = all), checked against the grid.
    pub fn select(&self, fpus: &[usize]) -> Result<Vec<usize>, DriverError> {
        if let Some(&bad) = fpus.iter().find(|&&f| f >= self.core.fpus.len()) {
            return Err(DriverError::InvalidFpuId(bad));
        }
        Ok(if fpus.is_empty() {
            (0..self.core.fpus.len()).collect()
        } else {
            fpus.to_vec()
        })
    }

    fn all(&self) -> Vec<usize> {
        (0..self.core.fpus.len()).collect()
    }

    fn state(&self, f: usize) -> FpuState {
        self.core.fpus[f].state
    }

    fn refuse_busy(&self, fpus: &[usize]) -> Result<(), DriverError> {
        match fpus.iter().find(|&&f| BUSY.contains(&self.state(f))) {
            Some(&fpu) => Err(DriverError::StillBusy { fpu }),
            None => Ok(()),
        }
    }

    fn refuse_faulted(&self, fpus: &[usize]) -> Result<(), DriverError> {
        for &fpu in fpus {
            match self.state(fpu) {
                S::ObstacleError => return Err(DriverError::UnresolvedCollision { fpu }),
                S::Aborted => return Err(DriverError::InAbortedState { fpu }),
                _ => {}
            }
        }
        Ok(())
    }

    /// The grid summary (spec §7.4).
    pub fn grid_state(&self) -> GridState {
        self.core.summary()
    }

    /// PING the selected FPUs that are not moving; their counts and states refresh.
    pub async fn ping(&mut self, fpus: &[usize]) -> Result<(), DriverError> {
        for f in self.select(fpus)? {
            if !BUSY.contains(&self.state(f)) {
                self.core.send(f, Request::PingFpu);
            }
        }
        self.settle().await
    }

    /// PING the selected FPUs this driver has moving or searching their datum, which
    /// [`GridDriver::ping`] skips (as the grid driver's pingFPUs does). The firmware
    /// answers a ping in any state (spec §5.2), so an end-of-motion message lost on the
    /// bus does not leave an FPU moving here for good, its counts of before the move.
    pub async fn ping_busy(&mut self, fpus: &[usize]) -> Result<(), DriverError> {
        for f in self.select(fpus)? {
            if BUSY.contains(&self.state(f)) {
                self.core.send(f, Request::PingFpu);
            }
        }
        self.settle().await
    }

    /// initializeGrid: ping, firmware versions and serial numbers of every FPU.
    pub async fn initialize_grid(&mut self) -> Result<(), DriverError> {
        self.ping(&[]).await?;
        self.firmware_versions(&[]).await?;
        self.serial_numbers(&[]).await.map(|_| ())
    }

    /// Firmware versions of the selected FPUs (locked ones skipped: `None`).
    pub async fn firmware_versions(
        &mut self,
        fpus: &[usize],
    ) -> Result<Vec<Option<(u8, u8, u8)>>, DriverError> {
        let sel = self.select(fpus)?;
        for &f in &sel {
            if self.state(f) != S::Locked {
                self.core.send(f, Request::GetFirmwareVersion);
            }
        }
        self.settle().await?;
        Ok(sel.iter().map(|&f| self.core.fpus[f].firmware).collect())
    }

    /// Serial numbers of the selected FPUs (reading the firmware version first where it
    /// is not known yet, as the MOONS driver does).
    pub async fn serial_numbers(&mut self, fpus: &[usize]) -> Result<Vec<String>, DriverError> {
        let sel = self.select(fpus)?;
        for &f in &sel {
            if self.core.fpus[f].firmware.is_none() {
                self.core.send(f, Request::GetFirmwareVersion);
            }
            self.core.send(f, Request::ReadSerialNumber);
        }
        self.settle().await?;
        Ok(sel
            .iter()
            .map(|&f| self.core.fpus[f].serial_text())
            .collect())
    }

    /// Writes a serial number (≤ 6 printable ASCII characters, unique in the grid).
    pub async fn write_serial_number(
        &mut self,
        fpu: usize,
        serial: &str,
    ) -> Result<(), DriverError> {
        self.select(&[fpu])?;
        let bytes = serial.as_bytes();
        if bytes.is_empty() || bytes.len() > 6 || !bytes.iter().all(|b| (32..=126).contains(b)) {
            return Err(DriverError::InvalidParameter(format!(
                "serial number {serial:?}: 1 to 6 printable ASCII characters"
            )));
        }
        self.ping(&[]).await?;
        self.refuse_busy(&self.all())?;
        let serials = self.serial_numbers(&[]).await?;
        if let Some(other) = serials
            .iter()
            .position(|s| s == serial)
            .filter(|&o| o != fpu)
        {
            return Err(DriverError::DuplicateSerial {
                fpu: other,
                serial: serial.to_string(),
            });
        }
        let mut sn = [0u8; 6];
        sn[..bytes.len()].copy_from_slice(bytes);
        self.core.send(fpu, Request::WriteSerialNumber(sn));
        self.settle().await?;
        self.core.fpus[fpu].serial = Some(sn);
        outcome(
            &self.core.fpus,
            &[fpu],
            &fpu_firmware::wire::FpuState::REPORTABLE,
        )
    }

    /// RESET_FPU to the selected, unlocked FPUs: they reboot UNINITIALIZED, counts at 0.
    pub async fn reset(&mut self, fpus: &[usize]) -> Result<(), DriverError> {
        let sel = self.select(fpus)?;
        self.refuse_busy(&sel)?;
        let sel: Vec<usize> = sel
            .into_iter()
            .filter(|&f| self.state(f) != S::Locked)
            .collect();
        for &f in &sel {
            self.core.send(f, Request::ResetFpu);
        }
        self.settle().await?;
        outcome(&self.core.fpus, &sel, &[S::Uninitialized])
    }

    /// Datum search of the selected FPUs (spec §7.3 findDatum): the FPUs are pinged,
    /// states, switches, modes and the beta count protection checked, then FIND_DATUM
    /// goes to each; the call ends when every search finished.
    pub async fn find_datum(
        &mut self,
        options: &DatumOptions,
        fpus: &[usize],
    ) -> Result<(), DriverError> {
        let sel = self.select(fpus)?;
        self.ping(&sel).await?;
        let mode = |f: usize| {
            options
                .modes
                .iter()
                .find(|(g, _)| *g == f)
                .map_or(options.mode, |(_, m)| *m)
        };
        let sel: Vec<usize> = sel
            .into_iter()
            .filter(|&f| mode(f) != SearchMode::Skip)
            .collect();
        self.refuse_faulted(&sel)?;
        let unlocked: Vec<usize> = sel
            .iter()
            .copied()
            .filter(|&f| self.state(f) != S::Locked)
            .collect();
        if unlocked.is_empty() {
            return match sel.first() {
                Some(&fpu) => Err(DriverError::Locked { fpu }),
                None => Err(DriverError::NoMovableFpus),
            };
        }
        for &fpu in &unlocked {
            let m = &self.core.fpus[fpu];
            if BUSY.contains(&m.state) {
                return Err(DriverError::InvalidState {
                    fpu,
                    state: m.state,
                });
            }
            if options.arms != ArmSelection::Beta && m.status.alpha_switch() && m.steps[0] != 0 {
                return Err(DriverError::AlphaArmOnLimitSwitch { fpu });
            }
            let beta = m.steps[1];
            let protection = |reason: &str| DriverError::Protection {
                fpu,
                reason: format!("{reason} (beta counts {beta})"),
            };
            match mode(fpu) {
                SearchMode::Auto if options.no_firmware_timeout => {
                    return Err(DriverError::InvalidParameter(
                        "automatic datum search needs the firmware time-out".into(),
                    ));
                }
                _ if options.no_count_protection || options.arms == ArmSelection::Alpha => {}
                SearchMode::Clockwise if beta < CLOCKWISE_BETA_FLOOR => {
                    return Err(protection(
                        "a clockwise beta search would run away from the datum",
                    ));
                }
                SearchMode::AntiClockwise if beta > 0 => {
                    return Err(protection(
                        "an anti-clockwise beta search would run away from the datum",
                    ));
                }
                SearchMode::Auto if !m.status.referenced() => {
                    return Err(protection("automatic search needs a referenced FPU"));
                }
                _ => {}
            }
        }
        for &f in &unlocked {
            let m = mode(f);
            let flags = DatumFlags {
                skip_alpha: options.arms == ArmSelection::Beta,
                skip_beta: options.arms == ArmSelection::Alpha,
                auto: m == SearchMode::Auto,
                beta_anticlockwise: m == SearchMode::AntiClockwise,
                no_timeout: options.no_firmware_timeout,
            };
            self.core.send(f, Request::FindDatum(flags));
        }
        self.track("datum", Code::FindDatum, unlocked.len());
        self.settle().await?;
        let want: &[FpuState] = match options.arms {
            ArmSelection::Both => &[S::AtDatum],
            _ => &[S::AtDatum, S::Uninitialized, S::Resting],
        };
        outcome(&self.core.fpus, &unlocked, want)
    }

    /// Starts the loaded waveforms of the selected FPUs. SYNC and broadcasts need the
    /// whole grid selected; otherwise one EXECUTE_MOTION per FPU is sent.
    pub async fn start_execute(
        &mut self,
        dispatch: Dispatch,
        fpus: &[usize],
    ) -> Result<Vec<usize>, DriverError> {
        let sel = self.select(fpus)?;
        self.refuse_faulted(&sel)?;
        let mut movable = Vec::new();
        for &fpu in &sel {
            let m = &self.core.fpus[fpu];
            if matches!(m.state, S::ReadyForward | S::ReadyReverse) {
                if !(m.status.waveform_valid() && m.status.waveform_ready()) {
                    return Err(DriverError::WaveformNotReady { fpu });
                }
                movable.push(fpu);
            }
        }
        if movable.is_empty() {
            return Err(DriverError::NoMovableFpus);
        }
        let whole = sel.len() == self.core.fpus.len();
        match (dispatch, whole) {
            (Dispatch::Sync, true) => self.core.sync(1),
            (Dispatch::Broadcast, true) => {
                for (g, bus) in self.core.buses() {
                    self.core.broadcast(g, bus, Request::ExecuteMotion);
                }
            }
            _ => {
                for &f in &movable {
                    self.core.send(f, Request::ExecuteMotion);
                }
            }
        }
        self.core.events.clear();
        self.flush().await?;
        Ok(movable)
    }

    /// Waits until the motions of `moving` (from [`GridDriver::start_execute`]) finished.
    pub async fn wait_motion(&mut self, moving: &[usize]) -> Result<(), DriverError> {
        self.track("motion", Code::ExecuteMotion, moving.len());
        self.settle_keeping_events().await?;
        outcome(&self.core.fpus, moving, &[S::Resting])
    }

    /// Waits for the motions of `moving` as [`GridDriver::wait_motion`] does, except
    /// that the first collision or limit breach among them stops the rest: those still
    /// moving are aborted (unicast, so FPUs that finished keep their waveform for a
    /// reverse). Once one FPU stopped off its path the rest of the plan is no longer
    /// verified, and its neighbours would run on into it. Returns the outcome and the
    /// FPUs aborted (none if no contact came). The MOONS driver's wait only waits.
    pub async fn wait_motion_halting(
        &mut self,
        moving: &[usize],
    ) -> (Result<(), DriverError>, Vec<usize>) {
        self.track("motion", Code::ExecuteMotion, moving.len());
        let contact = |core: &Driver| {
            core.events.iter().any(|e| {
                matches!(e, Event::Reply { fpu, reply } if moving.contains(fpu)
                    && matches!(reply.message(),
                        Some(MessageCode::WarnCollisionBeta | MessageCode::WarnLimitAlpha)))
            })
        };
        let mut aborted = Vec::new();
        match self.settle_until(contact).await {
            Err(e) => return (Err(e), aborted),
            Ok(false) => {}
            Ok(true) => {
                // Not finished: moving, or started with no reply heard yet (a contact
                // at once); those the contact stopped are left alone.
                aborted = moving
                    .iter()
                    .copied()
                    .filter(|&f| {
                        let m = &self.core.fpus[f];
                        m.is_pending(Code::ExecuteMotion) && m.state != S::ObstacleError
                    })
                    .collect();
                for &f in &aborted {
                    self.core.send(f, Request::AbortMotion);
                }
            }
        }
        let result = match self.settle_keeping_events().await {
            Ok(()) => outcome(&self.core.fpus, moving, &[S::Resting]),
            Err(e) => Err(e),
        };
        (result, aborted)
    }

    /// executeMotion: start and wait.
    pub async fn execute(&mut self, dispatch: Dispatch, fpus: &[usize]) -> Result<(), DriverError> {
        let moving = self.start_execute(dispatch, fpus).await?;
        self.wait_motion(&moving).await
    }

    /// abortMotion: drops every queued command, then ABORT_MOTION by SYNC, broadcasts or
    /// unicast; waits until nothing moves or is pending.
    pub async fn abort(&mut self, dispatch: Dispatch, fpus: &[usize]) -> Result<(), DriverError> {
        let sel = self.select(fpus)?;
        self.core.discard_outgoing();
        let whole = sel.len() == self.core.fpus.len();
        match (dispatch, whole) {
            (Dispatch::Sync, true) => self.core.sync(0),
            (Dispatch::Broadcast, true) => {
                for (g, bus) in self.core.buses() {
                    self.core.broadcast(g, bus, Request::AbortMotion);
                }
            }
            _ => {
                for &f in &sel {
                    self.core.send(f, Request::AbortMotion);
                }
            }
        }
        self.settle_keeping_events().await
    }

    fn replay(
        &mut self,
        fpus: &[usize],
        request: Request,
        from: [FpuState; 2],
    ) -> Result<Vec<usize>, DriverError> {
        let sel = self.select(fpus)?;
        self.refuse_faulted(&self.all())?;
        self.refuse_busy(&self.all())?;
        let movable: Vec<usize> = sel
            .into_iter()
            .filter(|&f| from.contains(&self.state(f)) && self.core.fpus[f].status.waveform_valid())
            .collect();
        if movable.is_empty() {
            return Err(DriverError::NoMovableFpus);
        }
        for &f in &movable {
            self.core.send(f, request);
        }
        Ok(movable)
    }

    /// reverseMotion: the loaded waveform will run backwards on the next execute.
    pub async fn reverse(&mut self, fpus: &[usize]) -> Result<(), DriverError> {
        let moved = self.replay(fpus, Request::ReverseMotion, [S::ReadyForward, S::Resting])?;
        self.settle().await?;
        outcome(&self.core.fpus, &moved, &[S::ReadyReverse])
    }

    /// repeatMotion: the loaded waveform will run forwards again.
    pub async fn repeat(&mut self, fpus: &[usize]) -> Result<(), DriverError> {
        let moved = self.replay(fpus, Request::RepeatMotion, [S::ReadyReverse, S::Resting])?;
        self.settle().await?;
        outcome(&self.core.fpus, &moved, &[S::ReadyForward])
    }

    /// LOCK_UNIT: the FPU stops acting on motion commands (a fixed obstacle).
    pub async fn lock(&mut self, fpu: usize) -> Result<(), DriverError> {
        self.select(&[fpu])?;
        self.refuse_busy(&[fpu])?;
        self.core.send(fpu, Request::LockUnit);
        self.settle().await?;
        match self.state(fpu) {
            S::Locked => Ok(()),
            state => Err(DriverError::InvalidState { fpu, state }),
        }
    }

    /// UNLOCK_UNIT of a locked FPU.
    pub async fn unlock(&mut self, fpu: usize) -> Result<(), DriverError> {
        self.select(&[fpu])?;
        if self.state(fpu) != S::Locked {
            return Err(DriverError::InvalidState {
                fpu,
                state: self.state(fpu),
            });
        }
        self.core.send(fpu, Request::UnlockUnit);
        self.settle().await?;
        outcome(
            &self.core.fpus,
            &[fpu],
            &[
                S::Uninitialized,
                S::AtDatum,
                S::ReadyForward,
                S::ReadyReverse,
                S::Resting,
                S::ObstacleError,
            ],
        )
    }

    /// ENABLE_MOVE: an aborted or uninitialised FPU becomes RESTING and may be moved.
    pub async fn enable_move(&mut self, fpu: usize) -> Result<(), DriverError> {
        self.select(&[fpu])?;
        self.refuse_busy(&self.all())?;
        self.core.send(fpu, Request::EnableMove);
        self.settle().await?;
        outcome(&self.core.fpus, &[fpu], &[S::Resting])
    }

    async fn free(&mut self, fpu: usize, request: Request) -> Result<StatusWord, DriverError> {
        self.select(&[fpu])?;
        self.refuse_busy(&self.all())?;
        if self.state(fpu) != S::ObstacleError {
            return Err(DriverError::InvalidState {
                fpu,
                state: self.state(fpu),
            });
        }
        self.core.send(fpu, request);
        self.settle().await?;
        let m = &self.core.fpus[fpu];
        match m.last_error {
            fpu_firmware::wire::ErrorCode::Ok => Ok(m.status),
            error => Err(DriverError::Rejected { fpu, error }),
        }
    }

    /// FREE_BETA_COLLISION: beta moves a few steps with protection off; the returned
    /// status says whether the collision circuit still senses contact.
    pub async fn free_beta_collision(
        &mut self,
        fpu: usize,
        dir: Direction,
    ) -> Result<StatusWord, DriverError> {
        self.free(fpu, Request::FreeBetaCollision(dir)).await
    }

    /// FREE_ALPHA_LIMIT_BREACH: alpha moves a few steps with protection off; the status
    /// says whether the limit switch is still active.
    pub async fn free_alpha_limit_breach(
        &mut self,
        fpu: usize,
        dir: Direction,
    ) -> Result<StatusWord, DriverError> {
        self.free(fpu, Request::FreeAlphaLimitBreach(dir)).await
    }

    async fn tell_every_fpu(
        &mut self,
        request: Request,
        want: &[FpuState],
    ) -> Result<(), DriverError> {
        let all = self.all();
        self.refuse_busy(&all)?;
        let targets: Vec<usize> = all
            .into_iter()
            .filter(|&f| self.state(f) != S::Locked)
            .collect();
        for &f in &targets {
            self.core.send(f, request);
        }
        self.settle().await?;
        outcome(&self.core.fpus, &targets, want)
    }

    /// ENABLE_BETA_COLLISION_PROTECTION to every FPU (after freeing): OBSTACLE_ERROR
    /// FPUs become RESTING.
    pub async fn enable_beta_collision_protection(&mut self) -> Result<(), DriverError> {
        self.tell_every_fpu(
            Request::EnableBetaCollisionProtection,
            &FpuState::REPORTABLE,
        )
        .await
    }

    /// ENABLE_ALPHA_LIMIT_PROTECTION to every FPU.
    pub async fn enable_alpha_limit_protection(&mut self) -> Result<(), DriverError> {
        self.tell_every_fpu(Request::EnableAlphaLimitProtection, &FpuState::REPORTABLE)
            .await
    }

    async fn set_parameter(&mut self, request: Request, fpus: &[usize]) -> Result<(), DriverError> {
        let sel = self.select(fpus)?;
        if let Some(fpu) = (0..self.core.fpus.len()).find(|&f| self.state(f) != S::Uninitialized) {
            return Err(DriverError::InvalidState {
                fpu,
                state: self.state(fpu),
            });
        }
        for &f in &sel {
            self.core.send(f, request);
        }
        self.settle().await?;
        outcome(&self.core.fpus, &sel, &[S::Uninitialized])
    }

    /// SET_USTEP_LEVEL (1, 2, 4 or 8); every FPU must be UNINITIALIZED.
    pub async fn set_ustep_level(&mut self, level: u8, fpus: &[usize]) -> Result<(), DriverError> {
        if ![1, 2, 4, 8].contains(&level) {
            return Err(DriverError::InvalidParameter(format!(
                "microstep level {level}: 1, 2, 4 or 8"
            )));
        }
        self.set_parameter(Request::SetUstepLevel(level), fpus)
            .await
    }

    /// SET_TICKS_PER_SEGMENT; every FPU must be UNINITIALIZED.
    pub async fn set_ticks_per_segment(
        &mut self,
        ticks: u32,
        fpus: &[usize],
    ) -> Result<(), DriverError> {
        let (lo, hi) = fpu_firmware::wire::TICKS_PER_SEGMENT_RANGE;
        if !(lo..=hi).contains(&ticks) {
            return Err(DriverError::InvalidParameter(format!(
                "ticks per segment {ticks}: {lo}..={hi}"
            )));
        }
        self.set_parameter(Request::SetTicksPerSegment(ticks), fpus)
            .await
    }

    /// SET_STEPS_PER_SEGMENT; every FPU must be UNINITIALIZED.
    pub async fn set_steps_per_segment(
        &mut self,
        min: u16,
        max: u16,
        fpus: &[usize],
    ) -> Result<(), DriverError> {
        let top = fpu_firmware::wire::MAX_STEPS_PER_SEGMENT;
        if min == 0 || min > max || max > top {
            return Err(DriverError::InvalidParameter(format!(
                "steps per segment {min}..{max}: need 1 ≤ min ≤ max ≤ {top}"
            )));
        }
        self.set_parameter(Request::SetStepsPerSegment { min, max }, fpus)
            .await
    }

    /// RESET_STEPCOUNTER: the counters of the selected FPUs take these values (the FPUs
    /// lose their reference).
    pub async fn reset_step_counters(
        &mut self,
        alpha: i32,
        beta: i32,
        fpus: &[usize],
    ) -> Result<(), DriverError> {
        const LIMIT: i32 = 1 << 24;
        if alpha.abs() >= LIMIT || beta.abs() >= LIMIT {
            return Err(DriverError::InvalidParameter(format!(
                "step counters ({alpha}, {beta}): |value| < 2^24"
            )));
        }
        let sel = self.select(fpus)?;
        self.refuse_busy(&sel)?;
        for &f in &sel {
            self.core.send(f, Request::ResetStepCounter { alpha, beta });
        }
        self.settle().await?;
        outcome(&self.core.fpus, &sel, &FpuState::REPORTABLE)
    }

    /// READ_REGISTER of the selected unlocked FPUs (`None` for locked ones).
    pub async fn read_register(
        &mut self,
        address: u16,
        fpus: &[usize],
    ) -> Result<Vec<Option<u8>>, DriverError> {
        let sel = self.select(fpus)?;
        for &f in &sel {
            self.core.fpus[f].register = None;
            if self.state(f) != S::Locked {
                self.core.send(f, Request::ReadRegister { address });
            }
        }
        self.settle().await?;
        Ok(sel
            .iter()
            .map(|&f| {
                self.core.fpus[f]
                    .register
                    .filter(|r| r.0 == address)
                    .map(|r| r.1)
            })
            .collect())
    }

    /// CHECK_INTEGRITY (firmware CRC32) of the selected unlocked FPUs that are at rest.
    pub async fn check_integrity(
        &mut self,
        fpus: &[usize],
    ) -> Result<Vec<Option<u32>>, DriverError> {
        let sel = self.select(fpus)?;
        for &fpu in &sel {
            let state = self.state(fpu);
            if !matches!(
                state,
                S::Unknown
                    | S::Uninitialized
                    | S::Locked
                    | S::AtDatum
                    | S::Resting
                    | S::Aborted
                    | S::ObstacleError
            ) {
                return Err(DriverError::InvalidState { fpu, state });
            }
        }
        for &f in &sel {
            self.core.fpus[f].crc32 = None;
            if self.state(f) != S::Locked {
                self.core.send(f, Request::CheckIntegrity);
            }
        }
        self.settle().await?;
        Ok(sel.iter().map(|&f| self.core.fpus[f].crc32).collect())
    }

    /// Whether a command with this code waits for a reply from any FPU.
    pub fn pending(&self, code: Code) -> bool {
        self.core.fpus.iter().any(|m| m.is_pending(code))
    }
}
