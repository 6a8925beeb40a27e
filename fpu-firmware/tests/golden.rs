//! Spec Appendix A: the FPU side of the captured byte traces, reproduced byte for byte
//! from the same requests.
//!
//! The requests are the driver's raw gateway messages (`bus, id_lo, id_hi, payload…`);
//! replies are compared as CAN payloads with their identifiers. Where a trace shows a
//! defect of the old simulator (FINISHED_MOTION after an abort carried error 7, spec §9
//! item 10), the corrected bytes are expected and the difference is spelled out.

mod common;

use common::{MS, Rig, VirtualBoard};
use fpu_firmware::wire::{CanFrame, Request, RequestFrame};
use fpu_firmware::{FirmwareConfig, FirmwareVersion};

fn hex(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .map(|b| u8::from_str_radix(b, 16).unwrap())
        .collect()
}

/// A driver → gateway message as the CAN frame the gateway puts on bus 0.
fn gateway_message(s: &str) -> CanFrame {
    let raw = hex(s);
    assert_eq!(raw[0], 0, "bus 0");
    CanFrame::from_parts(u16::from_le_bytes([raw[1], raw[2]]), &raw[3..]).unwrap()
}

/// The firmware of the traces: version 2.0.0 of 2018-01-01, an image whose CRC32 is the
/// captured 0x879CFF0B, and arms a few steps past their datum edges (alpha 6, beta 1),
/// which is what the captured deviations +6 / +1 mean.
fn trace_rig() -> Rig {
    let config = FirmwareConfig {
        version: FirmwareVersion::REFERENCE_SIMULATOR,
        ..FirmwareConfig::default()
    };
    let mut board = VirtualBoard::at([-6, -1]);
    board.image = b"golden trace image \xe5M\x07E".to_vec();
    Rig::with(board, config)
}

/// Delivers a request and checks every frame the FPU sends (identifier, payload).
fn exchange(rig: &mut Rig, request: &str, expected: &[(u16, &str)]) {
    let frame = gateway_message(request);
    let mut sent: Vec<CanFrame> = Vec::new();
    rig.fw.receive(&frame);
    rig.fw.poll(&mut rig.board);
    while let Some(f) = rig.fw.transmit() {
        sent.push(f);
    }
    check(&sent, expected, request);
}

/// Runs until the firmware is idle and checks what it sent meanwhile.
fn settle(rig: &mut Rig, expected: &[(u16, &str)]) {
    let mut sent = Vec::new();
    for _ in 0..60_000 {
        rig.board.now += MS;
        rig.fw.poll(&mut rig.board);
        while let Some(f) = rig.fw.transmit() {
            sent.push(f);
        }
        if !rig.fw.is_busy() {
            break;
        }
    }
    check(&sent, expected, "(time passing)");
}

fn check(sent: &[CanFrame], expected: &[(u16, &str)], after: &str) {
    let got: Vec<(u16, Vec<u8>)> = sent
        .iter()
        .map(|f| (f.raw_id(), f.payload().to_vec()))
        .collect();
    let want: Vec<(u16, Vec<u8>)> = expected.iter().map(|(id, s)| (*id, hex(s))).collect();
    assert_eq!(got, want, "frames after {after}");
}

#[test]
fn driver_requests_encode_as_captured() {
    use fpu_firmware::wire::{Code, DatumFlags, Identifier, NodeId, Priority};
    let frame = |node: u8, seq: u8, request: Request| {
        let id = Identifier {
            priority: Priority::new(request.code().priority()).unwrap(),
            node: NodeId::new(node).unwrap(),
        };
        let mut raw = vec![0u8];
        raw.extend(id.raw().to_le_bytes());
        raw.extend(RequestFrame { seq, request }.emit());
        raw
    };
    let seg = common::segment;
    assert_eq!(frame(1, 1, Request::PingFpu), hex("00 01 03 01 07"));
    assert_eq!(
        frame(1, 2, Request::GetFirmwareVersion),
        hex("00 01 03 02 10")
    );
    assert_eq!(
        frame(1, 3, Request::ReadSerialNumber),
        hex("00 01 03 03 17")
    );
    assert_eq!(
        frame(1, 5, Request::FindDatum(DatumFlags::default())),
        hex("00 81 01 05 09 00")
    );
    assert_eq!(
        frame(1, 6, seg(true, false, true, 62, 62)),
        hex("00 01 03 06 01 05 3E 00 3E 00")
    );
    assert_eq!(
        frame(1, 6, seg(false, false, false, 100, 100)),
        hex("00 01 03 06 01 00 64 00 64 00")
    );
    assert_eq!(
        frame(1, 7, seg(false, true, true, 30, 20)),
        hex("00 01 03 07 01 06 1E 00 14 00")
    );
    assert_eq!(frame(4, 10, Request::LockUnit), hex("00 04 02 0A 04"));
    assert_eq!(frame(1, 10, Request::CheckIntegrity), hex("00 81 02 0A 11"));
    // Broadcast EXECUTE uses identifier 0 entirely.
    let mut bcast = vec![0u8];
    bcast.extend(Identifier::BROADCAST.raw().to_le_bytes());
    bcast.extend(
        RequestFrame {
            seq: 1,
            request: Request::ExecuteMotion,
        }
        .emit(),
    );
    assert_eq!(bcast, hex("00 00 00 01 02"));
    assert_eq!(Code::ExecuteMotion.priority(), 3);
}

