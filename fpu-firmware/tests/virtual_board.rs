//! Host tests on the virtual board: motion, reverse, abort, collision, limit, datum,
//! recovery, and the driver-facing fixes of spec §9 / §11.

mod common;

use common::{MS, Rig, VirtualBoard, board_near_datum, outcome, segment};
use fpu_firmware::wire::{
    CanFrame, DatumFlags, Direction, ErrorCode as E, FpuState::*, Identifier, MessageCode, Reply,
    ReplyBody, Request, RequestFrame, WaveformError,
};
use fpu_firmware::{Arm, Firmware, FirmwareConfig};

fn datumed() -> Rig {
    let mut rig = Rig::with(board_near_datum(), FirmwareConfig::default());
    rig.datum();
    rig
}

fn ramp() -> Vec<(i32, i32)> {
    vec![
        (62, -62),
        (150, -120),
        (250, -200),
        (250, -220),
        (150, -120),
        (62, -62),
        (30, -10),
    ]
}

fn messages(replies: &[Reply], code: MessageCode) -> Vec<Reply> {
    replies
        .iter()
        .filter(|r| r.code == code.get())
        .copied()
        .collect()
}

fn count_of(r: &Reply) -> (i32, i32) {
    match r.body {
        ReplyBody::Standard { alpha, beta, .. } => (alpha, beta),
        _ => panic!("no counts in {r:?}"),
    }
}

#[test]
fn waveform_runs_to_its_final_counts_and_reverse_returns_to_start() {
    let mut rig = datumed();
    rig.board.step_log.clear();
    let start = rig.board.position;
    let wf = ramp();
    let net: (i32, i32) = wf.iter().fold((0, 0), |a, s| (a.0 + s.0, a.1 + s.1));
    rig.upload(&wf);
    let (r, _) = rig.command(Request::ExecuteMotion);
    assert_eq!(outcome(&r), (E::Ok, Moving));
    let sent = rig.run_until_idle(2000 * MS);
    let fin = messages(&sent, MessageCode::FinishedMotion);
    assert_eq!(fin.len(), 1);
    assert_eq!(outcome(&fin[0]), (E::Ok, Resting));
    assert_eq!(count_of(&fin[0]), net);
    assert_eq!(
        rig.board.position,
        [start[0] + net.0 as i64, start[1] + net.1 as i64]
    );
    // The move takes exactly the segments' time.
    let last_step = rig.board.step_log.last().unwrap().0;
    let first_step = rig.board.step_log[0].0;
    assert!(last_step - first_step <= 7 * 125 * MS);
    assert!(!fin[0].status.alpha_clockwise() && fin[0].status.beta_clockwise());

    let (r, _) = rig.command(Request::ReverseMotion);
    assert_eq!(outcome(&r), (E::Ok, ReadyReverse));
    rig.command(Request::ExecuteMotion);
    let sent = rig.run_until_idle(2000 * MS);
    let fin = messages(&sent, MessageCode::FinishedMotion);
    assert_eq!(count_of(&fin[0]), (0, 0));
    assert_eq!(rig.board.position, start);
    // Still valid: it can be repeated.
    let (r, _) = rig.command(Request::RepeatMotion);
    assert_eq!(outcome(&r), (E::Ok, ReadyForward));
}

#[test]
fn steps_are_spread_evenly_inside_a_segment() {
    let mut rig = datumed();
    rig.upload(&[(62, 62), (160, 100), (62, 62)]);
    rig.command(Request::ExecuteMotion);
    rig.run_for(125 * MS, MS);
    let p0 = rig.board.position;
    // Half-way through the 160-step segment: 80 alpha steps, 50 beta steps.
    rig.run_for(62 * MS + 5_000, 100);
    assert_eq!(rig.board.position[0] - p0[0], 80);
    assert_eq!(rig.board.position[1] - p0[1], 50);
    // A 30-step segment runs at the 62-steps-per-segment minimum rate and stops early.
    let mut rig = datumed();
    rig.upload(&[(30, 0)]);
    rig.command(Request::ExecuteMotion);
    let p0 = rig.board.position[0];
    rig.run_for(61 * MS, 100);
    assert_eq!(rig.board.position[0] - p0, 30);
}

