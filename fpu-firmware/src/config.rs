//! Build-time parameters of the firmware.

use crate::board::{TICKS_PER_MS, Ticks};
use crate::wire::FirmwareDate;

/// Firmware version and date as reported by GET_FIRMWARE_VERSION and registers 0x61..0x66.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FirmwareVersion {
    /// Major version; the driver needs ≥ 2 for datum searches.
    pub major: u8,
    /// Minor version.
    pub minor: u8,
    /// Patch level.
    pub patch: u8,
    /// Build date.
    pub date: FirmwareDate,
}

/// Parameters that a real firmware would fix at build time; a simulator varies them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FirmwareConfig {
    /// Reported version.
    pub version: FirmwareVersion,
    /// Time RESET_FPU takes before it replies.
    pub reset_duration: Ticks,
    /// Time between accepting EXECUTE_MOTION and the first segment.
    pub start_latency: Ticks,
    /// Step interval of the datum search.
    pub datum_step_interval: Ticks,
    /// Datum time-out: most alpha steps a search may travel.
    pub alpha_datum_limit: u32,
    /// Datum time-out: most beta steps a search may travel.
    pub beta_datum_limit: u32,
    /// Steps of one FREE_BETA_COLLISION / FREE_ALPHA_LIMIT_BREACH move.
    pub free_move_steps: u8,
    /// Step interval of a free move.
    pub free_step_interval: Ticks,
    /// Highest microstep pulse rate the driver chip sustains; a segment needing more
    /// (steps × microstep level per second) is a step-timing error.
    pub max_pulse_rate_hz: u32,
    /// Default segment duration (125 ms).
    pub ticks_per_segment: u32,
    /// Default minimum steps per segment: shorter segments run at this rate and stop
    /// early (seed §2.3).
    pub min_steps_per_segment: u16,
    /// Default maximum steps per segment; larger segments are rejected.
    pub max_steps_per_segment: u16,
}

impl FirmwareVersion {
    /// What the old reference simulator reports (2.0.0 of 2018-01-01), as in the captured
    /// traces of spec Appendix A.
    pub const REFERENCE_SIMULATOR: FirmwareVersion = FirmwareVersion {
        major: 2,
        minor: 0,
        patch: 0,
        date: FirmwareDate {
            year: 18,
            month: 1,
            day: 1,
        },
    };
}

impl FirmwareConfig {
    /// This firmware's own version.
    pub const VERSION: FirmwareVersion = FirmwareVersion {
        major: 2,
        minor: 1,
        patch: 0,
        date: FirmwareDate {
            year: 26,
            month: 12,
            day: 13,
        },
    };
}

impl Default for FirmwareConfig {
    fn default() -> Self {
        FirmwareConfig {
            version: FirmwareConfig::VERSION,
            reset_duration: 100 * TICKS_PER_MS,
            start_latency: 0,
            // 500 steps/s, the lowest speed above the motor resonance.
            datum_step_interval: 2 * TICKS_PER_MS,
            alpha_datum_limit: 500,
            beta_datum_limit: 2500,
            free_move_steps: 10,
            free_step_interval: 2 * TICKS_PER_MS,
            max_pulse_rate_hz: 8_000,
            ticks_per_segment: 1_250_000,
            min_steps_per_segment: 62,
            max_steps_per_segment: 251,
        }
    }
}
