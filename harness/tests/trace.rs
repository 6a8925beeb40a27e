//! `fps trace` from the command line: the real driver's trace logs (lines in the format of
//! `../shared/docs/driver-trace-logs.md`), our own captures of a scenario run, filters,
//! conversion to pcapng, and bad input named by file and line.

mod common;

use std::path::{Path, PathBuf};

use common::{fps, refused, succeed};

const TX: &str = " 1797291979.529853 : TX: encode_and_send(): pre-pending dummy delay = 1
 1797291979.529825 : TX: encode_and_send(): sending delay message bytes (len=5)= [ 06 77 07 01 00]
 1797291979.529830 : TX: encode_and_send(): sending command bytes (len=5)= [ 08 00 00 01 03]
 1797291979.529848 : TX: encode_and_send(): sending command bytes (len=4)= [ 0a 00 00 1f]
 1797291979.529860 : starting TX loop
 1797291979.540000 : TX: encode_and_send(): sending command bytes (len=5)= [ 00 01 03 01 07]
 1797291981.400000 : TX: encode_and_send(): sending command bytes (len=10)= [ 00 02 03 06 01 05 3E 00 3E 00]
 1797291981.410000 : TX: encode_and_send(): sending command bytes (len=5)= [ 03 05 03 09 07]
 1797291981.420000 : TX: encode_and_send(): sending command bytes (len=5)= [ 04 4C 03 0A 07]
 1797291981.500000 : TX: encode_and_send(): sending command bytes (len=4)= [ 07 00 00 01]
";

const RX: &str = " 1797291979.530350 : starting RX loop
RX:  1797291979.546581: dispatching response: gateway_id=2, bus_id=0, can_identifier=257, priority=2, fpu_busid=1, sequence_number=1, data[8] =  01 07 00 01 00 00 00 00
RX:  1797291981.457364: dispatching response: gateway_id=0, bus_id=0, can_identifier=258, priority=2, fpu_busid=2, sequence_number=6, data[6] =  06 01 10 05 01 00
 1797291981.457393 : RX : handle_ConfigMotion: fpu #0, segment 0: status=0
RX:  1797291982.000000: dispatching response: gateway_id=1, bus_id=2, can_identifier=261, priority=2, fpu_busid=5, sequence_number=1, data[8] =  01 19 30 09 02 02 F8 01
";

const CONTROL: &str = " 1797291979.439526 : starting driver version 'v2.2.6' for 1051 FPUs
 1797291979.439590 : min_bus_repeat_delay_ms = 0