#[test]
fn next_wakeup_lets_a_scheduler_see_every_step() {
    let mut rig = datumed();
    rig.upload(&[(62, 31), (100, 62)]);
    rig.command(Request::ExecuteMotion);
    let mut polls = 0;
    while let Some(t) = rig.fw.next_wakeup() {
        rig.board.now = t.max(rig.board.now);
        rig.poll();
        polls += 1;
        assert!(polls < 1000);
    }
    assert_eq!(rig.state(), Resting);
    // Each step was emitted on its own poll.
    assert!(
        rig.board
            .step_log
            .iter()
            .skip_while(|s| s.0 == 0)
            .all(|s| s.2.abs() == 1)
    );
}

#[test]
fn abort_mid_move_stops_within_a_segment_and_finishes() {
    let mut rig = datumed();
    rig.upload(&ramp());
    rig.command(Request::ExecuteMotion);
    rig.run_for(300 * MS, MS);
    let before = rig.board.position;
    let (r, rest) = rig.command(Request::AbortMotion);
    assert_eq!(outcome(&r), (E::Ok, Aborted));
    // FINISHED_MOTION follows the ABORT reply (spec §11.3), with no error code.
    let fin = messages(&rest, MessageCode::FinishedMotion);
    assert_eq!(fin.len(), 1);
    assert_eq!(outcome(&fin[0]), (E::Ok, Aborted));
    rig.run_for(500 * MS, MS);
    assert_eq!(rig.board.position, before, "no step after the abort");
    assert!(!r.status.referenced() && !r.status.waveform_valid());
    let (r, _) = rig.command(Request::ExecuteMotion);
    assert_eq!(outcome(&r).0, E::InvalidCommand);
    let (r, _) = rig.command(Request::EnableMove);
    assert_eq!(outcome(&r), (E::Ok, Resting));
}

#[test]
fn collision_mid_move_cuts_power_warns_then_finishes_in_obstacle_error() {
    let mut rig = datumed();
    rig.upload(&ramp());
    rig.command(Request::ExecuteMotion);
    rig.run_for(200 * MS, MS);
    rig.board.collision = true;
    let sent = rig.advance(MS);
    let codes: Vec<u8> = sent.iter().map(|r| r.code).collect();
    assert_eq!(codes, [27, 25], "warning, then FINISHED_MOTION");
    assert_eq!(outcome(&sent[0]), (E::Collision, Moving));
    assert_eq!(outcome(&sent[1]), (E::Collision, ObstacleError));
    assert!(sent[1].status.collision());
    assert!(!rig.board.powered, "motor power cut");
    let warn = CanFrame::from_parts(0x081, &sent[0].emit()).unwrap();
    assert_eq!(
        rig.sent[rig.sent.len() - 2],
        warn,
        "warnings go out at priority 1"
    );
    let frozen = rig.board.position;
    rig.run_for(300 * MS, MS);
    assert_eq!(rig.board.position, frozen);

    // Recovery: free the beta arm (protection off), then re-enable protection.
    let (r, _) = rig.command(Request::FreeBetaCollision(Direction::AntiClockwise));
    assert_eq!(outcome(&r), (E::Ok, ObstacleError));
    assert!(r.status.collision(), "still touching");
    rig.board.collision = false;
    let before = rig.board.position[1];
    let (r, _) = rig.command(Request::FreeBetaCollision(Direction::Clockwise));
    assert_eq!(rig.board.position[1], before - 10);
    assert!(!r.status.collision(), "cleared once the input is gone");
    let (r, _) = rig.command(Request::EnableBetaCollisionProtection);
    assert_eq!(outcome(&r), (E::Ok, Resting));
    assert!(rig.board.powered);
}

#[test]
fn alpha_limit_mid_move_reports_limit_breach() {
    let mut board = board_near_datum();
    board.switch_model[0].limit_from = Some(300);
    let mut rig = Rig::with(board, FirmwareConfig::default());
    rig.datum();
    rig.upload(&[(62, 0), (150, 0), (250, 0), (250, 0), (150, 0), (62, 0)]);
    rig.command(Request::ExecuteMotion);
    let sent = rig.run_until_idle(2000 * MS);
    let codes: Vec<u8> = sent.iter().map(|r| r.code).collect();
    assert_eq!(codes, [28, 25]);
    assert_eq!(outcome(&sent[1]), (E::LimitBreach, ObstacleError));
    assert!(sent[1].status.alpha_limit());
    assert_eq!(
        rig.board.position[0], 300,
        "stopped on entering the limit switch"
    );
    let (r, _) = rig.command(Request::FreeAlphaLimitBreach(Direction::Clockwise));
    assert!(!r.status.alpha_limit());
    let (r, _) = rig.command(Request::EnableAlphaLimitProtection);
    assert_eq!(outcome(&r), (E::Ok, Resting));
}

