//! The driver's typed errors, one per result class of spec §7.5.

use fpu_firmware::wire::{ErrorCode, FpuState, WaveformError};

use planner::model::rules::Violation;

/// Why an operation failed. [`DriverError::code`] gives the MOONS driver's number.
#[derive(Debug, Clone, PartialEq)]
pub enum DriverError {
    /// Fewer gateway addresses than the grid needs (DE_INSUFFICENT_NUM_GATEWAYS).
    InsufficientGateways {
        /// Gateways the FPUs need.
        need: usize,
        /// Addresses given.
        given: usize,
    },
    /// A gateway could not be reached or dropped the connection (DE_NO_CONNECTION).
    NoConnection {
        /// Gateway.
        gateway: usize,
        /// Why.
        reason: String,
    },
    /// Replies did not come in time (DE_CAN_COMMAND_TIMEOUT_ERROR); the FPUs concerned.
    Timeout(Vec<usize>),
    /// An upload still failed after every resend and retry (DE_MAX_RETRIES_EXCEEDED).
    MaxRetries(Vec<usize>),
    /// An FPU's CAN buffer overflowed (DE_FIRMWARE_CAN_BUFFER_OVERFLOW).
    CanOverflow(Vec<usize>),
    /// FPUs reported a new collision (DE_NEW_COLLISION).
    Collision(Vec<usize>),
    /// FPUs breached their alpha limit (DE_NEW_LIMIT_BREACH).
    LimitBreach(Vec<usize>),
    /// Step frequency too high for the microstepping level (DE_STEP_TIMING_ERROR).
    StepTiming(Vec<usize>),
    /// FPUs ended aborted (DE_MOVEMENT_ABORTED).
    Aborted(Vec<usize>),
    /// The firmware found its alpha arm on the limit switch at datum
    /// (DE_HW_ALPHA_ARM_ON_LIMIT_SWITCH).
    AlphaOnLimitSwitch(Vec<usize>),
    /// The datum search ran out of time or steps (DE_DATUM_COMMAND_HW_TIMEOUT).
    DatumTimeout(Vec<usize>),
    /// An FPU moves or searches its datum, so the operation must wait (DE_STILL_BUSY).
    StillBusy {
        /// FPU.
        fpu: usize,
    },
    /// An FPU is in OBSTACLE_ERROR (DE_UNRESOLVED_COLLISION).
    UnresolvedCollision {
        /// FPU.
        fpu: usize,
    },
    /// An FPU is ABORTED (DE_IN_ABORTED_STATE).
    InAbortedState {
        /// FPU.
        fpu: usize,
    },
    /// An FPU is not referenced on both arms (DE_FPUS_NOT_CALIBRATED).
    NotCalibrated {
        /// FPU.
        fpu: usize,
    },
    /// An addressed FPU has no ready, valid waveform (DE_WAVEFORM_NOT_READY).
    WaveformNotReady {
        /// FPU.
        fpu: usize,
    },
    /// Nothing the operation could act on (DE_NO_MOVABLE_FPUS).
    NoMovableFpus,
    /// Every addressed FPU is locked, or a locked one was addressed (DE_FPUS_LOCKED).
    Locked {
        /// FPU.
        fpu: usize,
    },
    /// The alpha arm sits on its switch and datum was asked for alpha
    /// (DE_ALPHA_ARM_ON_LIMIT_SWITCH).
    AlphaArmOnLimitSwitch {
        /// FPU.
        fpu: usize,
    },
    /// An FPU is in a state that forbids the operation (DE_INVALID_FPU_STATE).
    InvalidState {
        /// FPU.
        fpu: usize,
        /// Its state.
        state: FpuState,
    },
    /// The operation could drive an arm the wrong way or past its range (DE_PROTECTION_ERROR).
    Protection {
        /// FPU.
        fpu: usize,
        /// What the protection saw.
        reason: String,
    },
    /// An FPU id outside the grid (DE_INVALID_FPU_ID).
    InvalidFpuId(usize),
    /// A parameter out of range (DE_INVALID_PAR_VALUE).
    InvalidParameter(String),
    /// A serial number already used by another FPU (DE_DUPLICATE_SERIAL_NUMBER).
    DuplicateSerial {
        /// The FPU that has it.
        fpu: usize,
        /// The serial number.
        serial: String,
    },
    /// A waveform breaks a motor rule (DE_INVALID_WAVEFORM_*); nothing was sent.
    InvalidWaveform {
        /// FPU.
        fpu: usize,
        /// The rule.
        violation: Violation,
    },
    /// A waveform longer than the firmware's table (DE_INVALID_WAVEFORM_TOO_MANY_SECTIONS).
    TooManySections {
        /// FPU.
        fpu: usize,
        /// Its segments.
        segments: usize,
    },
    /// Waveforms of different lengths (DE_INVALID_WAVEFORM_RAGGED).
    RaggedWaveforms,
    /// An FPU rejected a segment (DE_INVALID_WAVEFORM_REJECTED).
    WaveformRejected {
        /// FPU.
        fpu: usize,
        /// Its waveform status.
        status: WaveformError,
    },
    /// An FPU refused a command with this error nibble.
    Rejected {
        /// FPU.
        fpu: usize,
        /// The FPU's error code.
        error: ErrorCode,
    },
}

