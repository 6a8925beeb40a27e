//! The simulated grid end to end: bytes in at the gateways, real firmware on every node,
//! the physical world, bytes out.

mod common;

use common::{Client, MS, with_code};
use focal_plane::grid;
use focal_plane::kinematics::{self, ArmAngles};
use focal_plane::layout::Layout;
use fpu_firmware::wire::{
    Code, ErrorCode, FpuState, MessageCode, ReplyBody, Request, SegmentFlags, SegmentWord,
};
use fpu_firmware::{FirmwareConfig, FirmwareVersion};
use gateway_sim::{Grid, GridConfig};

fn hex(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .map(|b| u8::from_str_radix(b, 16).unwrap())
        .collect()
}

fn real_layout() -> Layout {
    let p = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data/moons/layout/mpmcfgINSfps_2016_07_25.cfg");
    Layout::read(&p).unwrap()
}

fn segment(first: bool, last: bool, confirm: bool, a: i32, b: i32) -> Request {
    Request::ConfigMotion {
        flags: SegmentFlags {
            first,
            last,
            confirm,
        },
        alpha: SegmentWord::from_steps(a, 62).unwrap(),
        beta: SegmentWord::from_steps(b, 62).unwrap(),
    }
}

#[test]
fn appendix_a_through_a_gateway() {
    // One FPU, configured like the traces' simulator: firmware 2.0.0 of 2018-01-01, the
    // arms 6 and 1 steps past their datum edges.
    let config = GridConfig {
        firmware: FirmwareConfig {
            version: FirmwareVersion::REFERENCE_SIMULATOR,
            ..FirmwareConfig::default()
        },
        start: ArmAngles {
            alpha: kinematics::alpha_deg(-6),
            beta: kinematics::beta_deg(-1),
        },
        ..GridConfig::default()
    };
    let mut g = Grid::new(grid::moons_like().central(1), config).unwrap();
    let mut c = Client::new(&g);
    let exchange = |g: &mut Grid, c: &mut Client, req: &str, want: &[&str], wait: u64| {
        c.raw(g, 0, &hex(req));
        let got: Vec<Vec<u8>> = c.run(g, wait).into_iter().map(|h| h.raw).collect();
        let want: Vec<Vec<u8>> = want.iter().map(|w| hex(w)).collect();
        assert_eq!(got, want, "after {req}");
    };
    c.configure_sync(&mut g);
    exchange(&mut g, &mut c, "06 77 07 01", &[], MS);
    exchange(
        &mut g,
        &mut c,
        "00 01 03 01 07",
        &["00 01 01 01 07 00 01 00 00 00 00"],
        MS,
    );
    exchange(
        &mut g,
        &mut c,
        "00 01 03 02 10",
        &["00 01 01 02 10 00 02 00 00 92 08"],
        MS,
    );
    exchange(
        &mut g,
        &mut c,
        "00 01 03 03 17",
        &["00 01 01 03 17 53 30 30 30 30 30"],
        MS,
    );
    exchange(
        &mut g,
        &mut c,
        "00 81 01 05 09 00",
        &[
            "00 01 01 05 09 00 03 00 00 00 00",
            "00 01 01 05 1A 10 04 06 00 01 00",
        ],
        2000 * MS,
    );
    exchange(
        &mut g,
        &mut c,
        "00 01 03 06 01 05 3E 00 3E 00",
        &["00 01 01 06 01 10 05 01 00"],
        MS,
    );
    for seg in [
        "00 01 03 06 01 00 64 00 64 00",
        "00 01 03 06 01 00 82 00 82 00",
        "00 01 03 06 01 00 82 00 82 00",
        "00 01 03 06 01 00 3E 00 3E 00",
    ] {
        exchange(&mut g, &mut c, seg, &[], MS);
    }
    exchange(
        &mut g,
        &mut c,
        "00 01 03 07 01 06 1E 00 14 00",
        &["00 01 01 07 01 70 06 06 00"],
        MS,
    );
    exchange(
        &mut g,
        &mut c,
        "07 00 00 01",
        &[
            "00 01 01 01 02 70 08 00 00 00 00",
            "00 01 01 01 19 30 09 02 02 F8 01",
        ],
        1000 * MS,
    );
    exchange(
        &mut g,
        &mut c,
        "00 01 03 09 0C",
        &["00 01 01 09 0C F0 07 02 02 F8 01"],
        MS,
    );
    // The physical arms moved exactly the counted steps (the 6 / 1 offset stays hidden).
    assert_eq!(g.nodes[0].physical.steps, [514, 504]);
    assert_eq!(g.gateways[0].decoder_stats().discarded, 0);
}