#[test]
fn a_neighbour_hitting_a_resting_fpu_is_reported_once() {
    let mut rig = datumed();
    rig.board.collision = true;
    let sent = rig.advance(MS);
    assert_eq!(sent.len(), 1);
    assert_eq!(sent[0].code, 27);
    assert_eq!(rig.state(), ObstacleError);
    assert!(rig.advance(MS).is_empty());
}

#[test]
fn datum_reports_the_residual_counts_and_zeroes_the_counters() {
    // The counters are 0 where the arms physically are 40 / 25 steps above their datum
    // edges, as after steps were lost.
    let mut rig = Rig::with(VirtualBoard::at([40, 25]), FirmwareConfig::default());
    let (r, _) = rig.command(Request::FindDatum(DatumFlags::default()));
    assert_eq!(outcome(&r), (E::Ok, DatumSearch));
    let sent = rig.run_until_idle(10_000 * MS);
    assert_eq!(sent.len(), 1);
    let ReplyBody::Datum {
        state,
        error,
        alpha_deviation,
        beta_deviation,
    } = sent[0].body
    else {
        panic!("{sent:?}")
    };
    assert_eq!((state, error), (AtDatum, E::Ok));
    assert_eq!((alpha_deviation, beta_deviation), (-40, -25));
    assert_eq!(rig.fw.counts(), [0, 0]);
    assert_eq!(rig.board.position, [0, 0], "ends on the release edge");
    assert!(sent[0].status.referenced());
    assert!(!sent[0].status.alpha_switch(), "off the switch");
}

#[test]
fn single_arm_datum_codes_are_the_right_way_round() {
    for (flags, code, position) in [
        (
            DatumFlags {
                skip_beta: true,
                ..Default::default()
            },
            E::DatumAlphaOnly,
            [0, 30],
        ),
        (
            DatumFlags {
                skip_alpha: true,
                ..Default::default()
            },
            E::DatumBetaOnly,
            [50, 0],
        ),
    ] {
        let mut rig = Rig::with(VirtualBoard::at([50, 30]), FirmwareConfig::default());
        rig.command(Request::FindDatum(flags));
        let sent = rig.run_until_idle(10_000 * MS);
        assert_eq!(outcome(&sent[0]), (code, Uninitialized), "{flags:?}");
        assert_eq!(rig.board.position, position, "only the searched arm moved");
    }
}

#[test]
fn datum_time_out_and_its_disable_flag() {
    let mut rig = Rig::with(VirtualBoard::at([2000, 0]), FirmwareConfig::default());
    rig.command(Request::FindDatum(DatumFlags {
        skip_beta: true,
        ..Default::default()
    }));
    let sent = rig.run_until_idle(10_000 * MS);
    assert_eq!(outcome(&sent[0]), (E::DatumTimeout, Uninitialized));
    assert_eq!(rig.board.position[0], 1500, "500 steps of travel");

    let mut rig = Rig::with(VirtualBoard::at([2000, 0]), FirmwareConfig::default());
    rig.command(Request::FindDatum(DatumFlags {
        skip_beta: true,
        no_timeout: true,
        ..Default::default()
    }));
    let sent = rig.run_until_idle(10_000 * MS);
    assert_eq!(outcome(&sent[0]), (E::DatumAlphaOnly, Uninitialized));
    assert_eq!(rig.board.position[0], 0);
}

