//! Spec §5.2: every command in every state an FPU can report, one test per command (a
//! row of the table), each checking the reply's error code and the state after it.

mod common;

use common::{MS, Rig, VirtualBoard, board_near_datum, outcome, segment};
use fpu_firmware::FirmwareConfig;
use fpu_firmware::wire::{
    Code, DatumFlags, Direction, ErrorCode, FpuState, Reply, ReplyBody, Request, RequestFrame,
};

use ErrorCode as E;
use FpuState::*;

/// Puts a fresh FPU into `state` through the commands an operator would send.
fn rig_in(state: FpuState) -> Rig {
    let mut rig = Rig::new();
    let move_out = [(62, 62), (100, 100), (100, 100), (62, 62)];
    match state {
        Uninitialized => {}
        Locked => {
            rig.command(Request::LockUnit);
        }
        DatumSearch => {
            // Far from the switches with no time-out: the search keeps running.
            rig = Rig::with(VirtualBoard::at([5000, 5000]), FirmwareConfig::default());
            rig.command(Request::FindDatum(DatumFlags {
                no_timeout: true,
                ..DatumFlags::default()
            }));
            rig.advance(10 * MS);
        }
        AtDatum => at_datum(&mut rig),
        Loading => {
            at_datum(&mut rig);
            rig.send(segment(true, false, true, 62, 62));
        }
        ReadyForward => {
            at_datum(&mut rig);
            rig.upload(&move_out);
        }
        ReadyReverse | Resting | Moving | Aborted | ObstacleError => {
            at_datum(&mut rig);
            rig.upload(&move_out);
            rig.command(Request::ExecuteMotion);
            rig.advance(130 * MS);
            match state {
                Moving => {}
                Aborted => {
                    rig.command(Request::AbortMotion);
                }
                ObstacleError => {
                    rig.board.collision = true;
                    rig.advance(MS);
                    rig.board.collision = false;
                }
                _ => {
                    rig.run_until_idle(2000 * MS);
                    if state == ReadyReverse {
                        rig.command(Request::ReverseMotion);
                    }
                }
            }
        }
        Unknown => unreachable!("no FPU reports UNKNOWN"),
    }
    assert_eq!(rig.state(), state, "could not set up {state:?}");
    rig
}

fn at_datum(rig: &mut Rig) {
    rig.board = board_near_datum();
    rig.datum();
}

/// The default, valid parameters for each command.
fn request(code: Code) -> Request {
    use Request as R;
    match code {
        Code::ConfigMotion => segment(true, false, true, 62, 62),
        Code::ExecuteMotion => R::ExecuteMotion,
        Code::AbortMotion => R::AbortMotion,
        Code::LockUnit => R::LockUnit,
        Code::UnlockUnit => R::UnlockUnit,
        Code::ReadRegister => R::ReadRegister { address: 0x60 },
        Code::PingFpu => R::PingFpu,
        Code::ResetFpu => R::ResetFpu,
        Code::FindDatum => R::FindDatum(DatumFlags::default()),
        Code::ResetStepCounter => R::ResetStepCounter { alpha: 0, beta: 0 },
        Code::RepeatMotion => R::RepeatMotion,
        Code::ReverseMotion => R::ReverseMotion,
        Code::EnableBetaCollisionProtection => R::EnableBetaCollisionProtection,
        Code::FreeBetaCollision => R::FreeBetaCollision(Direction::AntiClockwise),
        Code::SetUstepLevel => R::SetUstepLevel(2),
        Code::GetFirmwareVersion => R::GetFirmwareVersion,
        Code::CheckIntegrity => R::CheckIntegrity,
        Code::FreeAlphaLimitBreach => R::FreeAlphaLimitBreach(Direction::AntiClockwise),
        Code::EnableAlphaLimitProtection => R::EnableAlphaLimitProtection,
        Code::SetTicksPerSegment => R::SetTicksPerSegment(1_250_000),
        Code::SetStepsPerSegment => R::SetStepsPerSegment { min: 62, max: 251 },
        Code::EnableMove => R::EnableMove,
        Code::ReadSerialNumber => R::ReadSerialNumber,
        Code::WriteSerialNumber => R::WriteSerialNumber(*b"S00042"),
    }
}

/// Columns of every row, in this order.
const STATES: [FpuState; 11] = [
    Uninitialized,
    Locked,
    DatumSearch,
    AtDatum,
    Loading,
    ReadyForward,
    ReadyReverse,
    Moving,
    Resting,
    Aborted,
    ObstacleError,
];

/// Checks one row: for each state, the error code of the reply and the state after it
/// (`None` for replies without an error field, where only the state is checked).
fn check_row(code: Code, row: [(Option<ErrorCode>, FpuState); 11]) {
    for (from, (error, to)) in STATES.into_iter().zip(row) {
        let mut rig = rig_in(from);
        let (reply, _) = rig.command(request(code));
        assert_eq!(reply.code, code.get(), "{code:?} in {from:?}: {reply:?}");
        if let Some(expected) = error {
            let (e, reported) = outcome(&reply);
            assert_eq!(e, expected, "{code:?} in {from:?}: error");
            assert_eq!(reported, to, "{code:?} in {from:?}: reported state");
        }
        assert_eq!(rig.state(), to, "{code:?} in {from:?}: new state");
    }
}

