//! Figures of the simulator, printed (run with `cargo bench -p gateway-sim --bench grid`):
//! virtual-time speed-up of a 32 s move of every FPU of the real layout, grid memory, and
//! CAN frames per second through one gateway.

use std::time::Instant;

use focal_plane::canmap::CanAddress;
use focal_plane::layout::Layout;
use fpu_firmware::ethercan;
use fpu_firmware::wire::{NodeId, Request, SegmentFlags, SegmentWord};
use gateway_sim::{Grid, GridConfig};

const MS: u64 = 10_000;

fn layout() -> Layout {
    let p = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data/moons/layout/mpmcfgINSfps_2016_07_25.cfg");
    Layout::read(&p).unwrap_or_else(|_| focal_plane::grid::moons_like())
}

fn send(g: &mut Grid, fpu: usize, seq: u8, request: Request) {
    let a = CanAddress::of(fpu).unwrap();
    let raw = ethercan::raw_request(a.bus, NodeId::new(a.can_id).unwrap(), seq, request);
    let mut out = heapless::Vec::new();
    ethercan::encode(&raw, &mut out).unwrap();
    g.client_send(a.gateway as usize, &out);
}

fn raw(g: &mut Grid, gw: usize, r: &[u8]) {
    let mut out = heapless::Vec::new();
    ethercan::encode(r, &mut out).unwrap();
    g.client_send(gw, &out);
}

fn main() {
    let t0 = Instant::now();
    let mut g = Grid::new(layout(), GridConfig::default()).unwrap();
    let n = g.nodes.len();
    println!(
        "grid of {n} FPUs built in {:.2} s",
        t0.elapsed().as_secs_f64()
    );
    let rss = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS"))
                .map(|l| l.to_string())
        });
    println!("memory after build: {}", rss.unwrap_or_default());

    // Upload throughput: 255 segments to every FPU, one round of frames at a time.
    for i in 0..n {
        send(&mut g, i, 1, Request::EnableMove);
    }
    g.advance(100 * MS);
    let segments = 255usize;
    // A 32 s move: alpha out and back in, beta likewise, identical for all FPUs.
    let mut wf = vec![62i32];
    wf.extend(std::iter::repeat_n(120, 125));
    wf.push(62);
    wf.push(-62);
    wf.extend(std::iter::repeat_n(-120, 125));
    wf.push(-62);
    wf.push(0);
    assert_eq!(wf.len(), segments);
    let frames_before: u64 = g.buses.iter().map(|b| b.stats.frames).sum();
    let sim_before = g.now;
    let wall = Instant::now();
    for (k, &s) in wf.iter().enumerate() {
        for i in 0..n {
            let flags = SegmentFlags {
                first: k == 0,
                last: k + 1 == segments,
                confirm: k == 0 || k + 1 == segments,
            };
            let w = SegmentWord::from_steps(s, 62).unwrap();
            send(
                &mut g,
                i,
                2,
                Request::ConfigMotion {
                    flags,
                    alpha: w,
                    beta: w,
                },
            );
        }
        g.advance(10 * MS);
    }
    g.advance(200 * MS);
    let frames = g.buses.iter().map(|b| b.stats.frames).sum::<u64>() - frames_before;
    let wall_upload = wall.elapsed().as_secs_f64();
    let sim_upload = (g.now - sim_before) as f64 / 1e7;
    println!(
        "upload: {frames} frames in {sim_upload:.2} s simulated, {wall_upload:.2} s wall: {:.0} frames/s simulated over 15 buses, {:.0} frames/s wall ({:.0} per gateway)",
        frames as f64 / sim_upload,
        frames as f64 / wall_upload,
        frames as f64 / wall_upload / g.gateways.len() as f64
    );
    for gw in 0..g.gateways.len() {
        g.client_take(gw);
    }
    // SYNC execute and the 32 s move.
    for gw in 0..g.gateways.len() {
        raw(&mut g, gw, &[0x09, 0x00, 0x00, 0x01, 0x02]);
        raw(&mut g, gw, &[0x0B, 0x00, 0x00, 0x1F]);
    }
    raw(&mut g, 0, &[0x07, 0x00, 0x00, 0x01]);
    let wall = Instant::now();
    let evals_before = g.world.evaluations;
    g.advance(32_500 * MS);
    let wall_move = wall.elapsed().as_secs_f64();
    let finished = g
        .nodes
        .iter()
        .filter(|nd| nd.firmware.as_ref().is_some_and(|f| !f.is_busy()))
        .count();
    println!(
        "32 s move of {n} FPUs: {wall_move:.2} s wall, speed-up {:.1}x real time; {finished} finished; {} contacts; {} pair evaluations",
        32.5 / wall_move,
        g.world.contacts.len(),
        g.world.evaluations - evals_before
    );
    let rss = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM"))
                .map(|l| l.to_string())
        });
    println!("peak memory: {}", rss.unwrap_or_default());
}
