//! The FPS state machine (seed Table 2).

use controller::driver::FpuMirror;
use controller::fps::{self, Flags, FpsStatus, FpuKnowledge, Operation};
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
    let parked_flags = Flags {
        initialised: false,
        known: true,
        safe: true,
        can_calibrate: true,
        can_reverse: false,
    };
    assert_eq!(
        s,
        FpsStatus {
            initialised: false,
            known: true,
            safe: true,
            can_calibrate: true,
            can_reverse: false,
            fpus: 3,
            movable: 3,
            movers: parked_flags,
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
    let m = s.movers;
    assert!(m.known && m.safe && m.can_calibrate, "{s:?}");
    // The grid is not: the locked FPU is unfolded and unknown, and the operator is told.
    assert!(
        !s.known && !s.safe && !s.can_calibrate && s.movable == 2,
        "{s:?}"
    );
    // One held still beside a silent FPU with no known place is out of the flags too:
    // unfolded and not referenced, it keeps neither SAFE nor INITIALISED from the rest.
    let mut k = [ok; 3];
    k[1].held = true;
    let mut parked_out = parked.clone();
    parked_out[1] = fpu(FpuState::Resting, 20.0, 140.0, false, false);
    let s = fps::status(&parked_out, &k);
    let m = s.movers;
    assert!(m.known && m.safe && m.can_calibrate, "{s:?}");
    assert!(s.known && !s.safe && !s.initialised, "{s:?}");
    k[1].held = false;
    assert!(!fps::status(&parked_out, &k).movers.safe);
    // An FPU the driver has never heard from is not known.
    let silent = vec![FpuMirror::default()];
    assert!(!fps::status(&silent, &[ok]).known);
}

/// Knowledge of an FPU silent when the session started, as start-up records it.
fn silent_at_start() -> FpuKnowledge {
    FpuKnowledge {
        fixed: true,
        unknown: true,
        silent_at_start: true,
        may_hold_waveform: true,
        ..FpuKnowledge::default()
    }
}

#[test]
fn a_powered_off_grid_reads_as_nothing_known_and_nothing_movable() {
    // All 20 FPUs silent (the grid has no power): start makes them fixed obstacles.
    let silent = vec![FpuMirror::default(); 20];
    let s = fps::status(&silent, &[silent_at_start(); 20]);
    assert_eq!(s.movable, 0);
    assert_eq!(s.fpus, 20);
    assert!(
        !s.initialised && !s.known && !s.safe && !s.can_calibrate && !s.can_reverse,
        "{s:?}"
    );
    // Admission goes by the movers: none, so an operation finds nothing to move and the
    // driver says so (`a_datum_with_every_fpu_fixed_sends_nothing`); nothing can reverse.
    assert!(!s.movers.can_reverse, "{s:?}");
    assert!(fps::admit(Operation::Reverse, s).is_err());
    assert!(fps::admit(Operation::Measure, s).is_ok());
}

#[test]
fn a_grid_of_the_wrong_size_is_not_known() {
    // 20 FPUs answer, parked and datumed, of a layout of 1062: the 1042 silent count.
    let mut fpus = vec![fpu(FpuState::AtDatum, -180.0, 0.0, true, false); 20];
    fpus.extend(vec![FpuMirror::default(); 1042]);
    let mut k = vec![FpuKnowledge::default(); 20];
    k.extend(vec![silent_at_start(); 1042]);
    let s = fps::status(&fpus, &k);
    assert_eq!((s.fpus, s.movable), (1062, 20));
    assert!(
        !s.known && !s.safe && !s.initialised && !s.can_calibrate,
        "{s:?}"
    );
    // The 20 may still be moved with the silent ones as obstacles.
    let m = s.movers;
    assert!(
        m.known && m.safe && m.initialised && m.can_calibrate,
        "{s:?}"
    );
    assert!(fps::admit(Operation::Datum, s).is_ok());
}

#[test]
fn all_fixed_fpus_leave_nothing_to_move() {
    let parked = vec![fpu(FpuState::Locked, -180.0, 0.0, false, false); 4];
    let fixed = FpuKnowledge {
        fixed: true,
        ..FpuKnowledge::default()
    };
    let s = fps::status(&parked, &[fixed; 4]);
    assert_eq!(s.movable, 0);
    assert!(
        !s.initialised && !s.can_calibrate && !s.can_reverse,
        "{s:?}"
    );
    // Locked but answering and where the database has them: their positions are known.
    assert!(s.known && s.safe, "{s:?}");
    assert!(fps::admit(Operation::Reverse, s).is_err());
}

#[test]
fn the_grid_flags_are_never_safer_than_the_movers_flags() {
    // Every combination of three FPUs drawn from a few kinds: the grid's flags never
    // claim what the movers' do not, unless it is about every FPU (then stricter).
    let kinds: Vec<(FpuMirror, FpuKnowledge)> = vec![
        (
            fpu(FpuState::AtDatum, -180.0, 0.0, true, false),
            FpuKnowledge::default(),
        ),
        (
            fpu(FpuState::Resting, 10.0, 90.0, true, true),
            FpuKnowledge::default(),
        ),
        (FpuMirror::default(), silent_at_start()),
        (
            fpu(FpuState::Locked, 20.0, 140.0, false, false),
            FpuKnowledge {
                fixed: true,
                ..FpuKnowledge::default()
            },
        ),
        (
            fpu(FpuState::Resting, 0.0, 10.0, true, false),
            FpuKnowledge {
                unknown: true,
                ..FpuKnowledge::default()
            },
        ),
    ];
    let n = kinds.len();
    for code in 0..n * n * n {
        let pick = [code % n, code / n % n, code / n / n];
        let fpus: Vec<FpuMirror> = pick.iter().map(|&i| kinds[i].0.clone()).collect();
        let k: Vec<FpuKnowledge> = pick.iter().map(|&i| kinds[i].1).collect();
        let s = fps::status(&fpus, &k);
        let any_unknown = pick.iter().any(|&i| i == 2 || i == 4);
        assert!(!(any_unknown && s.known), "{pick:?} {s:?}");
        assert!(!s.can_reverse || s.movers.can_reverse, "{pick:?} {s:?}");
        assert!(!s.can_calibrate || s.movers.can_calibrate, "{pick:?} {s:?}");
        if s.movable == 0 {
            assert!(!s.can_calibrate && !s.can_reverse, "{pick:?} {s:?}");
        }
    }
}