#[test]
fn fpu_replies_match_the_trace() {
    let mut rig = trace_rig();
    exchange(
        &mut rig,
        "00 01 03 01 07",
        &[(0x101, "01 07 00 01 00 00 00 00")],
    );
    exchange(
        &mut rig,
        "00 01 03 02 10",
        &[(0x101, "02 10 00 02 00 00 92 08")],
    );
    exchange(
        &mut rig,
        "00 01 03 03 17",
        &[(0x101, "03 17 53 30 30 30 30 30")],
    );
    exchange(
        &mut rig,
        "00 81 01 05 09 00",
        &[(0x101, "05 09 00 03 00 00 00 00")],
    );
    settle(&mut rig, &[(0x101, "05 1A 10 04 06 00 01 00")]);

    // A six-segment waveform; the trace shows its first, second and last segments, and
    // the final counts 514 / 504 fix the sum of the others.
    exchange(
        &mut rig,
        "00 01 03 06 01 05 3E 00 3E 00",
        &[(0x101, "06 01 10 05 01 00")],
    );
    exchange(&mut rig, "00 01 03 06 01 00 64 00 64 00", &[]);
    exchange(&mut rig, "00 01 03 06 01 00 82 00 82 00", &[]);
    exchange(&mut rig, "00 01 03 06 01 00 82 00 82 00", &[]);
    exchange(&mut rig, "00 01 03 06 01 00 3E 00 3E 00", &[]);
    exchange(
        &mut rig,
        "00 01 03 07 01 06 1E 00 14 00",
        &[(0x101, "07 01 70 06 06 00")],
    );

    // SYNC slot 1 arrives as a broadcast EXECUTE with sequence number 1.
    exchange(
        &mut rig,
        "00 00 00 01 02",
        &[(0x101, "01 02 70 08 00 00 00 00")],
    );
    settle(&mut rig, &[(0x101, "01 19 30 09 02 02 F8 01")]);
    exchange(
        &mut rig,
        "00 01 03 09 0C",
        &[(0x101, "09 0C F0 07 02 02 F8 01")],
    );

    // The reversed waveform brings the arms back to 0 / 0, clockwise. The old simulator
    // never set the last-direction bits 5 / 6 (spec §9 item 5); this firmware does, so
    // byte 2 gains 0x0C against the captured replies.
    exchange(
        &mut rig,
        "00 00 00 01 02",
        &[(0x101, "01 02 F0 08 02 02 F8 01")],
    );
    settle(&mut rig, &[(0x101, "01 19 BC 09 00 00 00 00")]);
    exchange(
        &mut rig,
        "00 81 02 0A 11",
        &[(0x101, "0A 11 BC 09 0B FF 9C 87")],
    );
    exchange(
        &mut rig,
        "00 01 02 0A 04",
        &[(0x101, "0A 04 BE 02 00 00 00 00")],
    );
}

/// The captured CHECK_INTEGRITY and LOCK replies (reversed, valid, not ready, 0 / 0, no
/// clockwise move) reproduced exactly: arm the waveform reversed without running it.
#[test]
fn integrity_and_lock_replies_match_the_trace_exactly() {
    let mut rig = trace_rig();
    rig.command(Request::FindDatum(Default::default()));
    rig.run_until_idle(10_000 * MS);
    rig.upload(&[(62, 62), (62, 62)]);
    exchange(
        &mut rig,
        "00 01 03 09 0C",
        &[(0x101, "09 0C F0 07 00 00 00 00")],
    );
    exchange(
        &mut rig,
        "00 81 02 09 16",
        &[(0x101, "09 16 B0 09 00 00 00 00")],
    );
    exchange(
        &mut rig,
        "00 81 02 0A 11",
        &[(0x101, "0A 11 B0 09 0B FF 9C 87")],
    );
    exchange(
        &mut rig,
        "00 01 02 0A 04",
        &[(0x101, "0A 04 B2 02 00 00 00 00")],
    );
}

#[test]
fn abort_and_refused_auto_datum_match_the_trace() {
    let mut rig = trace_rig();
    rig.command(Request::FindDatum(Default::default()));
    rig.run_until_idle(10_000 * MS);
    // Alpha 62 + 100 + 100 + 100 = 362 steps in four segments, beta paused.
    rig.upload(&[(62, 0), (100, 0), (100, 0), (100, 0), (100, 0), (62, 0)]);
    exchange(
        &mut rig,
        "00 00 00 01 02",
        &[(0x101, "01 02 70 08 00 00 00 00")],
    );
    rig.run_for(500 * MS, MS);
    assert_eq!(rig.fw.counts(), [362, 0]);
    // SYNC slot 0: broadcast ABORT. The trace's FINISHED_MOTION carried error 7 (old
    // simulator defect); a correct FPU reports the abort through its state alone.
    exchange(
        &mut rig,
        "00 00 00 01 03",
        &[
            (0x101, "01 03 00 0A 6A 01 00 00"),
            (0x101, "01 19 00 0A 6A 01 00 00"),
        ],
    );
    // ENABLE_MOVE leaves ABORTED; the automatic datum is then refused (not referenced).
    exchange(
        &mut rig,
        "00 81 02 0A 16",
        &[(0x101, "0A 16 00 09 6A 01 00 00")],
    );
    exchange(
        &mut rig,
        "00 81 01 0A 09 04",
        &[(0x101, "0A 09 00 C1 6A 01 00 00")],
    );
}