impl DriverError {
    /// The MOONS driver's result code for this class (spec §7.5).
    pub fn code(&self) -> u16 {
        use DriverError::*;
        match self {
            InsufficientGateways { .. } => 201,
            NoConnection { .. } => 403,
            Timeout(_) => 402,
            MaxRetries(_) => 401,
            CanOverflow(_) => 404,
            Collision(_) => 601,
            LimitBreach(_) => 602,
            StepTiming(_) => 603,
            Aborted(_) => 604,
            AlphaOnLimitSwitch(_) => 605,
            DatumTimeout(_) => 606,
            StillBusy { .. } => 103,
            UnresolvedCollision { .. } => 104,
            WaveformNotReady { .. } => 108,
            NotCalibrated { .. } => 109,
            NoMovableFpus => 110,
            InvalidState { .. } | Rejected { .. } => 111,
            Protection { .. } => 112,
            Locked { .. } => 114,
            InAbortedState { .. } => 115,
            AlphaArmOnLimitSwitch { .. } => 116,
            InvalidFpuId(_) => 301,
            InvalidParameter(_) => 302,
            DuplicateSerial { .. } => 303,
            InvalidWaveform { .. } => 500,
            TooManySections { .. } => 501,
            RaggedWaveforms => 502,
            WaveformRejected { .. } => 506,
        }
    }

    /// The FPUs the error names.
    pub fn fpus(&self) -> Vec<usize> {
        use DriverError::*;
        match self {
            Timeout(v)
            | MaxRetries(v)
            | CanOverflow(v)
            | Collision(v)
            | LimitBreach(v)
            | StepTiming(v)
            | Aborted(v)
            | AlphaOnLimitSwitch(v)
            | DatumTimeout(v) => v.clone(),
            StillBusy { fpu }
            | UnresolvedCollision { fpu }
            | InAbortedState { fpu }
            | NotCalibrated { fpu }
            | WaveformNotReady { fpu }
            | Locked { fpu }
            | AlphaArmOnLimitSwitch { fpu }
            | InvalidState { fpu, .. }
            | Protection { fpu, .. }
            | DuplicateSerial { fpu, .. }
            | InvalidWaveform { fpu, .. }
            | TooManySections { fpu, .. }
            | WaveformRejected { fpu, .. }
            | Rejected { fpu, .. } => vec![*fpu],
            InvalidFpuId(f) => vec![*f],
            InsufficientGateways { .. }
            | NoConnection { .. }
            | NoMovableFpus
            | InvalidParameter(_)
            | RaggedWaveforms => Vec::new(),
        }
    }
}