const fn r(e: ErrorCode, s: FpuState) -> (Option<ErrorCode>, FpuState) {
    (Some(e), s)
}

/// Same error in every state, state unchanged.
fn uniform(e: Option<ErrorCode>) -> [(Option<ErrorCode>, FpuState); 11] {
    STATES.map(|s| (e, s))
}

#[test]
fn config_motion() {
    check_row(
        Code::ConfigMotion,
        [
            r(E::InvalidCommand, Uninitialized),
            r(E::Ignored, Locked),
            r(E::InvalidCommand, DatumSearch),
            r(E::Ok, Loading),
            r(E::Ok, Loading),
            r(E::Ok, Loading),
            r(E::Ok, Loading),
            r(E::InvalidCommand, Moving),
            r(E::Ok, Loading),
            r(E::InvalidCommand, Aborted),
            r(E::InvalidCommand, ObstacleError),
        ],
    );
}

#[test]
fn execute_motion() {
    check_row(
        Code::ExecuteMotion,
        [
            r(E::WaveformNotReady, Uninitialized),
            r(E::Ignored, Locked),
            r(E::InvalidCommand, DatumSearch),
            r(E::WaveformNotReady, AtDatum),
            r(E::WaveformNotReady, Loading),
            r(E::Ok, Moving),
            r(E::Ok, Moving),
            r(E::InvalidCommand, Moving),
            r(E::WaveformNotReady, Resting),
            r(E::InvalidCommand, Aborted),
            // The collision is still flagged: error 1, OBSTACLE_ERROR.
            r(E::Collision, ObstacleError),
        ],
    );
}

#[test]
fn abort_motion() {
    check_row(
        Code::AbortMotion,
        [
            r(E::Ignored, Uninitialized),
            r(E::Ignored, Locked),
            r(E::Ok, Aborted),
            r(E::Ignored, AtDatum),
            r(E::Ok, Resting),
            r(E::Ok, Resting),
            r(E::Ok, Resting),
            r(E::Ok, Aborted),
            r(E::Ok, Resting),
            r(E::Ignored, Aborted),
            r(E::Ignored, ObstacleError),
        ],
    );
}

#[test]
fn lock_unit() {
    check_row(
        Code::LockUnit,
        [
            r(E::Ok, Locked),
            r(E::Ignored, Locked),
            r(E::InvalidCommand, DatumSearch),
            r(E::Ok, Locked),
            r(E::Ok, Locked),
            r(E::Ok, Locked),
            r(E::Ok, Locked),
            r(E::InvalidCommand, Moving),
            r(E::Ok, Locked),
            r(E::Ok, Locked),
            r(E::Ok, Locked),
        ],
    );
}

#[test]
fn unlock_unit() {
    let mut row = uniform(Some(E::Ignored));
    // Locked from UNINITIALIZED: not referenced, so back to UNINITIALIZED.
    row[1] = r(E::Ok, Uninitialized);
    check_row(Code::UnlockUnit, row);
}

#[test]
fn unlock_restores_the_equivalent_state() {
    for (from, expected) in [
        (AtDatum, AtDatum),
        (ReadyForward, ReadyForward),
        (ReadyReverse, ReadyReverse),
        (Resting, Resting),
        (ObstacleError, ObstacleError),
        // Locking an aborted FPU clears its reference.
        (Aborted, Uninitialized),
    ] {
        let mut rig = rig_in(from);
        rig.command(Request::LockUnit);
        let (reply, _) = rig.command(Request::UnlockUnit);
        assert_eq!(outcome(&reply), (E::Ok, expected), "locked from {from:?}");
    }
}

#[test]
fn read_register() {
    check_row(Code::ReadRegister, uniform(Some(E::Ok)));
}

#[test]
fn ping_fpu() {
    check_row(Code::PingFpu, uniform(Some(E::Ok)));
}

#[test]
fn reset_fpu() {
    check_row(Code::ResetFpu, STATES.map(|_| r(E::Ok, Uninitialized)));
}

#[test]
fn find_datum() {
    check_row(
        Code::FindDatum,
        [
            r(E::Ok, DatumSearch),
            r(E::Ignored, Locked),
            r(E::InvalidCommand, DatumSearch),
            r(E::Ok, DatumSearch),
            r(E::InvalidCommand, Loading),
            r(E::Ok, DatumSearch),
            r(E::Ok, DatumSearch),
            r(E::InvalidCommand, Moving),
            r(E::Ok, DatumSearch),
            r(E::InvalidCommand, Aborted),
            r(E::InvalidCommand, ObstacleError),
        ],
    );
}

#[test]
fn reset_step_counter() {
    let mut row = uniform(Some(E::Ok));
    row[1] = r(E::Ignored, Locked);
    row[2] = r(E::InvalidCommand, DatumSearch);
    row[3] = r(E::Ok, Resting);
    row[7] = r(E::InvalidCommand, Moving);
    check_row(Code::ResetStepCounter, row);
}

