//! `--capture` / `--candump` of the commands that run or reach a simulator: the files
//! hold every frame of the run, read by our own reader and by `fps trace`.

mod common;

use std::io::{BufRead, BufReader, Read, Write};
use std::path::Path;
use std::process::Stdio;
use std::time::Duration;

use common::{Sim, fps, succeed};
use fps_app::observe::{self, ObserveOptions};
use fps_app::setup::Instrument;
use fps_app::sync::{self, SyncOptions};
use gateway_sim::capture::{CaptureArgs, pcapng};

fn capture_in(dir: &Path) -> CaptureArgs {
    CaptureArgs {
        capture: Some(dir.join("run.pcapng")),
        candump: Some(dir.join("run.log")),
        capture_tcp: false,
    }
}

/// Packets of a capture, and the candump log's lines.
fn read_both(c: &CaptureArgs) -> (Vec<pcapng::ReadPacket>, Vec<String>) {
    let packets = pcapng::read(&std::fs::read(c.capture.as_ref().unwrap()).unwrap()).unwrap();
    let lines = std::fs::read_to_string(c.candump.as_ref().unwrap())
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    (packets, lines)
}

#[test]
fn an_observation_captures_every_frame_of_its_buses() {
    let dir = tempfile::tempdir().unwrap();
    let layout = focal_plane::grid::moons_like().central(19);
    let set = Instrument::of(layout.clone())
        .unwrap()
        .targets(None, 6.0, 3)
        .unwrap();
    let options = ObserveOptions {
        capture: capture_in(dir.path()),
        ..ObserveOptions::default()
    };
    let (obs, _, _) = observe::virtual_runtime()
        .unwrap()
        .block_on(observe::observe(
            std::sync::Arc::new(Instrument::of(layout).unwrap()),
            observe::Arrival::Targets(&set),
            &options,
        ))
        .unwrap();
    let (packets, lines) = read_both(&options.capture);
    assert_eq!(packets.len(), lines.len());
    assert!(packets.len() > 500, "{}", packets.len());
    // Two moves (there and back): two FINISHED_MOTION per FPU at least.
    let finished = packets
        .iter()
        .filter(|p| p.frame.payload().get(1).map(|c| c & 0x1F) == Some(25))
        .count();
    assert!(finished >= 2 * obs.fpus, "{finished}");
    // Replies all from bus 0 of gateway 0 (19 FPUs); the SYNC broadcasts on all five of
    // its buses; nothing on the gateways the controller does not use.
    let fpu_frames = packets
        .iter()
        .filter(|p| p.flags & 3 == pcapng::FLAG_INBOUND);
    assert!(fpu_frames.clone().count() > 0);
    assert!(fpu_frames.clone().all(|p| p.interface == "gw0-can0"));
    assert!(packets.iter().all(|p| p.interface.starts_with("gw0-can")));
    // Virtual time from the Unix epoch: the last frame within the run's virtual length.
    let last = packets.last().unwrap().ns as f64 / 1e9;
    assert!(last > 1.0 && last <= obs.virtual_s.total + 1.0, "{last}");
}

#[test]
fn a_sync_campaign_captures_the_sync_execute_on_every_bus() {
    let dir = tempfile::tempdir().unwrap();
    let inst = Instrument::load(None).unwrap();
    let options = SyncOptions {
        runs: 2,
        capture: capture_in(dir.path()),
        ..SyncOptions::default()
    };
    sync::campaign(&inst, &options).unwrap();
    let (packets, _) = read_both(&options.capture);
    // The generated grid's 1062 FPUs fill 14 buses; each run's SYNC EXECUTE (broadcast,
    // sequence number 1) reaches all 15, the empty one included.
    let mut execute: Vec<&str> = packets
        .iter()
        .filter(|p| p.frame.raw_id() == 0 && p.frame.payload() == [1, 2])
        .map(|p| p.interface.as_str())
        .collect();
    assert_eq!(execute.len(), 2 * 15);
    execute.sort();
    execute.dedup();
    assert_eq!(execute.len(), 15);
}

/// Sends one raw gateway message (no DLE in it) and reads `n` framed bytes back.
fn ping(addr: &str) -> Vec<u8> {
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    // DLE STX, bus 0, id 0x303 (FPU 2), seq 4, PING, DLE ETX.
    s.write_all(&[0x10, 0x02, 0x00, 0x03, 0x03, 0x04, 0x07, 0x10, 0x03])
        .unwrap();
    let mut got = vec![0u8; 15];
    s.read_exact(&mut got).unwrap();
    got
}

#[test]
fn fps_sim_writes_its_capture_when_stopped() {
    let dir = tempfile::tempdir().unwrap();
    let c = capture_in(dir.path());
    let mut child = fps()
        .args(["sim", "--fpus", "7", "--port", "0", "--log-level", "warn"])
        .arg("--capture")
        .arg(c.capture.as_ref().unwrap())
        .arg("--candump")
        .arg(c.candump.as_ref().unwrap())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap()).lines();
    let addr = out
        .by_ref()
        .map(|l| l.unwrap())
        .find_map(|l| l.strip_prefix("gateway 0 listening on ").map(String::from))
        .unwrap();
    let reply = ping(&addr);
    assert_eq!(&reply[..5], [0x10, 0x02, 0x00, 0x03, 0x01], "{reply:02X?}");
    // Ctrl-C: the simulator stops and writes its files out.
    let stopped = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(stopped.success());
    let rest: Vec<String> = out.map(|l| l.unwrap()).collect();
    assert!(child.wait().unwrap().success());
    assert!(
        rest.iter().any(|l| l.contains("capture written")),
        "{rest:?}"
    );
    let (packets, lines) = read_both(&c);
    assert_eq!(packets.len(), 2, "{packets:?}");
    assert_eq!(lines.len(), 2);
    assert!(lines[0].ends_with(" gw0-can0 303#0407"), "{lines:?}");
    // Real time: wall-clock timestamps.
    let now = gateway_sim::capture::wall_epoch_ns();
    assert!(packets[0].ns <= now && now - packets[0].ns < 600_000_000_000);
    let timeline = succeed(fps().arg("trace").arg(c.capture.as_ref().unwrap()));
    assert!(
        timeline.contains("RX gw0-can0    FPU 2 PING_FPU reply seq 4"),
        "{timeline}"
    );
}

#[test]
fn fps_fpu_captures_the_tcp_stream_to_the_gateway() {
    let sim = Sim::start("7");
    let dir = tempfile::tempdir().unwrap();
    let cap = dir.path().join("fpu.pcapng");
    succeed(
        fps()
            .args([
                "fpu",
                "--gateways",
                &sim.address,
                "--fpus",
                "7",
                "--fpu",
                "3",
            ])
            .arg("--capture")
            .arg(&cap)
            .arg("ping"),
    );
    let timeline = succeed(fps().arg("trace").arg(&cap));
    let lines: Vec<&str> = timeline.lines().collect();
    assert_eq!(lines.len(), 2, "{timeline}");
    assert!(
        lines[0].contains("TX gw0-can0    FPU 3 PING_FPU seq"),
        "{timeline}"
    );
    assert!(
        lines[1].contains("RX gw0-can0    FPU 3 PING_FPU reply"),
        "{timeline}"
    );
}
