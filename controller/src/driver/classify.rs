//! Reading the outcome of an operation from the mirrors (spec §7.5): the selected FPUs
//! that did not end where they should, grouped by the class of what went wrong.

use fpu_firmware::wire::{ErrorCode, FpuState};

use super::error::DriverError;
use super::mirror::FpuMirror;

/// What went wrong with one FPU, in order of precedence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Class {
    Overflow,
    Collision,
    LimitBreach,
    StepTiming,
    Aborted,
    AlphaOnLimitSwitch,
    DatumTimeout,
    Protection,
    Rejected(u8),
    WrongState,
}

fn class(m: &FpuMirror, want: &[FpuState]) -> Option<Class> {
    use ErrorCode as E;
    if m.state == FpuState::Locked {
        return None; // a fixed obstacle: it answers "ignored" by design
    }
    let by_error = match m.last_error {
        E::CanOverflowHw | E::CanOverflowSw => Some(Class::Overflow),
        E::Collision => Some(Class::Collision),
        E::LimitBreach => Some(Class::LimitBreach),
        E::StepTiming => Some(Class::StepTiming),
        E::DatumTimeout => Some(Class::DatumTimeout),
        E::DatumOnLimitSwitch => Some(Class::AlphaOnLimitSwitch),
        E::AutoDatumUninitialized => Some(Class::Protection),
        _ => None,
    };
    if by_error.is_some() {
        return by_error;
    }
    match m.state {
        FpuState::Aborted => return Some(Class::Aborted),
        FpuState::ObstacleError if m.status.alpha_limit() && !m.status.collision() => {
            return Some(Class::LimitBreach);
        }
        FpuState::ObstacleError => return Some(Class::Collision),
        _ => {}
    }
    match m.last_error {
        // Partial datum results are information, judged by the state.
        E::Ok | E::DatumAlphaOnly | E::DatumBetaOnly => {}
        e => return Some(Class::Rejected(e.get())),
    }
    (!want.contains(&m.state)).then_some(Class::WrongState)
}

/// `Ok` if every selected FPU ended in one of `want` (locked FPUs aside); otherwise the
/// most serious class of failure with every FPU in it.
pub fn outcome(
    fpus: &[FpuMirror],
    selected: &[usize],
    want: &[FpuState],
) -> Result<(), DriverError> {
    let mut worst: Option<(Class, Vec<usize>)> = None;
    for &f in selected {
        let Some(c) = class(&fpus[f], want) else {
            continue;
        };
        match &mut worst {
            Some((w, v)) if *w == c => v.push(f),
            Some((w, _)) if *w < c => {}
            _ => worst = Some((c, vec![f])),
        }
    }
    let Some((c, v)) = worst else {
        return Ok(());
    };
    let first = v[0];
    Err(match c {
        Class::Overflow => DriverError::CanOverflow(v),
        Class::Collision => DriverError::Collision(v),
        Class::LimitBreach => DriverError::LimitBreach(v),
        Class::StepTiming => DriverError::StepTiming(v),
        Class::Aborted => DriverError::Aborted(v),
        Class::AlphaOnLimitSwitch => DriverError::AlphaOnLimitSwitch(v),
        Class::DatumTimeout => DriverError::DatumTimeout(v),
        Class::Protection => DriverError::Protection {
            fpu: first,
            reason: "automatic datum asked of an FPU that is not referenced".into(),
        },
        Class::Rejected(_) => DriverError::Rejected {
            fpu: first,
            error: fpus[first].last_error,
        },
        Class::WrongState => DriverError::InvalidState {
            fpu: first,
            state: fpus[first].state,
        },
    })
}