#[test]
fn sync_reaches_every_bus_and_every_fpu_answers() {
    let mut g = Grid::new(real_layout(), GridConfig::default()).unwrap();
    assert_eq!(g.gateways.len(), 3);
    assert_eq!(g.buses.len(), 15);
    let mut c = Client::new(&g);
    c.configure_sync(&mut g);
    let locked = [0usize, 400, 1000];
    for &i in &locked {
        c.request(&mut g, i, 10, Request::LockUnit);
    }
    c.run(&mut g, 20 * MS);
    c.heard.clear();
    c.sync(&mut g, 1);
    let heard = c.run(&mut g, 100 * MS);
    let replies = with_code(&heard, Code::ExecuteMotion.get());
    assert_eq!(replies.len(), 1051, "every FPU answers the SYNC broadcast");
    let mut fpus: Vec<usize> = replies.iter().map(|h| h.fpu()).collect();
    fpus.sort_unstable();
    fpus.dedup();
    assert_eq!(fpus.len(), 1051);
    for h in replies {
        let (state, error) = h.reply.state_and_error().unwrap();
        if locked.contains(&h.fpu()) {
            assert_eq!((state, error), (FpuState::Locked, ErrorCode::Ignored));
        } else {
            assert_eq!(
                (state, error),
                (FpuState::Uninitialized, ErrorCode::WaveformNotReady)
            );
        }
    }
    // 1051 FPUs fill 14 buses (76 each, spec §1); the SYNC message went out on all 15.
    let buses: std::collections::BTreeSet<(usize, u8)> = with_code(&heard, 2)
        .iter()
        .map(|h| (h.gateway, h.bus))
        .collect();
    assert_eq!(buses.len(), 14);
    assert!(g.buses.iter().all(|b| b.stats.frames >= 1));
}

#[test]
fn a_broken_trigger_line_leaves_that_gateways_buses_silent() {
    let config = GridConfig {
        broken_line: [false, false, true],
        ..GridConfig::default()
    };
    let mut g = Grid::new(real_layout(), config).unwrap();
    let mut c = Client::new(&g);
    c.configure_sync(&mut g);
    c.sync(&mut g, 1);
    let heard = c.run(&mut g, 100 * MS);
    let gateways: std::collections::BTreeSet<usize> =
        with_code(&heard, 2).iter().map(|h| h.gateway).collect();
    assert_eq!(gateways, [0, 1].into_iter().collect());
}

/// Datum (or, with `datum` false, ENABLE_MOVE), upload the same waveform to `fpus`,
/// SYNC execute; returns the client.
fn prepare_and_move(g: &mut Grid, fpus: &[usize], wf: &[(i32, i32)], datum: bool) -> Client {
    let mut c = Client::new(g);
    c.configure_sync(g);
    for &i in fpus {
        let r = if datum {
            Request::FindDatum(Default::default())
        } else {
            Request::EnableMove
        };
        c.request(g, i, 1, r);
    }
    c.run(g, 2000 * MS);
    if datum {
        let datumed = with_code(&c.heard, MessageCode::FinishedDatum.get()).len();
        assert_eq!(datumed, fpus.len());
    }
    for (k, &(a, b)) in wf.iter().enumerate() {
        for &i in fpus {
            let first = k == 0;
            let last = k + 1 == wf.len();
            c.request(
                g,
                i,
                2 + last as u8,
                segment(first, last, first || last, a, b),
            );
        }
        c.run(g, 2 * MS);
    }
    // 76 seven-byte frames per bus and segment: ~9.5 ms of bus time each round.
    c.run(g, 20 * MS * wf.len() as u64);
    let ready = with_code(&c.heard, Code::ConfigMotion.get())
        .iter()
        .filter(|h| h.reply.state_and_error() == Some((FpuState::ReadyForward, ErrorCode::Ok)))
        .count();
    assert_eq!(ready, fpus.len(), "every FPU loaded its waveform");
    c.heard.clear();
    c.sync(g, 1);
    c
}

