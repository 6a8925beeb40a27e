//! The FPS state machine (seed Table 2).

use controller::driver::FpuMirror;
use controller::fps::{self, FpsStatus, FpuKnowledge, Operation};
use focal_plane::kinematics::{alpha_steps, beta_steps};
use fpu_firmware::wire::{FpuState, StatusWord};

fn fpu(state: FpuState, alpha: f64, beta: f64, referenced: bool, waveform: bool) -> FpuMirror {
    let mut status = StatusWord::default();
    status.set_referenced(referenced);
    status.set_waveform_valid(waveform);
    FpuMirror {
        state,
        status,
        steps: [alpha_steps(alpha), beta_steps(beta)],
        ..FpuMirror::default()
    }
}

#[test]
fn flags_follow_the_fpus() {
    let ok = FpuKnowledge::default();
    // Parked after power-on: known (no mismatch), safe, not initialised, all alike.
    let parked = vec![fpu(FpuState::Uninitialized, -180.0, 0.0, false, false); 3];
    let s = fps::status(&parked, &[ok; 3]);
    assert_eq!(
        s,
        FpsStatus {
            initialised: false,
            known: true,
            safe: true,
            can_calibrate: true,
            can_reverse: false
        }
    );
    assert!(fps::admit(Operation::Datum, s).is_ok());
    assert_eq!(
        fps::admit(Operation::Move, s).unwrap_err().needs,
        "INITIALISED"
    );

    // On targets after a move: initialised, unsafe (beta out), can reverse.
    let moved = vec![
        fpu(FpuState::Resting, 10.0, 90.0, true, true),
        fpu(FpuState::Resting, -40.0, 130.0, true, true),
        fpu(FpuState::Resting, 0.0, 15.0, true, true),
    ];
    let s = fps::status(&moved, &[ok; 3]);
    assert!(s.initialised && s.known && !s.safe && !s.can_calibrate && s.can_reverse);
    assert_eq!(fps::admit(Operation::Datum, s).unwrap_err().needs, "SAFE");
    assert!(fps::admit(Operation::Reverse, s).is_ok());
    assert_eq!(
        fps::admit(Operation::Calibrate, s).unwrap_err().needs,
        "CAN CALIBRATE"
    );

    // A power failure on one FPU (database mismatch): UNKNOWN stops everything but
    // measuring; a locked FPU is a fixed obstacle and does not count.
    let mut k = [ok; 3];
    k[1].unknown = true;
    let s = fps::status(&moved, &k);
    assert!(!s.known && !s.safe && !s.can_reverse);
    for op in [
        Operation::Datum,
        Operation::Move,
        Operation::Reverse,
        Operation::Calibrate,
        Operation::Recover,
    ] {
        assert_eq!(fps::admit(op, s).unwrap_err().needs, "KNOWN", "{op:?}");
    }
    assert!(fps::admit(Operation::Measure, s).is_ok());
    let mut k = [ok; 3];
    k[1] = FpuKnowledge {
        fixed: true,
        unknown: true,
        ..FpuKnowledge::default()
    };
    let mut parked = parked.clone();
    parked[1] = fpu(FpuState::Locked, 20.0, 140.0, false, false);
    let s = fps::status(&parked, &k);
    assert!(s.known && s.safe && s.can_calibrate, "{s:?}");
    // One held still beside a silent FPU with no known place is out of the flags too:
    // unfolded and not referenced, it keeps neither SAFE nor INITIALISED from the rest.
    let mut k = [ok; 3];
    k[1].held = true;
    let mut parked_out = parked.clone();
    parked_out[1] = fpu(FpuState::Resting, 20.0, 140.0, false, false);
    let s = fps::status(&parked_out, &k);
    assert!(s.known && s.safe && s.can_calibrate, "{s:?}");
    k[1].held = false;
    assert!(!fps::status(&parked_out, &k).safe);
    // An FPU the driver has never heard from is not known.
    let silent = vec![FpuMirror::default()];
    assert!(!fps::status(&silent, &[ok]).known);
}
