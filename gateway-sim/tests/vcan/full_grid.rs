//! The whole generated grid (`focal_plane::grid::moons_like()`, 1062 FPUs) on 15 vcan
//! interfaces, one per bus: ping, datum, a 255-segment upload and a SYNC-triggered move
//! of every FPU through the gateways' client streams. The in-process backend runs the
//! same ping, datum and upload first, for the figures (`vcan-figures:` lines; printed,
//! never asserted: wall-clock times under emulation say little). During the ping and
//! datum the real `candump` logs the interfaces, and our `--candump` and `--capture`
//! files of the same frames must match it bus by bus.

use std::path::Path;
use std::time::{Duration, Instant};

use gateway_sim::capture::compare::{ByBus, frames_by_bus, same_frames_per_bus};
use gateway_sim::capture::{CaptureArgs, bus_name, parse_bus_name, pcapng, wall_epoch_ns};
use gateway_sim::vcan::VcanGrid;
use gateway_sim::{Backend, Grid, GridConfig};

use super::driver::Driver;
use super::interfaces::Vcans;
use super::real_candump::RealCandump;
use super::steps;

fn per_second(frames: u64, d: Duration) -> f64 {
    frames as f64 / d.as_secs_f64()
}

#[test]
#[ignore = "needs Linux CAN: run inside the VM by .ci/vm/vm-test.sh"]
fn the_whole_grid_on_fifteen_vcan_buses() {
    let layout = focal_plane::grid::moons_like();
    let n = layout.units.len();
    let wf = steps::waveform();

    // The in-process backend, same steps (its move is left out: only the upload is
    // compared, and a 32 s move of 1062 FPUs in virtual time is minutes under TCG).
    let t = Instant::now();
    let mut d = Driver::new(Grid::new(layout.clone(), GridConfig::default()).unwrap());
    steps::ping(&mut d, n);
    steps::datum(&mut d, n);
    let virtual_start = d.grid.now;
    let local = steps::upload(&mut d, n, &wf);
    let virtual_upload = Duration::from_nanos((d.grid.now - virtual_start) * 100);
    println!(
        "vcan-figures: in-process: {n} FPUs pinged, datumed and uploaded in {:.1} s",
        t.elapsed().as_secs_f64()
    );
    drop(d);

    let t = Instant::now();
    let vcans = Vcans::make("vcan", 15);
    // The real candump starts before the grid's 1077 sockets exist: it select()s, and a
    // descriptor above FD_SETSIZE (1024) aborts it.
    let dir = std::env::temp_dir().join("vcan-full-grid");
    let _ = std::fs::remove_dir_all(&dir);
    let reference = RealCandump::start(&dir.join("real"));
    let grid = VcanGrid::new(&layout, GridConfig::default(), &vcans.names)
        .unwrap_or_else(|e| panic!("{e}"));
    println!(
        "vcan-figures: socketcan: {n} FPUs on {} interfaces, {} sockets, opened in {:.1} s",
        vcans.names.len(),
        n + vcans.names.len(),
        t.elapsed().as_secs_f64()
    );
    let mut d = Driver::new(grid);

    // Ping and datum, logged by the real candump and by our writers.
    let ours = CaptureArgs {
        capture: Some(dir.join("ours.pcapng")),
        candump: Some(dir.join("ours.log")),
        capture_tcp: true,
    };
    let epoch = wall_epoch_ns().saturating_sub(Backend::now(&d.grid) * 100);
    let sink = ours.open(d.grid.buses(), epoch).unwrap().unwrap();
    d.grid.set_capture(sink);
    let t = Instant::now();
    steps::ping(&mut d, n);
    steps::datum(&mut d, n);
    println!(
        "vcan-figures: socketcan: {n} FPUs pinged and datumed in {:.1} s",
        t.elapsed().as_secs_f64()
    );
    d.grid.take_capture().unwrap().finish().unwrap();
    match reference {
        Some(r) => check_against_candump(r, &dir, &vcans, n),
        None => println!(
            "vcan: candump (can-utils) is not on PATH: the comparison with the real candump is skipped (CI runs it in the VM)"
        ),
    }

    let vcan = steps::upload(&mut d, n, &wf);
    let end = steps::end_of(&wf);
    let moved = steps::sync_move(&mut d, n, end);
    println!(
        "vcan: {n} FPUs on 15 vcan buses pinged, datumed, given {} segments and moved by SYNC to {end:?} in {:.1} s",
        wf.len(),
        moved.as_secs_f64()
    );

    let (fl, fv) = (
        per_second(local.frames, local.wall),
        per_second(vcan.frames, vcan.wall),
    );
    println!(
        "vcan-figures: upload of {} segments to {n} FPUs: in-process {} frames in {:.2} s wall ({:.2} s virtual on 1 Mbit/s buses), {fl:.0} frames/s",
        wf.len(),
        local.frames,
        local.wall.as_secs_f64(),
        virtual_upload.as_secs_f64()
    );
    println!(
        "vcan-figures: upload of {} segments to {n} FPUs: socketcan {} frames in {:.2} s wall, {fv:.0} frames/s",
        wf.len(),
        vcan.frames,
        vcan.wall.as_secs_f64()
    );
    println!(
        "vcan-figures: ratio socketcan / in-process: upload time {:.2}, frames/s {:.2} (upload time against the in-process virtual time, i.e. real 1 Mbit/s buses: {:.2})",
        vcan.wall.as_secs_f64() / local.wall.as_secs_f64(),
        fv / fl,
        vcan.wall.as_secs_f64() / virtual_upload.as_secs_f64()
    );
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    if let Some(peak) = status.lines().find(|l| l.starts_with("VmHWM")) {
        println!("vcan-figures: peak memory of the test process: {peak}");
    }
}

