//! Fault injection, metrology, and exact replay of a recorded run.

mod common;

use common::{Client, MS, with_code};
use focal_plane::grid;
use focal_plane::kinematics::Arms;
use fpu_firmware::wire::{ErrorCode, FpuState, MessageCode, Request, SegmentFlags, SegmentWord};
use gateway_sim::{Fault, Grid, GridConfig, Scope, Trigger};

fn segment(first: bool, last: bool, a: i32, b: i32) -> Request {
    Request::ConfigMotion {
        flags: SegmentFlags {
            first,
            last,
            confirm: first || last,
        },
        alpha: SegmentWord::from_steps(a, 62).unwrap(),
        beta: SegmentWord::from_steps(b, 62).unwrap(),
    }
}

const RAMP: [(i32, i32); 7] = [
    (62, 62),
    (150, 150),
    (250, 250),
    (250, 250),
    (150, 150),
    (62, 62),
    (30, 30),
];

/// A grid of `n` FPUs, enabled, loaded with the ramp, SYNC configured (not yet fired).
fn loaded(n: usize, config: GridConfig) -> (Grid, Client) {
    load(Grid::new(grid::moons_like().central(n), config).unwrap(), n)
}

/// [`loaded`] with recording on from the start (inputs are kept only while it is).
fn loaded_recording(n: usize, config: GridConfig) -> (Grid, Client) {
    let mut g = Grid::new(grid::moons_like().central(n), config).unwrap();
    g.frame_log = Some(Vec::new());
    load(g, n)
}

fn load(mut g: Grid, n: usize) -> (Grid, Client) {
    let mut c = Client::new(&g);
    c.configure_sync(&mut g);
    for i in 0..n {
        c.request(&mut g, i, 1, Request::EnableMove);
    }
    c.run(&mut g, 10 * MS);
    for (k, &(a, b)) in RAMP.iter().enumerate() {
        for i in 0..n {
            c.request(&mut g, i, 2, segment(k == 0, k + 1 == RAMP.len(), a, b));
        }
        c.run(&mut g, 5 * MS);
    }
    c.run(&mut g, 20 * MS);
    c.heard.clear();
    (g, c)
}

#[test]
fn a_gateway_power_failure_on_an_event_stops_its_fpus_where_they_are() {
    let (mut g, mut c) = loaded(7, GridConfig::default());
    // Power fails on the whole grid when the first EXECUTE reply comes back, then returns.
    g.schedule_fault(Trigger::OnReplyCode(2), Fault::PowerOff(Scope::Grid));
    c.sync(&mut g, 1);
    let heard = c.run(&mut g, 1500 * MS);
    assert!(with_code(&heard, MessageCode::FinishedMotion.get()).is_empty());
    let frozen: Vec<[i64; 2]> = g.nodes.iter().map(|n| n.physical.steps).collect();
    assert!(g.nodes.iter().all(|n| n.firmware.is_none()));
    g.apply(Fault::PowerOn(Scope::Grid));
    for i in 0..7 {
        c.request(&mut g, i, 3, Request::PingFpu);
    }
    let heard = c.run(&mut g, 10 * MS);
    assert_eq!(heard.len(), 7);
    for h in &heard {
        assert_eq!(
            h.reply.state_and_error(),
            Some((FpuState::Uninitialized, ErrorCode::Ok))
        );
    }
    assert_eq!(
        frozen,
        g.nodes.iter().map(|n| n.physical.steps).collect::<Vec<_>>()
    );
    // The gateway lost its SYNC configuration with its power.
    assert_eq!(g.gateways[0].sync, [None, None]);
}

#[test]
fn stuck_motors_and_step_loss_open_a_gap_between_counts_and_arms() {
    let (mut g, mut c) = loaded(3, GridConfig::default());
    g.apply(Fault::StuckMotor {
        fpu: 0,
        arm: 1,
        on: true,
    });
    g.apply(Fault::StepLoss {
        fpu: 1,
        arm: 0,
        every: 10,
    });
    c.sync(&mut g, 1);
    c.run(&mut g, 1500 * MS);
    let net: i64 = RAMP.iter().map(|s| s.0 as i64).sum();
    let counts = |i: usize| g.nodes[i].firmware.as_ref().unwrap().counts();
    assert_eq!(
        counts(0),
        [net as i32, net as i32],
        "the firmware counted every step"
    );
    assert_eq!(g.nodes[0].physical.steps, [net, 0], "beta stuck");
    assert_eq!(
        g.nodes[1].physical.steps,
        [net - net / 10, net],
        "one alpha step in ten lost"
    );
    assert_eq!(g.nodes[2].physical.steps, [net, net]);
}