fn move_all(g: &mut Grid, fpus: &[usize], wf: &[(i32, i32)]) -> Client {
    prepare_and_move(g, fpus, wf, true)
}

#[test]
fn the_whole_real_grid_moves_in_virtual_time_to_its_final_counts() {
    let mut g = Grid::new(real_layout(), GridConfig::default()).unwrap();
    let all: Vec<usize> = (0..g.nodes.len()).collect();
    // Identical moves cannot collide (seed §2.4): alpha and beta out by the same ramp.
    let wf = [
        (62, 62),
        (150, 150),
        (250, 250),
        (250, 250),
        (150, 150),
        (62, 62),
        (30, 30),
    ];
    let net: i32 = wf.iter().map(|s| s.0).sum();
    let mut c = move_all(&mut g, &all, &wf);
    let heard = c.run(&mut g, 1500 * MS);
    let finished = with_code(&heard, MessageCode::FinishedMotion.get());
    assert_eq!(finished.len(), all.len());
    for h in finished {
        let ReplyBody::Standard {
            state,
            error,
            alpha,
            beta,
        } = h.reply.body
        else {
            panic!()
        };
        assert_eq!(
            (state, error, alpha, beta),
            (FpuState::Resting, ErrorCode::Ok, net, net),
            "FPU {}",
            h.fpu()
        );
    }
    for n in &g.nodes {
        assert_eq!(n.firmware.as_ref().unwrap().counts(), [net, net]);
    }
    assert!(
        g.world.contacts.is_empty(),
        "identical moves touched: {:?}",
        &g.world.contacts[..1]
    );
}

#[test]
fn a_forced_contact_mid_move_stops_exactly_the_fpus_involved() {
    let mut g = Grid::new(grid::moons_like().central(19), GridConfig::default()).unwrap();
    let all: Vec<usize> = (0..g.nodes.len()).collect();
    let wf = [
        (62, 62),
        (150, 150),
        (250, 250),
        (250, 250),
        (150, 150),
        (62, 62),
        (30, 30),
    ];
    let mut c = move_all(&mut g, &all, &wf);
    c.run(&mut g, 300 * MS);
    // Two neighbours.
    let (a, b) = (0..19)
        .flat_map(|a| (a + 1..19).map(move |b| (a, b)))
        .find(|&(a, b)| g.world.force_contact(a, b, true))
        .unwrap();
    let heard = c.run(&mut g, 2000 * MS);
    let warned: Vec<usize> = with_code(&heard, MessageCode::WarnCollisionBeta.get())
        .iter()
        .map(|h| h.fpu())
        .collect();
    let mut warned_sorted = warned.clone();
    warned_sorted.sort_unstable();
    assert_eq!(warned_sorted, [a, b]);
    for h in with_code(&heard, MessageCode::FinishedMotion.get()) {
        let (state, error) = h.reply.state_and_error().unwrap();
        if h.fpu() == a || h.fpu() == b {
            assert_eq!(
                (state, error),
                (FpuState::ObstacleError, ErrorCode::Collision)
            );
        } else {
            assert_eq!((state, error), (FpuState::Resting, ErrorCode::Ok));
        }
    }
    // The warning came before the FINISHED message on each of the two.
    for f in [a, b] {
        let codes: Vec<u8> = heard
            .iter()
            .filter(|h| h.fpu() == f)
            .map(|h| h.reply.code)
            .collect();
        assert_eq!(codes, [27, 25], "FPU {f}");
    }
    assert_eq!(g.world.contacts.len(), 1);
    assert!(g.world.contacts[0].detected);
}