#[test]
fn repeat_motion() {
    let mut row = uniform(Some(E::InvalidCommand));
    row[1] = r(E::Ignored, Locked);
    row[5] = r(E::Ignored, ReadyForward);
    row[6] = r(E::Ok, ReadyForward);
    row[8] = r(E::Ok, ReadyForward);
    check_row(Code::RepeatMotion, row);
}

#[test]
fn reverse_motion() {
    let mut row = uniform(Some(E::InvalidCommand));
    row[1] = r(E::Ignored, Locked);
    row[5] = r(E::Ok, ReadyReverse);
    row[6] = r(E::Ignored, ReadyReverse);
    row[8] = r(E::Ok, ReadyReverse);
    check_row(Code::ReverseMotion, row);
}

#[test]
fn enable_beta_collision_protection() {
    let mut row = uniform(Some(E::Ok));
    row[10] = r(E::Ok, Resting);
    check_row(Code::EnableBetaCollisionProtection, row);
}

#[test]
fn free_beta_collision() {
    let mut row = uniform(Some(E::InvalidCommand));
    row[1] = r(E::Ignored, Locked);
    row[10] = r(E::Ok, ObstacleError);
    check_row(Code::FreeBetaCollision, row);
}

#[test]
fn set_ustep_level() {
    let mut row = uniform(Some(E::Ignored));
    row[0] = r(E::Ok, Uninitialized);
    check_row(Code::SetUstepLevel, row);
}

#[test]
fn get_firmware_version() {
    check_row(Code::GetFirmwareVersion, uniform(None));
}

#[test]
fn check_integrity() {
    let mut row = uniform(Some(E::Ok));
    for i in [2, 5, 6, 7] {
        row[i].0 = Some(E::InvalidCommand);
    }
    check_row(Code::CheckIntegrity, row);
}

#[test]
fn free_alpha_limit_breach() {
    let mut row = uniform(Some(E::InvalidCommand));
    row[1] = r(E::Ignored, Locked);
    row[10] = r(E::Ok, ObstacleError);
    check_row(Code::FreeAlphaLimitBreach, row);
}

#[test]
fn enable_alpha_limit_protection() {
    // The OBSTACLE_ERROR column comes from a collision, which this does not clear.
    check_row(Code::EnableAlphaLimitProtection, uniform(Some(E::Ok)));
}

#[test]
fn set_ticks_per_segment() {
    let mut row = uniform(Some(E::Ignored));
    row[0] = r(E::Ok, Uninitialized);
    check_row(Code::SetTicksPerSegment, row);
}

#[test]
fn set_steps_per_segment() {
    let mut row = uniform(Some(E::Ignored));
    row[0] = r(E::Ok, Uninitialized);
    check_row(Code::SetStepsPerSegment, row);
}

#[test]
fn enable_move() {
    check_row(
        Code::EnableMove,
        [
            r(E::Ok, Resting),
            r(E::Ignored, Locked),
            r(E::InvalidCommand, DatumSearch),
            r(E::Ignored, AtDatum),
            r(E::Ignored, Loading),
            r(E::Ok, Resting),
            r(E::Ok, Resting),
            r(E::InvalidCommand, Moving),
            r(E::Ok, Resting),
            r(E::Ok, Resting),
            r(E::Ignored, ObstacleError),
        ],
    );
}

#[test]
fn read_serial_number() {
    check_row(Code::ReadSerialNumber, uniform(None));
    let mut rig = Rig::new();
    let (reply, _) = rig.command(Request::ReadSerialNumber);
    assert_eq!(reply.body, ReplyBody::SerialNumber(*b"S00000"));
}

#[test]
fn write_serial_number() {
    check_row(Code::WriteSerialNumber, uniform(Some(E::Ok)));
    let mut rig = Rig::new();
    rig.command(Request::WriteSerialNumber(*b"AB\0\0\0\0"));
    assert_eq!(
        rig.board.serial, *b"AB\0\0\0\0",
        "stored in non-volatile memory"
    );
    let (reply, _) = rig.command(Request::ReadSerialNumber);
    assert_eq!(reply.body, ReplyBody::SerialNumber(*b"AB\0\0\0\0"));
}

#[test]
fn unknown_codes_are_answered_with_error_3() {
    for code in [0u8, 25, 26, 29, 30, 31] {
        for from in STATES {
            let mut rig = rig_in(from);
            let frame = common::request_frame(9, Request::PingFpu);
            let mut payload = frame.payload().to_vec();
            payload[1] = code;
            let raw = fpu_firmware::wire::CanFrame::from_parts(frame.raw_id(), &payload).unwrap();
            let replies: Vec<Reply> = rig.deliver(&raw);
            let reply = replies.iter().find(|r| r.code == code).expect("a reply");
            assert_eq!(
                outcome(reply),
                (E::InvalidCommand, from),
                "code {code} in {from:?}"
            );
            assert_eq!(rig.state(), from);
        }
    }
    // And the request parser reports them as unknown.
    assert_eq!(
        RequestFrame::parse(&[1, 0]),
        Err(fpu_firmware::wire::WireError::UnknownCode { code: 0 })
    );
}