/// Our candump log and pcapng capture against the real candump's log: the same frames
/// in the same order on every bus.
fn check_against_candump(reference: RealCandump, dir: &Path, vcans: &Vcans, n: usize) {
    let (log, printed) = reference.stop();
    assert!(
        !printed.contains("DROPCOUNT"),
        "the real candump lost frames, so it is no reference: {printed}"
    );
    let theirs = frames_by_bus(&log, |i| vcans.bus_of(i))
        .unwrap_or_else(|e| panic!("the real candump's log: {e}"));
    let text = std::fs::read_to_string(dir.join("ours.log")).unwrap();
    let ours =
        frames_by_bus(&text, parse_bus_name).unwrap_or_else(|e| panic!("our candump log: {e}"));
    let name = |b: usize| format!("{} ({})", bus_name(b), vcans.names[b]);
    let agreed = same_frames_per_bus(&ours, &theirs, name)
        .unwrap_or_else(|e| panic!("our candump log against the real candump's: {e}"));
    let packets = pcapng::read(&std::fs::read(dir.join("ours.pcapng")).unwrap())
        .unwrap_or_else(|e| panic!("our pcapng capture: {e}"));
    let mut pcap = ByBus::new();
    for p in packets {
        let bus = parse_bus_name(&p.interface)
            .unwrap_or_else(|| panic!("pcapng packet on interface {}", p.interface));
        pcap.entry(bus).or_default().push((p.number, p.frame));
    }
    same_frames_per_bus(&pcap, &theirs, name)
        .unwrap_or_else(|e| panic!("our pcapng capture against the real candump's log: {e}"));
    let frames: usize = agreed.values().sum();
    println!(
        "vcan-figures: candump: ours and can-utils' candump hold the same {frames} frames in the same order on each of {} buses (the pcapng capture too)",
        agreed.len()
    );
    let with_fpus = n.div_ceil(focal_plane::canmap::FPUS_PER_BUS);
    assert_eq!(agreed.len(), with_fpus, "frames on every bus with FPUs");
}
