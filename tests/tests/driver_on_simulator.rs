//! The controller's driver core against the simulated grid in virtual time: the same
//! bytes a TCP connection would carry, the clock advanced by the simulation.

use controller::driver::{Driver, DriverConfig, Event, GridState};
use focal_plane::layout::Layout;
use fps_app::session::link::run_until_idle;
use fpu_firmware::wire::{Code, ErrorCode, FpuState, Request};
use gateway_sim::{Fault, Grid, GridConfig, Scope};
use planner::model::rules::{self, Limits};
use planner::model::waveform::Move;

/// Simulator ticks per millisecond.
const MS: u64 = 10_000;

/// Every FPU's waveform of a move, as the core uploads them.
fn table(mv: &Move) -> Vec<(usize, &[[i32; 2]])> {
    mv.waveforms
        .iter()
        .enumerate()
        .map(|(f, w)| (f, w.as_slice()))
        .collect()
}

fn real_layout() -> Layout {
    let p = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data/moons/layout/mpmcfgINSfps_2016_07_25.cfg");
    Layout::read(&p).unwrap()
}

#[test]
fn ping_datum_upload_and_move_the_whole_real_grid() {
    let mut g = Grid::new(real_layout(), GridConfig::default()).unwrap();
    let n = g.nodes.len();
    let mut d = Driver::new(DriverConfig::new(n));
    assert_eq!(d.gateways(), 3);
    d.connect();
    for f in 0..n {
        d.send(f, Request::PingFpu);
        d.send(f, Request::ReadSerialNumber);
    }
    run_until_idle(&mut d, &mut g, 1000);
    assert!(d.idle());
    assert_eq!(d.summary(), GridState::Uninitialized);
    for (f, m) in d.fpus.iter().enumerate() {
        assert_eq!(m.state, FpuState::Uninitialized);
        assert_eq!(m.serial, Some(gateway_sim::grid::serial_for(f)));
    }
    for f in 0..n {
        d.send(f, Request::FindDatum(Default::default()));
    }
    run_until_idle(&mut d, &mut g, 5000);
    assert_eq!(d.summary(), GridState::AtDatum);

    // Every FPU out by the same amount: no contact is possible.
    let start = vec![[0, 0]; n];
    let target = vec![[10_000, 3_000]; n];
    let mv = Move::direct(&start, &target, &Limits::default());
    for w in &mv.waveforms {
        rules::check(w, &Limits::default()).unwrap();
    }
    let t0 = g.now;
    d.upload(&table(&mv)).unwrap();
    let upload_ms = run_until_idle(&mut d, &mut g, 10_000);
    assert_eq!(d.summary(), GridState::ReadyForward);
    assert!(d.fpus.iter().all(|m| m.segments as usize == mv.segments()
        && m.waveform_status == fpu_firmware::wire::WaveformError::Ok));
    // The bus-limited minimum: the busiest bus carries 76 FPUs × segments frames of 7
    // bytes plus their 6-byte confirmations, at their worst-case stuffed lengths.
    let frames_per_fpu = mv.segments() as u64;
    let confirms_per_fpu = 2 + (mv.segments() as u64 - 1) / 25;
    let bits = 76
        * (frames_per_fpu * gateway_sim::bus::frame_bits(7)
            + confirms_per_fpu * gateway_sim::bus::frame_bits(6));
    let minimum_ms = bits as f64 / 1000.0;
    let measured_ms = (g.now - t0) as f64 / MS as f64;
    eprintln!(
        "upload of {} segments to {n} FPUs: {measured_ms:.1} ms virtual (driver idle after {upload_ms} ms), bus-limited minimum {minimum_ms:.1} ms: {:.0} % of the bus-limited rate",
        mv.segments(),
        100.0 * minimum_ms / measured_ms
    );

    d.sync(1);
    run_until_idle(&mut d, &mut g, 60_000);
    assert_eq!(d.summary(), GridState::Finished);
    for (f, m) in d.fpus.iter().enumerate() {
        assert_eq!(m.state, FpuState::Resting, "FPU {f}");
        assert_eq!(m.steps, [10_000, 3_000], "FPU {f}");
        assert_eq!(
            g.nodes[f].firmware.as_ref().unwrap().counts(),
            [10_000, 3_000]
        );
    }
    assert!(g.world.contacts.is_empty());
}

#[test]
fn a_silent_fpu_times_out_and_a_collision_is_counted() {
    let mut g = Grid::new(
        focal_plane::grid::moons_like().central(7),
        GridConfig::default(),
    )
    .unwrap();
    let mut d = Driver::new(DriverConfig::new(7));
    d.connect();
    g.apply(Fault::PowerOff(Scope::Fpu(3)));
    for f in 0..7 {
        d.send(f, Request::PingFpu);
    }
    let waited = run_until_idle(&mut d, &mut g, 5000);
    assert!(
        (1000..1100).contains(&waited),
        "PING times out after 1 s: {waited}"
    );
    assert_eq!(d.fpus[3].timeouts, 1);
    // A step count beyond the 14-bit field is refused before anything is queued.
    assert_eq!(
        d.upload(&[(0, &[[62, 0], [20_000, 0]])]),
        Err((0, 1, 20_000))
    );
    assert!(d.take_outgoing(0).is_empty());
    assert!(d.events.iter().any(|e| matches!(
        e,
        Event::Timeout {
            fpu: 3,
            code: Code::PingFpu
        }
    )));
    g.apply(Fault::PowerOn(Scope::Fpu(3)));
    // Move everyone, with a forced contact between FPUs 0 and 1 mid-move.
    for f in 0..7 {
        d.send(f, Request::EnableMove);
    }
    run_until_idle(&mut d, &mut g, 1000);
    let mv = Move::direct(&[[0, 0]; 7], &[[8_000, 2_000]; 7], &Limits::default());
    d.upload(&table(&mv)).unwrap();
    run_until_idle(&mut d, &mut g, 5000);
    g.schedule_fault(
        gateway_sim::Trigger::At(g.now + 500 * MS),
        Fault::ForceContact {
            a: 0,
            b: 1,
            on: true,
        },
    );
    d.sync(1);
    run_until_idle(&mut d, &mut g, 60_000);
    assert_eq!(d.summary(), GridState::Collision);
    for f in 0..7 {
        let m = &d.fpus[f];
        if f < 2 {
            assert_eq!(
                (m.state, m.collisions),
                (FpuState::ObstacleError, 1),
                "FPU {f}"
            );
            assert_eq!(m.last_error, ErrorCode::Collision);
        } else {
            assert_eq!(m.state, FpuState::Resting, "FPU {f}");
        }
    }
}