";

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn driver_logs_decode_into_one_timeline_with_gateways_derived() {
    let dir = tempfile::tempdir().unwrap();
    let files = [
        write(dir.path(), "tx.log", TX),
        write(dir.path(), "rx.log", RX),
        write(dir.path(), "control.log", CONTROL),
    ];
    let out = succeed(fps().arg("trace").args(&files));
    let lines: Vec<&str> = out.lines().collect();
    // Rows: what a line of the timeline must say, in time order.
    let want = [
        "TX gw0 DELY 1 ms",
        "TX gw0 COB0 store SYNC message: id 0x000, ABORT_MOTION seq 1",
        "TX gw0 MSK0 bus mask 0x1f",
        "TX gw2-can0  FPU 760 PING_FPU seq 1 [gateway from the reply]",
        "RX gw2-can0  FPU 760 PING_FPU reply seq 1: state UNINITIALIZED, error OK, counts alpha 0 beta 0",
        "TX gw0-can0    FPU 1 CONFIG_MOTION seq 6: alpha 62 beta 62 steps [first,confirm] [gateway from the reply]",
        // Bus 3, CAN id 5 exists on gateways 0, 1 and 2 of 1051 FPUs, and nothing answered.
        "TX gw?-can3 (gateway 0 or 1 or 2) can id 5 PING_FPU seq 9",
        // Bus 4, CAN id 76: only gateways 0 and 1 have it among 1051 FPUs.
        "TX gw?-can4 (gateway 0 or 1) can id 76 PING_FPU seq 10",
        "RX gw0-can0    FPU 1 CONFIG_MOTION reply seq 6: state LOADING, error OK, 1 segments stored",
        "TX gw0 SYNC trigger slot 1 (execute) [gateway SYNC triggers go to gateway 0]",
        "RX gw1-can2  FPU 536 FINISHED_MOTION message seq 1: state RESTING, error OK, counts alpha 514 beta 504",
    ];
    assert_eq!(lines.len(), want.len(), "{out}");
    for (line, w) in lines.iter().zip(want) {
        assert!(line.contains(w), "`{w}` not in `{line}`");
    }
    // Filters: by FPU, by command (any spelling), by time (relative and Unix).
    for (args, count, word) in [
        (vec!["--fpu", "760"], 2, "FPU 760"),
        (vec!["--command", "config-motion"], 2, "CONFIG_MOTION"),
        (vec!["--command", "FinishedMotion"], 1, "FINISHED_MOTION"),
        (vec!["--from", "1.9"], 3, ""),
        (vec!["--to", "0.02"], 5, ""),
        (
            vec!["--from", "1797291981.45", "--to", "1797291981.5"],
            2,
            "",
        ),
    ] {
        let out = succeed(fps().arg("trace").args(&files).args(&args));
        assert_eq!(out.lines().count(), count, "{args:?}:\n{out}");
        assert!(out.lines().all(|l| l.contains(word)), "{args:?}:\n{out}");
    }
    // With more FPUs stated, bus 4 id 76 could also be on gateway 2.
    let out = succeed(
        fps()
            .arg("trace")
            .args(&files[..2])
            .args(["--fpus", "1140"]),
    );
    assert!(out.contains("gw?-can4 (gateway 0 or 1 or 2)"), "{out}");
}

#[test]
fn driver_logs_convert_to_pcapng_and_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let tx = write(dir.path(), "tx.log", TX);
    let rx = write(dir.path(), "rx.log", RX);
    let cap = dir.path().join("driver.pcapng");
    let said = succeed(
        fps()
            .arg("trace")
            .args([&tx, &rx])
            .arg("--to-pcapng")
            .arg(&cap),
    );
    // It says what it wrote, and does not also print the timeline.
    assert_eq!(
        said.trim(),
        format!("wrote {} (7 CAN frames)", cap.display()),
        "{said}"
    );
    // The capture holds the CAN frames (not DELY / SYNC / COB / MSK) and reads back to
    // the same timeline lines, the gateways now named by the interfaces.
    let back = succeed(fps().arg("trace").arg(&cap));
    let lines: Vec<&str> = back.lines().collect();
    assert_eq!(lines.len(), 7, "{back}");
    assert!(
        lines[0].contains("TX gw2-can0  FPU 760 PING_FPU seq 1"),
        "{back}"
    );
    assert!(
        lines[0].contains("tx.log line 6; gateway from the reply"),
        "{back}"
    );
    assert!(lines[4].contains("gw?-can4"), "{back}");
    assert!(
        lines[6].contains("RX gw1-can2  FPU 536 FINISHED_MOTION"),
        "{back}"
    );
}