#[test]
fn datum_directions_explicit_and_automatic() {
    // Beta below its datum: a clockwise search moves away and times out, an
    // anti-clockwise one finds the edge.
    let beta_only = |extra: DatumFlags| DatumFlags {
        skip_alpha: true,
        ..extra
    };
    let mut rig = Rig::with(VirtualBoard::at([0, -800]), FirmwareConfig::default());
    rig.command(Request::FindDatum(beta_only(DatumFlags::default())));
    let sent = rig.run_until_idle(10_000 * MS);
    assert_eq!(outcome(&sent[0]).0, E::DatumTimeout);

    let mut rig = Rig::with(VirtualBoard::at([0, -800]), FirmwareConfig::default());
    rig.command(Request::FindDatum(beta_only(DatumFlags {
        beta_anticlockwise: true,
        ..Default::default()
    })));
    let sent = rig.run_until_idle(10_000 * MS);
    assert_eq!(outcome(&sent[0]).0, E::DatumBetaOnly);
    assert_eq!(rig.board.position[1], 0);

    // Automatic: refused until referenced (0xC), then chosen from the counter's sign.
    let mut rig = datumed();
    rig.upload(&[(0, -62), (0, -120), (0, -62)]);
    rig.command(Request::ExecuteMotion);
    rig.run_until_idle(2000 * MS);
    let (r, _) = rig.command(Request::FindDatum(DatumFlags {
        auto: true,
        ..Default::default()
    }));
    assert_eq!(outcome(&r), (E::Ok, DatumSearch));
    let sent = rig.run_until_idle(10_000 * MS);
    assert_eq!(outcome(&sent[0]), (E::Ok, AtDatum));
    assert_eq!(rig.board.position, [0, 0]);

    let mut rig = Rig::with(board_near_datum(), FirmwareConfig::default());
    let (r, _) = rig.command(Request::FindDatum(DatumFlags {
        auto: true,
        ..Default::default()
    }));
    assert_eq!(outcome(&r), (E::AutoDatumUninitialized, Uninitialized));
}

#[test]
fn datum_refused_with_alpha_on_its_switch() {
    let mut rig = Rig::with(VirtualBoard::at([-50, 100]), FirmwareConfig::default());
    let (r, _) = rig.command(Request::FindDatum(DatumFlags::default()));
    assert_eq!(outcome(&r), (E::DatumOnLimitSwitch, Uninitialized));
    assert!(r.status.alpha_switch());
    // A beta-only search is still allowed.
    let (r, _) = rig.command(Request::FindDatum(DatumFlags {
        skip_alpha: true,
        ..Default::default()
    }));
    assert_eq!(outcome(&r), (E::Ok, DatumSearch));
}

#[test]
fn collision_during_datum_finishes_the_datum() {
    let mut rig = Rig::with(VirtualBoard::at([300, 300]), FirmwareConfig::default());
    rig.command(Request::FindDatum(DatumFlags::default()));
    let early = rig.run_for(50 * MS, MS);
    assert!(early.is_empty(), "{early:?}");
    assert_eq!(rig.state(), DatumSearch, "{:?}", rig.board.position);
    rig.board.collision = true;
    let sent = rig.advance(MS);
    let codes: Vec<u8> = sent.iter().map(|r| r.code).collect();
    assert_eq!(codes, [27, 26]);
    assert_eq!(outcome(&sent[1]), (E::Collision, ObstacleError));
}

#[test]
fn abort_during_datum_sends_finished_datum() {
    let mut rig = Rig::with(VirtualBoard::at([300, 300]), FirmwareConfig::default());
    rig.command(Request::FindDatum(DatumFlags::default()));
    rig.run_for(50 * MS, MS);
    let (r, rest) = rig.command(Request::AbortMotion);
    assert_eq!(outcome(&r), (E::Ok, Aborted));
    assert_eq!(rest.len(), 1);
    assert_eq!(rest[0].code, MessageCode::FinishedDatum.get());
    assert_eq!(outcome(&rest[0]), (E::Ok, Aborted));
}