#[test]
fn frame_loss_on_a_bus_loses_replies() {
    let (mut g, mut c) = loaded(3, GridConfig::default());
    g.apply(Fault::FrameLoss {
        bus: 0,
        probability: 1.0,
    });
    c.sync(&mut g, 1);
    let heard = c.run(&mut g, 1500 * MS);
    assert!(heard.is_empty(), "nothing crosses a dead bus");
    assert!(g.frames_lost > 0);
}

#[test]
fn a_can_overflow_is_reported_by_the_fpu() {
    let (mut g, mut c) = loaded(2, GridConfig::default());
    g.apply(Fault::CanOverflow { fpu: 1 });
    c.request(&mut g, 1, 4, Request::PingFpu);
    let heard = c.run(&mut g, 5 * MS);
    let warn = with_code(&heard, MessageCode::WarnCanOverflow.get());
    assert_eq!(warn.len(), 1);
    assert_eq!(warn[0].fpu(), 1);
    assert_eq!(
        warn[0].reply.state_and_error().unwrap().1,
        ErrorCode::CanOverflowHw
    );
}

#[test]
fn metrology_sees_the_true_fibre_with_12_micron_noise_and_the_gearbox_error() {
    let mut g = Grid::new(grid::moons_like().central(19), GridConfig::default()).unwrap();
    g.nodes[5].physical.gear_error = [0.01, 0.0];
    g.nodes[5].physical.steps = [20_000, 3_000];
    let truth: Vec<_> = (0..19)
        .map(|i| {
            let u = &g.layout.units[i];
            Arms::new(&g.layout.params, u.centre, u.orientation).fibre(g.nodes[i].physical.angles())
        })
        .collect();
    let mut sq = 0.0;
    let rounds = 200;
    for _ in 0..rounds {
        let m = g.metrology(0.012);
        for (p, t) in m.iter().zip(&truth) {
            sq += p.distance(*t).powi(2);
        }
    }
    // Radial RMS of a 2-D Gaussian with σ per axis is σ·√2.
    let rms = (sq / (rounds * 19) as f64).sqrt();
    assert!((rms - 0.012 * 2f64.sqrt()).abs() < 0.002, "rms {rms}");
    // The gearbox error moves the true fibre away from where the counted steps say.
    let u = &g.layout.units[5];
    let arms = Arms::new(&g.layout.params, u.centre, u.orientation);
    let mut nominal = g.nodes[5].physical.clone();
    nominal.gear_error = [0.0, 0.0];
    // 1 % of 20 000 alpha steps is 1.76°: about 0.3 mm at this fibre radius.
    assert!(arms.fibre(nominal.angles()).distance(truth[5]) > 0.1);
}

#[test]
fn a_recorded_run_replays_to_identical_frames() {
    let config = GridConfig {
        seed: 77,
        ..GridConfig::default()
    };
    let (mut g, mut c) = loaded_recording(7, config.clone());
    g.schedule_fault(
        Trigger::At(g.now + 300 * MS),
        Fault::ForceContact {
            a: 0,
            b: 1,
            on: true,
        },
    );
    c.sync(&mut g, 1);
    c.run(&mut g, 1500 * MS);
    let recording = g.recording();
    let original = g.frame_log.clone().unwrap();
    assert!(original.len() > 20);
    let replayed = Grid::replay(grid::moons_like().central(7), config.clone(), &recording).unwrap();
    let again = replayed.frame_log.unwrap();
    // Both logged from the start (the tail is then all of it).
    let start = original[0].0;
    let tail: Vec<_> = again.iter().filter(|f| f.0 >= start).cloned().collect();
    assert_eq!(tail, original);
    assert_eq!(replayed.world.contacts, g.world.contacts);
    // Another seed draws other gateway jitter: same frames, other times.
    let other = Grid::replay(
        grid::moons_like().central(7),
        GridConfig { seed: 78, ..config },
        &recording,
    )
    .unwrap();
    let other_log = other.frame_log.unwrap();
    let times = |log: &[(u64, usize, fpu_firmware::wire::CanFrame)]| {
        log.iter().map(|f| f.0).collect::<Vec<_>>()
    };
    assert_ne!(times(&other_log), times(&again));
}

