//! What the driver knows of each FPU, from its replies (spec §4.3).

use fpu_firmware::wire::{Code, ErrorCode, FpuState, StatusWord, WaveformError};

/// A command waiting for its reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pending {
    /// Its code.
    pub code: Code,
    /// Its sequence number.
    pub seq: u8,
    /// When it times out (virtual or wall ms, the caller's clock).
    pub deadline_ms: u64,
}

/// One FPU as the driver sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct FpuMirror {
    /// Last reported state (`Unknown` until the first reply).
    pub state: FpuState,
    /// Last status word.
    pub status: StatusWord,
    /// Last reported counts.
    pub steps: [i32; 2],
    /// Deviations of the last datum search.
    pub deviations: [i16; 2],
    /// Last error nibble.
    pub last_error: ErrorCode,
    /// Waveform status of the last confirmed CONFIG_MOTION reply (4 = undefined at start).
    pub waveform_status: WaveformError,
    /// Segments the FPU says it has stored.
    pub segments: u8,
    /// Commands waiting for replies.
    pub pending: Vec<Pending>,
    /// Sequence number of the last unicast command.
    pub seq: u8,
    /// Serial number, once read.
    pub serial: Option<[u8; 6]>,
    /// Firmware version, once read.
    pub firmware: Option<(u8, u8, u8)>,
    /// Replies that timed out.
    pub timeouts: u32,
    /// FINISHED_MOTION outcomes that were collisions / limit breaches.
    pub collisions: u32,
    /// CAN overflow warnings.
    pub overflows: u32,
    /// Last READ_REGISTER answer (address, value).
    pub register: Option<(u16, u8)>,
    /// Last CHECK_INTEGRITY answer.
    pub crc32: Option<u32>,
}

impl Default for FpuMirror {
    fn default() -> Self {
        FpuMirror {
            state: FpuState::Unknown,
            status: StatusWord::default(),
            steps: [0, 0],
            deviations: [0, 0],
            last_error: ErrorCode::Ok,
            waveform_status: WaveformError::Undefined,
            segments: 0,
            pending: Vec::new(),
            seq: 0,
            serial: None,
            firmware: None,
            timeouts: 0,
            collisions: 0,
            overflows: 0,
            register: None,
            crc32: None,
        }
    }
}

impl FpuMirror {
    /// Whether a command with this code waits for its reply.
    pub fn is_pending(&self, code: Code) -> bool {
        self.pending.iter().any(|p| p.code == code)
    }

    pub(super) fn clear_pending(&mut self, code: Code) {
        self.pending.retain(|p| p.code != code);
    }

    /// Retires the one command a reply answers: the oldest pending one with its code and
    /// sequence number (or, failing that, the oldest with its code).
    pub(super) fn retire(&mut self, code: Code, seq: u8) {
        let k = self
            .pending
            .iter()
            .position(|p| p.code == code && p.seq == seq)
            .or_else(|| self.pending.iter().position(|p| p.code == code));
        if let Some(k) = k {
            self.pending.remove(k);
        }
    }
}

/// The grid summary (spec §7.4), in its order of precedence.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GridState {
    /// Some FPU aborted.
    Aborted,
    /// Some FPU in OBSTACLE_ERROR.
    Collision,
    /// Some unlocked FPU not initialised.
    Uninitialized,
    /// Some FPU searching its datum.
    DatumSearch,
    /// Some FPU at datum.
    AtDatum,
    /// Some FPU loading.
    Loading,
    /// Some FPU ready forward.
    ReadyForward,
    /// Some FPU ready reversed.
    ReadyReverse,
    /// Some FPU moving.
    Moving,
    /// Everything else.
    Finished,
}

/// Summarises mirrors as the driver does.
pub fn summary(fpus: &[FpuMirror]) -> GridState {
    use FpuState as S;
    let any = |s: S| fpus.iter().any(|f| f.state == s);
    let count = |s: S| fpus.iter().filter(|f| f.state == s).count();
    if any(S::Aborted) {
        GridState::Aborted
    } else if any(S::ObstacleError) {
        GridState::Collision
    } else if count(S::Uninitialized) > 0 {
        // (The driver subtracts LOCKED FPUs from the UNINITIALIZED count; a locked FPU
        // reports LOCKED, never UNINITIALIZED, so the count is already clean.)
        GridState::Uninitialized
    } else if any(S::DatumSearch) {
        GridState::DatumSearch
    } else if any(S::AtDatum) {
        GridState::AtDatum
    } else if any(S::Loading) {
        GridState::Loading
    } else if any(S::ReadyForward) {
        GridState::ReadyForward
    } else if any(S::ReadyReverse) {
        GridState::ReadyReverse
    } else if any(S::Moving) {
        GridState::Moving
    } else {
        GridState::Finished
    }
}

impl FpuMirror {
    /// The serial number as text ("" until read).
    pub fn serial_text(&self) -> String {
        self.serial
            .map(|s| {
                let end = s.iter().position(|&b| b == 0).unwrap_or(6);
                String::from_utf8_lossy(&s[..end]).into_owned()
            })
            .unwrap_or_default()
    }
}