#[test]
fn a_scenario_capture_reads_back_through_fps_trace() {
    let dir = tempfile::tempdir().unwrap();
    let scenario =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/collision-mid-move.toml");
    let (cap, log) = (dir.path().join("run.pcapng"), dir.path().join("run.log"));
    succeed(
        fps()
            .arg("scenario")
            .arg(&scenario)
            .arg("--capture")
            .arg(&cap)
            .arg("--candump")
            .arg(&log),
    );
    let from_pcapng = succeed(fps().arg("trace").arg(&cap));
    let from_candump = succeed(fps().arg("trace").arg(&log));
    let n = std::fs::read_to_string(&log).unwrap().lines().count();
    // The datum, the upload, the motion and the recovery of 7 FPUs.
    assert!(n > 400, "{n} frames");
    assert_eq!(from_pcapng.lines().count(), n);
    assert_eq!(from_candump.lines().count(), n);
    // The collision: a FINISHED_MOTION in OBSTACLE_ERROR with the collision error, and the
    // SYNC-triggered EXECUTE broadcast on bus 0 of gateway 0.
    let finished = succeed(
        fps()
            .arg("trace")
            .arg(&cap)
            .args(["--command", "FINISHED_MOTION"]),
    );
    assert!(
        finished
            .lines()
            .any(|l| l.contains("state OBSTACLE_ERROR, error WARN_COLLISION_DETECTED,")),
        "{finished}"
    );
    // The contact halted the move: the FPUs still moving were aborted one by one.
    let aborts = succeed(
        fps()
            .arg("trace")
            .arg(&cap)
            .args(["--command", "ABORT_MOTION"]),
    );
    assert!(aborts.lines().count() >= 2, "{aborts}");
    // A reader that stops after one line (`fps trace … | head -1`) ends it quietly.
    let mut child = fps()
        .arg("trace")
        .arg(&cap)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(child.stdout.take().unwrap()),
        &mut first,
    )
    .unwrap();
    assert!(first.contains("PING_FPU"), "{first}");
    let out = child.wait_with_output().unwrap();
    assert!(
        common::ended_quietly_on_a_closed_pipe(out.status),
        "{:?}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let execute = succeed(
        fps()
            .arg("trace")
            .arg(&log)
            .args(["--command", "execute_motion"]),
    );
    assert!(
        execute
            .lines()
            .any(|l| l.contains("TX gw0-can0 all FPUs EXECUTE_MOTION seq 1")),
        "{execute}"
    );
}

#[test]
fn bad_trace_input_is_named_by_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let mixed = write(
        dir.path(),
        "mixed.log",
        &format!("{TX}(1700000000.000100) gw0-can0 301#0107\n"),
    );
    let bad_len = write(
        dir.path(),
        "len.log",
        " 1797291979.540000 : TX: encode_and_send(): sending command bytes (len=6)= [ 00 01 03 01 07]\n",
    );
    let bad_rx = write(
        dir.path(),
        "rx.log",
        "RX:  1797291979.546581: dispatching response: gateway_id=7, bus_id=0, can_identifier=257, data[8] =  01 07 00 01 00 00 00 00\n",
    );
    let candump = write(
        dir.path(),
        "dump.log",
        "(1700000000.000100) gw0-can0 301#0107\n(1700000000.000200) gw0-can0 301#01070\n",
    );
    let binary = dir.path().join("garbage.bin");
    std::fs::write(&binary, [0xFFu8, 0xFE, 0x00, 0x80]).unwrap();
    // A capture cut short in the middle of a packet.
    let cap = dir.path().join("cut.pcapng");
    let tx = write(dir.path(), "tx.log", TX);
    succeed(fps().arg("trace").arg(&tx).arg("--to-pcapng").arg(&cap));
    let bytes = std::fs::read(&cap).unwrap();
    let cut = dir.path().join("truncated.pcapng");
    std::fs::write(&cut, &bytes[..bytes.len() - 10]).unwrap();
    let cases: [(&Path, &[&str]); 6] = [
        (
            &mixed,
            &["mixed.log:11", "not a line of the driver's trace logs"],
        ),
        (&bad_len, &["len.log:1", "len=6 but 5 bytes"]),
        (&bad_rx, &["rx.log:1", "gateway_id=7", "out of range"]),
        (&candump, &["dump.log:2", "not 0..8 hex bytes"]),
        (
            &binary,
            &["garbage.bin", "neither a pcapng capture nor text"],
        ),
        (&cut, &["truncated.pcapng", "block", "truncated"]),
    ];
    for (file, words) in cases {
        refused(fps().arg("trace").arg(file), 30, words);
    }
    refused(
        fps().arg("trace").arg(&tx).args(["--command", "warp"]),
        30,
        &["warp", "not a command"],
    );
    refused(
        fps().arg("trace").arg(dir.path().join("missing.log")),
        30,
        &["missing.log"],
    );
}