fn list(v: &[usize]) -> String {
    const SHOWN: usize = 8;
    let head: Vec<String> = v.iter().take(SHOWN).map(|f| f.to_string()).collect();
    if v.len() > SHOWN {
        format!("{} FPUs ({}, …)", v.len(), head.join(", "))
    } else {
        format!("FPU {}", head.join(", "))
    }
}

impl std::fmt::Display for DriverError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        use DriverError::*;
        match self {
            InsufficientGateways { need, given } => {
                write!(f, "the grid needs {need} gateways, {given} addresses given")
            }
            NoConnection { gateway, reason } => {
                write!(f, "gateway {gateway}: no connection ({reason})")
            }
            Timeout(v) => write!(f, "no reply in time from {}", list(v)),
            MaxRetries(v) => write!(f, "upload failed after every resend and retry: {}", list(v)),
            CanOverflow(v) => write!(f, "CAN buffer overflow on {}", list(v)),
            Collision(v) => write!(f, "collision on {}", list(v)),
            LimitBreach(v) => write!(f, "alpha limit breach on {}", list(v)),
            StepTiming(v) => write!(f, "step timing error on {}", list(v)),
            Aborted(v) => write!(f, "movement aborted on {}", list(v)),
            AlphaOnLimitSwitch(v) => {
                write!(f, "alpha arm on its limit switch at datum: {}", list(v))
            }
            DatumTimeout(v) => write!(f, "datum search timed out in the firmware: {}", list(v)),
            StillBusy { fpu } => write!(f, "FPU {fpu} is still moving"),
            UnresolvedCollision { fpu } => write!(f, "FPU {fpu} has an unresolved collision"),
            InAbortedState { fpu } => write!(f, "FPU {fpu} is aborted (enable move first)"),
            NotCalibrated { fpu } => write!(f, "FPU {fpu} is not datumed on both arms"),
            WaveformNotReady { fpu } => write!(f, "FPU {fpu} has no ready waveform"),
            NoMovableFpus => write!(f, "no FPU could act on the command"),
            Locked { fpu } => write!(f, "FPU {fpu} is locked"),
            AlphaArmOnLimitSwitch { fpu } => write!(f, "FPU {fpu}: alpha arm on its limit switch"),
            InvalidState { fpu, state } => write!(f, "FPU {fpu} is {state:?}"),
            Protection { fpu, reason } => write!(f, "FPU {fpu}: protection: {reason}"),
            InvalidFpuId(id) => write!(f, "FPU id {id} is not in the grid"),
            InvalidParameter(what) => write!(f, "invalid parameter: {what}"),
            DuplicateSerial { fpu, serial } => {
                write!(f, "serial number {serial} is already FPU {fpu}'s")
            }
            InvalidWaveform { fpu, violation } => {
                write!(
                    f,
                    "FPU {fpu}: waveform breaks motor rule {:?} in segment {} ({} arm); nothing was sent",
                    violation.rule,
                    violation.segment,
                    if violation.arm == 0 { "alpha" } else { "beta" }
                )
            }
            TooManySections { fpu, segments } => {
                write!(f, "FPU {fpu}: {segments} segments, the firmware holds 256")
            }
            RaggedWaveforms => write!(f, "waveforms of a move must be equally long"),
            WaveformRejected { fpu, status } => {
                write!(f, "FPU {fpu} rejected its waveform: {status:?}")
            }
            Rejected { fpu, error } => write!(f, "FPU {fpu} rejected the command: {error:?}"),
        }
    }
}

impl std::error::Error for DriverError {}

#[cfg(test)]
mod tests {
    use super::DriverError;
    use planner::model::rules::{Rule, Violation};

    #[test]
    fn a_waveform_refusal_names_rule_segment_and_arm_in_words() {
        let e = DriverError::InvalidWaveform {
            fpu: 2,
            violation: Violation {
                segment: 5,
                arm: 0,
                rule: Rule::Change,
            },
        };
        assert_eq!(
            e.to_string(),
            "FPU 2: waveform breaks motor rule Change in segment 5 (alpha arm); nothing was sent"
        );
    }
}