#[test]
fn two_fpus_driven_into_each_other_are_stopped_by_the_physics() {
    // Two neighbours aim their fibres at the point midway between them: one right-armed,
    // one left-armed, alpha already turned (a hidden offset: counters start at zero), so
    // each only has to open its beta arm by ~44°.
    let layout = grid::moons_like().central(2);
    let params = layout.params.clone();
    let (ca, cb) = (layout.units[0].centre, layout.units[1].centre);
    let mid = (ca + cb) * 0.5;
    let arms = |c| focal_plane::kinematics::Arms::new(&params, c, 0.0);
    let ta = arms(ca)
        .inverse(mid, focal_plane::kinematics::Parity::Right)
        .unwrap();
    let tb = arms(cb)
        .inverse(mid, focal_plane::kinematics::Parity::Left)
        .unwrap();
    let mut g = Grid::new(layout, GridConfig::default()).unwrap();
    for (n, t) in g.nodes.iter_mut().zip([ta, tb]) {
        n.physical.steps[0] = kinematics::alpha_steps(t.alpha) as i64;
    }
    let beta_steps = |t: ArmAngles| kinematics::beta_steps(t.beta);
    let mut c = Client::new(&g);
    c.configure_sync(&mut g);
    for (i, t) in [(0usize, ta), (1, tb)] {
        c.request(&mut g, i, 1, Request::EnableMove);
        let total = beta_steps(t);
        let sign = total.signum();
        let n = (total.abs() / 250) as usize;
        let mut segs = vec![62 * sign];
        segs.extend(std::iter::repeat_n(250 * sign, n));
        segs.push(62 * sign);
        for (k, &b) in segs.iter().enumerate() {
            c.request(
                &mut g,
                i,
                2,
                segment(k == 0, k + 1 == segs.len(), k + 1 == segs.len(), 0, b),
            );
        }
    }
    c.run(&mut g, 50 * MS);
    c.heard.clear();
    c.sync(&mut g, 1);
    let heard = c.run(&mut g, 5000 * MS);
    assert_eq!(g.world.contacts.len(), 1, "{:?}", g.world.contacts);
    let contact = &g.world.contacts[0];
    assert_eq!((contact.a, contact.b), (0, 1));
    assert!(contact.detected);
    for f in [0, 1] {
        let codes: Vec<u8> = heard
            .iter()
            .filter(|h| h.fpu() == f)
            .map(|h| h.reply.code)
            .collect();
        assert_eq!(
            codes,
            [2, 27, 25],
            "FPU {f}: EXECUTE reply, warning, FINISHED"
        );
        let fin = heard
            .iter()
            .find(|h| h.fpu() == f && h.reply.code == 25)
            .unwrap();
        assert_eq!(
            fin.reply.state_and_error(),
            Some((FpuState::ObstacleError, ErrorCode::Collision))
        );
    }
    // Stopped short of the target, within one world tick of the first touch.
    let moved = g.nodes[0].physical.steps[1];
    assert!(moved > 0 && moved < beta_steps(ta) as i64);
}

#[test]
fn power_loss_mid_move_leaves_the_arms_and_zeroes_the_counters() {
    let mut g = Grid::new(grid::moons_like().central(3), GridConfig::default()).unwrap();
    let all: Vec<usize> = (0..3).collect();
    let wf = [
        (62, 62),
        (150, 150),
        (250, 250),
        (250, 250),
        (150, 150),
        (62, 62),
        (30, 30),
    ];
    let mut c = move_all(&mut g, &all, &wf);
    c.run(&mut g, 300 * MS);
    g.power_off(1);
    let frozen = g.nodes[1].physical.steps;
    let heard = c.run(&mut g, 1500 * MS);
    assert_eq!(
        g.nodes[1].physical.steps, frozen,
        "the arms stay where they were"
    );
    assert!(
        heard.iter().all(|h| h.fpu() != 1),
        "an unpowered FPU is silent"
    );
    g.power_on(1);
    c.request(&mut g, 1, 9, Request::PingFpu);
    let heard = c.run(&mut g, 5 * MS);
    let ReplyBody::Standard {
        state, alpha, beta, ..
    } = heard[0].reply.body
    else {
        panic!()
    };
    assert_eq!((state, alpha, beta), (FpuState::Uninitialized, 0, 0));
    assert!(
        frozen[0] > 0 && frozen[1] > 0,
        "it had moved before the power failed"
    );
}