/// Issue 34: a recording is checked against its grid before it runs. A gateway it does
/// not have was an index out of bounds, a time of 2^63 ran for ever.
#[test]
fn a_recording_naming_what_the_grid_lacks_or_a_time_past_a_day_is_refused() {
    use gateway_sim::{Input, Recording};
    let layout = || grid::moons_like().central(7);
    let client = |at: u64, gateway: usize| Input::Client {
        at,
        gateway,
        bytes: vec![1, 2, 3],
    };
    let fault = |at: u64, fault: Fault| Input::Fault { at, fault };
    let cases: Vec<(Recording, &str)> = vec![
        (
            Recording {
                inputs: vec![client(10, 99)],
                end: 100,
            },
            "gateway 99",
        ),
        (
            Recording {
                inputs: vec![client(1 << 63, 0)],
                end: 1 << 63,
            },
            "beyond a day",
        ),
        (
            Recording {
                inputs: vec![client(1 << 63, 0)],
                end: 100,
            },
            "after the recording's `end`",
        ),
        (
            Recording {
                inputs: vec![client(50, 0), client(10, 0)],
                end: 100,
            },
            "time order",
        ),
        (
            Recording {
                inputs: vec![fault(10, Fault::PowerOff(Scope::Fpu(7)))],
                end: 100,
            },
            "FPU 7",
        ),
        (
            Recording {
                inputs: vec![fault(
                    10,
                    Fault::StepLoss {
                        fpu: 1,
                        arm: 5,
                        every: 2,
                    },
                )],
                end: 100,
            },
            "arm 5",
        ),
        (
            Recording {
                inputs: vec![fault(
                    10,
                    Fault::FrameLoss {
                        bus: 0,
                        probability: 7.0,
                    },
                )],
                end: 100,
            },
            "probability",
        ),
    ];
    for (r, word) in cases {
        let e = Grid::replay(layout(), GridConfig::default(), &r)
            .err()
            .unwrap_or_else(|| panic!("{word}: replayed"))
            .to_string();
        assert!(e.contains(word), "{word}: {e}");
    }
    let fine = Recording {
        inputs: vec![client(10, 2)],
        end: 100,
    };
    assert!(Grid::replay(layout(), GridConfig::default(), &fine).is_ok());
}

#[test]
fn fault_scripts_parse_and_bad_lines_are_named() {
    let script = "# a scenario\nat 1500 power-off fpu 12\non 25 power-off gateway 1 # on the first FINISHED\nat 0 frame-loss 2 0.1\nat 10 stuck 5 beta\nat 20 step-loss 6 alpha 10\nat 30 contact 3 4\nat 40 trigger-delay 1 500\n";
    let faults = gateway_sim::parse_script(script).unwrap();
    assert_eq!(faults.len(), 7);
    assert_eq!(
        faults[0],
        (Trigger::At(1500 * MS), Fault::PowerOff(Scope::Fpu(12)))
    );
    assert_eq!(
        faults[1],
        (Trigger::OnReplyCode(25), Fault::PowerOff(Scope::Gateway(1)))
    );
    assert_eq!(
        faults[6].1,
        Fault::TriggerDelay {
            gateway: 1,
            ticks: 5000
        }
    );
    for (bad, line, word) in [
        ("at 1 explode 3", 1, "unknown fault"),
        ("\n\nat x power-off grid", 3, "not a whole number"),
        ("at 1 frame-loss 2 1.5", 1, "outside"),
        ("at 1 stuck 5 gamma", 1, "alpha or beta"),
        ("when 1 power-off grid", 1, "starts with"),
        ("at 99999999999999999 power-off grid", 1, "too large"),
        ("on 40 power-off grid", 1, "5-bit"),
        // Out of range is an error, never cut to 32 bits (issue 34).
        (
            "at 1 step-loss 1 alpha 4294967297",
            1,
            "4294967297 is too large",
        ),
        ("at 1 step-loss 1 alpha 4294967296", 1, "too large"),
        (
            "at 1 step-loss 1 alpha 18446744073709551616",
            1,
            "not a whole number",
        ),
        ("at 1 trigger-delay 1 18446744073709551615", 1, "too large"),
        ("on 2+18446744073709551615 power-off grid", 1, "delay"),
    ] {
        let e = gateway_sim::parse_script(bad).unwrap_err();
        assert_eq!(e.line, line, "{bad}");
        assert!(e.message.contains(word), "{bad}: {e}");
    }
    let max = gateway_sim::parse_script("at 1 step-loss 1 alpha 4294967295").unwrap();
    assert_eq!(
        max[0].1,
        Fault::StepLoss {
            fpu: 1,
            arm: 0,
            every: u32::MAX
        }
    );
}