#[test]
fn waveform_sequence_and_size_errors_do_not_crash() {
    // A segment without `first` (waveform error 2).
    let mut rig = datumed();
    let r = rig.send(segment(false, false, true, 62, 62));
    let ReplyBody::ConfigMotion {
        error,
        waveform_error,
        ..
    } = r[0].body
    else {
        panic!()
    };
    assert_eq!(
        (error, waveform_error),
        (E::WaveformRejected, WaveformError::Sequence)
    );
    assert_eq!(rig.state(), AtDatum);

    // 256 segments fit; the 257th is too big (waveform error 1) and drops to RESTING.
    let mut rig = datumed();
    rig.send(segment(true, false, false, 0, 0));
    for _ in 1..256 {
        rig.send(segment(false, false, false, 0, 0));
    }
    assert_eq!(rig.fw.waveform().len(), 256);
    let r = rig.send(segment(false, false, true, 0, 0));
    let ReplyBody::ConfigMotion {
        error,
        waveform_error,
        segments,
        ..
    } = r[0].body
    else {
        panic!()
    };
    assert_eq!(
        (error, waveform_error),
        (E::WaveformRejected, WaveformError::TooBig)
    );
    assert_eq!(segments, 255, "one byte on the wire");
    assert_eq!(rig.state(), Resting);
    let (r, _) = rig.command(Request::ExecuteMotion);
    assert_eq!(outcome(&r).0, E::WaveformNotReady);

    // A step count above the per-segment maximum (waveform error 3).
    let mut rig = datumed();
    let r = rig.send(segment(true, false, true, 400, 0));
    let ReplyBody::ConfigMotion { waveform_error, .. } = r[0].body else {
        panic!()
    };
    assert_eq!(waveform_error, WaveformError::BadValue);

    // Unconfirmed segments are not answered.
    let mut rig = datumed();
    assert!(rig.send(segment(true, false, false, 62, 62)).is_empty());
}

#[test]
fn pause_segments_ignore_their_filler_magnitude() {
    let mut rig = datumed();
    rig.upload(&[(62, 0), (0, 62), (62, 0)]);
    rig.command(Request::ExecuteMotion);
    rig.run_until_idle(2000 * MS);
    assert_eq!(rig.fw.counts(), [124, 62]);
}

#[test]
fn step_timing_error_at_microstep_level_8() {
    let mut rig = Rig::with(board_near_datum(), FirmwareConfig::default());
    let (r, _) = rig.command(Request::SetUstepLevel(8));
    assert_eq!(outcome(&r).0, E::Ok);
    rig.datum();
    rig.upload(&[(62, 0), (125, 0), (200, 0), (100, 0), (62, 0)]);
    rig.command(Request::ExecuteMotion);
    let sent = rig.run_until_idle(2000 * MS);
    let fin = messages(&sent, MessageCode::FinishedMotion);
    assert_eq!(outcome(&fin[0]), (E::StepTiming, Aborted));
    assert_eq!(
        rig.fw.counts()[0],
        62 + 125,
        "stopped before the 200-step segment"
    );
}

#[test]
fn locked_fpu_answers_broadcasts_and_sync_with_error_4() {
    let mut rig = datumed();
    rig.upload(&[(62, 62)]);
    rig.command(Request::LockUnit);
    for request in [
        Request::ExecuteMotion,
        Request::AbortMotion,
        Request::PingFpu,
    ] {
        let payload = RequestFrame { seq: 1, request }.emit();
        let frame = CanFrame::new_protocol(Identifier::BROADCAST, &payload).unwrap();
        let sent = rig.deliver(&frame);
        assert_eq!(sent.len(), 1, "{request:?}");
        let expected = if request == Request::PingFpu {
            E::Ok
        } else {
            E::Ignored
        };
        assert_eq!(outcome(&sent[0]), (expected, Locked));
    }
}

#[test]
fn frames_for_other_fpus_are_ignored() {
    let mut rig = Rig::new();
    let payload = RequestFrame {
        seq: 1,
        request: Request::PingFpu,
    }
    .emit();
    for node in [2u16, 76, 77, 127] {
        let frame = CanFrame::from_parts(0x300 | node, &payload).unwrap();
        assert!(rig.deliver(&frame).is_empty(), "node {node}");
    }
}

#[test]
fn malformed_parameters_get_error_8() {
    let mut rig = Rig::new();
    for payload in [
        vec![5, 15, 3],                // microstep level 3
        vec![5, 7, 0],                 // PING with a parameter byte
        vec![5, 14],                   // FREE_BETA_COLLISION without direction
        vec![5, 20, 0, 0, 0],          // ticks 0
        vec![5, 24, 1, 2, 3, 4, 5, 6], // unprintable serial
    ] {
        let frame = CanFrame::from_parts(0x301, &payload).unwrap();
        let sent = rig.deliver(&frame);
        let expected = if payload[1] == 14 {
            E::InvalidCommand
        } else {
            E::InvalidParameter
        };
        assert_eq!(outcome(&sent[0]).0, expected, "{payload:?}");
    }
    // A lone byte carries no code to answer.
    assert!(
        rig.deliver(&CanFrame::from_parts(0x301, &[5]).unwrap())
            .is_empty()
    );
    assert_eq!(rig.state(), Uninitialized);
}