#[test]
fn faults_naming_missing_fpus_or_gateways_change_nothing() {
    let mut g = Grid::new(grid::moons_like().central(3), GridConfig::default()).unwrap();
    for f in [
        Fault::PowerOff(Scope::Fpu(99)),
        Fault::PowerOff(Scope::Gateway(2)),
        Fault::StuckMotor {
            fpu: 1,
            arm: 7,
            on: true,
        },
        Fault::ForceContact {
            a: 0,
            b: 40,
            on: true,
        },
        Fault::FrameLoss {
            bus: 14,
            probability: 1.0,
        },
        Fault::TcpDisconnect { gateway: 5 },
    ] {
        g.apply(f);
    }
    assert!(g.nodes.iter().all(|n| n.firmware.is_some()));
    assert!(g.disconnects.is_empty());
}

#[test]
fn diagnostic_queries_are_answered() {
    let mut g = Grid::new(grid::moons_like().central(2), GridConfig::default()).unwrap();
    let mut out = heapless::Vec::new();
    fpu_firmware::ethercan::encode(&[0xC0, 0, 0], &mut out).unwrap();
    g.client_send(0, &out);
    let bytes = g.client_take(0);
    let mut d = fpu_firmware::ethercan::Decoder::new();
    let msgs: Vec<Vec<u8>> = bytes
        .iter()
        .filter_map(|&b| d.push(b))
        .map(|m| m.to_vec())
        .collect();
    assert_eq!(msgs, [vec![0xC0, 0, 0, 1, 1]]);
}

/// Issue 16, fix 2: a fault that cannot happen on the grid is refused when the script is
/// read, with its line and why — not skipped in silence when its time comes.
#[test]
fn fault_scripts_naming_faults_that_cannot_happen_are_refused_with_the_line() {
    let layout = grid::moons_like();
    let sg = gateway_sim::ScriptGrid::of(&layout, 3);
    let neighbours = focal_plane::neighbours::Neighbours::of(&layout);
    let (a, b) = neighbours.pairs().next().unwrap();
    let ok = format!("at 10 contact {a} {b}\nat 20 release {a} {b}\nat 0 broken-trigger 2\n");
    assert_eq!(gateway_sim::parse_script_for(&ok, &sg).unwrap().len(), 3);
    let n = layout.units.len();
    for (bad, line, word) in [
        ("# c\nat 10 contact 0 1050".to_string(), 2, "not neighbours"),
        ("at 10 release 7 7".to_string(), 1, "itself"),
        (format!("\n\nat 10 contact 0 {n}"), 3, "does not exist"),
        (format!("at 1 power-off fpu {n}"), 1, "does not exist"),
        (format!("at 1 stuck {} beta", n + 5), 1, "does not exist"),
        ("at 1 power-off bus 1 7".to_string(), 1, "bus 7"),
        ("at 1 power-off gateway 3".to_string(), 1, "gateway 3"),
        ("at 1 frame-loss 15 0.5".to_string(), 1, "bus 15"),
        ("at 1 broken-trigger 0".to_string(), 1, "SYNC master"),
        ("at 1 trigger-delay 0 100".to_string(), 1, "SYNC master"),
        ("at 1 tcp-disconnect 4".to_string(), 1, "gateway 4"),
    ] {
        let e = gateway_sim::parse_script_for(&bad, &sg).unwrap_err();
        assert_eq!(e.line, line, "{bad}");
        assert!(e.message.contains(word), "{bad}: {e}");
    }
    // A small grid has three gateways too (with empty buses), so they may be named.
    let small = gateway_sim::ScriptGrid::of(&layout.central(10), 3);
    assert!(gateway_sim::parse_script_for("at 1 power-off gateway 2", &small).is_ok());
    let e = gateway_sim::parse_script_for("at 1 contact 0 20", &small).unwrap_err();
    assert!(e.message.contains("FPU 20 does not exist"), "{e}");
}