#[test]
fn can_overflow_warning_has_dlc_8_and_drops_a_half_loaded_waveform() {
    let mut rig = datumed();
    rig.send(segment(true, false, false, 62, 62));
    assert_eq!(rig.state(), Loading);
    for _ in 0..(fpu_firmware::firmware_rx_depth() + 1) {
        rig.fw.receive(&common::request_frame(
            7,
            segment(false, false, false, 62, 62),
        ));
    }
    let sent = rig.poll();
    let warn = sent
        .iter()
        .find(|r| r.code == MessageCode::WarnCanOverflow.get())
        .unwrap();
    assert_eq!(warn.emit().len(), 8);
    assert_eq!(outcome(warn).0, E::CanOverflowSw);
    assert_eq!(rig.state(), Resting);
    rig.fw.note_hardware_overflow();
    let sent = rig.poll();
    assert_eq!(outcome(&sent[0]).0, E::CanOverflowHw);
}

#[test]
fn reset_wipes_ram_but_keeps_the_serial_number() {
    let mut rig = datumed();
    rig.command(Request::WriteSerialNumber(*b"FPU042"));
    rig.upload(&[(62, 62)]);
    let (r, _) = rig.command(Request::ResetFpu);
    assert_eq!(outcome(&r), (E::Ok, Uninitialized));
    assert_eq!(count_of(&r), (0, 0));
    assert!(!r.status.referenced() && !r.status.waveform_valid());
    assert_eq!(rig.fw.serial(), *b"FPU042");
    // A power cycle is a new firmware on the same board.
    let fw = Firmware::boot(rig.fw.can_id(), FirmwareConfig::default(), &mut rig.board);
    assert_eq!(fw.serial(), *b"FPU042");
    assert_eq!(fw.state(), Uninitialized);
}

#[test]
fn registers_report_switches_and_version() {
    let mut rig = Rig::with(VirtualBoard::at([-50, -5]), FirmwareConfig::default());
    let read = |rig: &mut Rig, address| {
        let (r, _) = rig.command(Request::ReadRegister { address });
        match r.body {
            ReplyBody::Register {
                value, address: a, ..
            } => {
                assert_eq!(a, address);
                value
            }
            _ => panic!(),
        }
    };
    // Beta at −5 sits inside the hysteresis gap with its latch off.
    assert_eq!(read(&mut rig, 0x60), 0b01);
    let v = FirmwareConfig::VERSION;
    assert_eq!(read(&mut rig, 0x61), v.major);
    assert_eq!(read(&mut rig, 0x62), v.minor);
    assert_eq!(read(&mut rig, 0x64), v.date.year);
    assert_eq!(read(&mut rig, 0x1000), 0xFF);
}

#[test]
fn integrity_is_the_crc32_of_the_image() {
    let mut rig = Rig::new();
    rig.board.image = b"123456789".to_vec();
    let (r, _) = rig.command(Request::CheckIntegrity);
    assert_eq!(
        r.body,
        ReplyBody::Integrity {
            state: Uninitialized,
            error: E::Ok,
            crc32: 0xCBF4_3926
        }
    );
}

#[test]
fn step_counters_saturate_at_the_overflow_markers() {
    let mut rig = Rig::new();
    rig.command(Request::ResetStepCounter {
        alpha: 8_000_000,
        beta: -8_000_000,
    });
    let (r, _) = rig.command(Request::PingFpu);
    assert_eq!(count_of(&r), (55_535, -32_768));
    assert_eq!(
        rig.fw.counts(),
        [8_000_000, -8_000_000],
        "internal counters keep the value"
    );
}

#[test]
fn firmware_state_fits_in_4_kib() {
    let size = core::mem::size_of::<Firmware>();
    eprintln!("size_of::<Firmware>() = {size} bytes");
    assert!(size <= 4096, "Firmware is {size} bytes");
}

#[test]
fn steps_go_to_the_arm_they_belong_to() {
    let mut rig = datumed();
    rig.board.step_log.clear();
    rig.upload(&[(62, 0)]);
    rig.command(Request::ExecuteMotion);
    rig.run_until_idle(1000 * MS);
    assert!(rig.board.step_log.iter().all(|s| s.1 == Arm::Alpha));
}
