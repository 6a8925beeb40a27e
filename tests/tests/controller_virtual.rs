//! The FPS controller (driver + status database + state machine + recovery) against the
//! simulator in virtual time: a night from a fresh database to a restart, the
//! verification gate, a collision recovered to SAFE, a gateway power failure mid-move
//! recovered through metrology, a second controller refused, counters set after a restart
//! far from the datum, a datum search that runs out of its travel, a waveform left
//! outside a move, an FPU restarted on its alpha switch, metrology that records only
//! what the camera vouches for, and a datum search refused that would run into a locked
//! neighbour.

mod common;

use std::sync::Arc;

use common::Sim;
use controller::control::{ControlError, Controller};
use controller::db::{DbError, StatusDb};
use controller::driver::{DriverError, UploadOptions};
use controller::fps::Operation;
use focal_plane::kinematics;
use gateway_sim::{Fault, Scope, Trigger};
use planner::instrument::{Instrument, Planner};
use planner::model::ranges::Ranges;
use planner::model::rules::Limits;
use planner::model::waveform::Move;
use planner::planners::recovery::Strategy;

fn instrument(n: usize) -> Arc<Instrument> {
    Arc::new(Instrument::of(focal_plane::grid::moons_like().central(n)).unwrap())
}

async fn started(sim: &mut Sim, inst: &Arc<Instrument>, dir: &std::path::Path) -> Controller {
    let driver = sim.connect().await;
    let db = StatusDb::open(dir).unwrap();
    Controller::start(driver, db, inst.clone()).await.unwrap().0
}

/// A controller on a fresh database, measured and initialised.
async fn initialised(sim: &mut Sim, inst: &Arc<Instrument>, dir: &std::path::Path) -> Controller {
    let mut c = started(sim, inst, dir).await;
    c.measure(&sim.metrology()).await.unwrap();
    c.initialise().await.unwrap();
    c
}

#[tokio::test(start_paused = true)]
async fn a_night_from_a_fresh_database_to_a_restart() {
    let inst = instrument(37);
    let mut sim = Sim::new(inst.layout.clone(), vec![]);
    let dir = tempfile::tempdir().unwrap();
    let driver = sim.connect().await;
    let db = StatusDb::open(dir.path()).unwrap();
    let (mut c, report) = Controller::start(driver, db, inst.clone()).await.unwrap();
    assert_eq!(
        report.new.len(),
        37,
        "a fresh database knows nobody: {report:?}"
    );
    assert!(!c.status().known);
    match c.datum().await {
        Err(ControlError::Refused(r)) => {
            assert_eq!((r.operation, r.needs), (Operation::Datum, "KNOWN"))
        }
        other => panic!("{other:?}"),
    }
    let m = c.measure(&sim.metrology()).await.unwrap();
    assert_eq!(m.restored.len(), 37);
    assert!(c.status().known && c.status().safe && !c.status().initialised);
    c.initialise().await.unwrap();
    assert!(c.status().initialised);

    let set = inst.targets(None, 20.0, 3).unwrap();
    let problem = inst.problem(&set);
    let plan = inst.plan(&problem, Planner::Scrooge, 3).unwrap();
    assert!(plan.reached() > 20, "{} reached", plan.reached());
    let report = c.move_to(&plan.mv, "observation").await.unwrap();
    assert_eq!(report.fpus, 37);
    // Every FPU sits where the plan ends, and metrology agrees with the counts.
    let net = plan.mv.net();
    let planned: Vec<[i32; 2]> = (problem.start.iter().zip(&net))
        .map(|(s, d)| [s[0] + d[0], s[1] + d[1]])
        .collect();
    assert_eq!(c.positions(), planned);
    let check = c.measure(&sim.metrology()).await.unwrap();
    assert!(
        check.corrected.is_empty() && check.restored.is_empty(),
        "{check:?}"
    );
    assert!(c.status().can_reverse);
    c.reverse().await.unwrap();
    assert!(c.positions().iter().all(|p| *p == [0, 0]));
    let journal = c.journal.clone();
    assert!(
        journal.iter().any(|l| l.contains("envelope")),
        "{journal:?}"
    );
    c.shutdown().await.unwrap();

    // Restart on the same database: everybody known, nothing lost.
    let driver = sim.connect().await;
    let db = StatusDb::open(dir.path()).unwrap();
    let (c, report) = Controller::start(driver, db, inst.clone()).await.unwrap();
    assert!(report.all_known(), "{report:?}");
    assert!(
        c.status().known && c.status().initialised,
        "{:?} {:?}",
        c.status(),
        c.driver
            .core
            .fpus
            .iter()
            .map(|m| (m.state, m.status.referenced()))
            .collect::<Vec<_>>()
    );
    let moved = (0..37)
        .find(|&f| plan.mv.waveforms[f].iter().any(|s| *s != [0, 0]))
        .unwrap();
    let r = c.db.get(&c.serials[moved]).unwrap().unwrap();
    assert_eq!((r.counters.moves, r.counters.datums), (2, 1), "{r:?}");
    assert!(r.counters.steps[0] > 0);
    let log = c.db.health_log(&c.serials[moved]).unwrap();
    assert!(log.iter().any(|e| e.event == "restored by metrology"));
    assert!(log.iter().any(|e| e.event == "datum"));
}

#[tokio::test(start_paused = true)]
async fn an_unverified_motion_is_refused_unless_overridden_and_a_second_controller_is_refused() {
    let inst = instrument(7);
    let mut sim = Sim::new(inst.layout.clone(), vec![]);
    let dir = tempfile::tempdir().unwrap();
    let mut c = initialised(&mut sim, &inst, dir.path()).await;
    // FPU 0 alone turned past its alpha travel limit (159°).
    // A locked FPU is a fixed obstacle: a move of it is refused.
    c.driver.lock(3).await.unwrap();
    c.knowledge[3].fixed = true;
    let mut t = c.positions();
    t[3] = [1_000, 0];
    let mv = Move::direct(&c.positions(), &t, &Limits::default());
    assert!(matches!(
        c.move_to(&mv, "locked").await,
        Err(ControlError::FixedWouldMove(3))
    ));
    // FPU 0 alone turned past its beta travel limit (150°).
    let mut target = vec![[0, 0]; 7];
    target[0] = [0, kinematics::beta_steps(152.0)];
    let mv = Move::direct(&[[0, 0]; 7], &target, &Limits::default());
    // (Named by its layout id, as every refusal a person reads.)
    let first = format!("FPU {} ", c.instrument.layout.units[0].id);
    match c.move_to(&mv, "too far").await {
        Err(ControlError::Unverified(why)) => assert!(why.contains(&first), "{why}"),
        other => panic!("{other:?}"),
    }
    assert!(c.positions().iter().all(|p| *p == [0, 0]), "nothing moved");
    // The override runs it, logged — and the hardware protection (the collision circuit
    // also fires beyond the beta range) stops the arm: why verification matters.
    c.engineering_override = true;
    match c.move_to(&mv, "too far").await {
        Err(ControlError::Driver(DriverError::Collision(v))) => assert_eq!(v, [0]),
        other => panic!("{other:?}"),
    }
    assert!(c.journal.iter().any(|l| l.contains("engineering override")));
    let p = c.positions()[0];
    assert!(
        p[1] > kinematics::beta_steps(149.0),
        "moved up to the limit: {p:?}"
    );
    c.engineering_override = false;
    // The database belongs to this controller.
    match StatusDb::open(dir.path()) {
        Err(DbError::Locked(_)) => {}
        other => panic!("{:?}", other.map(|_| ())),
    }
}

#[tokio::test(start_paused = true)]
async fn a_collision_mid_move_is_freed_and_recovered_to_safe() {
    let inst = instrument(7);
    let mut sim = Sim::new(inst.layout.clone(), vec![]);
    let dir = tempfile::tempdir().unwrap();
    let mut c = initialised(&mut sim, &inst, dir.path()).await;
    // The contact closes 1.5 s in (the move starts after an upload of ~0.3 s).
    let now = sim.grid.lock().unwrap().now;
    sim.grid.lock().unwrap().schedule_fault(
        Trigger::At(now + 1_800 * 10_000),
        Fault::ForceContact {
            a: 0,
            b: 1,
            on: true,
        },
    );
    let delta = [4_000, kinematics::beta_steps(60.0)];
    match c.calibrate(delta).await {
        // Only the pair: the contact halted the move, so no neighbour drove on into it.
        Err(ControlError::Driver(DriverError::Collision(v))) => assert_eq!(v, vec![0, 1]),
        other => panic!("{other:?}"),
    }
    assert!(
        c.journal
            .iter()
            .any(|l| l.contains("a contact stopped an FPU: the 5 FPUs still moving aborted")),
        "{:?}",
        c.journal
    );
    // The five were enabled again at once, where they stopped, and known there.
    for f in 2..7 {
        assert_eq!(
            c.driver.core.fpus[f].state,
            fpu_firmware::wire::FpuState::Resting,
            "FPU {f}"
        );
        assert!(!c.knowledge[f].unknown, "FPU {f}");
    }
    assert_eq!(sim.grid.lock().unwrap().world.contacts.len(), 1);
    let r = c.db.get(&c.serials[0]).unwrap().unwrap();
    assert_eq!(r.counters.collisions, 1);
    assert_eq!(
        c.driver.core.fpus[0].state,
        fpu_firmware::wire::FpuState::ObstacleError
    );
    // While the circuit stays closed, the free commands cannot clear it.
    sim.fault(Fault::ForceContact {
        a: 0,
        b: 1,
        on: false,
    });
    let report = c.recover(Strategy::Safe).await.unwrap();
    let freed: Vec<usize> = report.freed.iter().map(|f| f.0).collect();
    assert!(freed.starts_with(&[0, 1]), "{freed:?}");
    assert!(report.moves >= 1 && report.safe, "{report:?}");
    assert!(c.status().safe);
    match c.datum().await {
        Err(ControlError::TooFarForDatum { .. }) => {}
        other => panic!("{other:?}"),
    }
    c.initialise().await.unwrap();
    assert!(c.status().initialised);
    assert!(c.positions().iter().all(|p| *p == [0, 0]));
    let r = c.db.get(&c.serials[0]).unwrap().unwrap();
    assert_eq!(r.retries, [[0; 2]; 2], "a datum resets the free counters");
}

#[tokio::test(start_paused = true)]
async fn power_failure_of_one_gateway_mid_move_unknown_metrology_known_safe() {
    // 450 FPUs: 380 on gateway 0, 70 on gateway 1.
    let inst = instrument(450);
    let mut sim = Sim::new(inst.layout.clone(), vec![]);
    let dir = tempfile::tempdir().unwrap();
    let mut c = initialised(&mut sim, &inst, dir.path()).await;
    let now = sim.grid.lock().unwrap().now;
    // The move starts after the upload (~0.3 s) and lasts 3.5 s; power goes 1.5 s in.
    let ms = 10_000;
    sim.grid.lock().unwrap().schedule_fault(
        Trigger::At(now + 1_500 * ms),
        Fault::PowerOff(Scope::Gateway(1)),
    );
    sim.grid.lock().unwrap().schedule_fault(
        Trigger::At(now + 3_000 * ms),
        Fault::PowerOn(Scope::Gateway(1)),
    );
    let delta = [6_000, kinematics::beta_steps(50.0)];
    let got = c.calibrate(delta).await;
    let on_gw1: Vec<usize> = (380..450).collect();
    match got {
        Err(ControlError::Driver(DriverError::Timeout(v))) => assert_eq!(v, on_gw1),
        other => panic!("{other:?}"),
    }
    assert!(!c.status().known);
    assert!(on_gw1.iter().all(|&f| c.knowledge[f].unknown));
    assert!((0..380).all(|f| !c.knowledge[f].unknown && c.positions()[f] == delta));
    match c.recover(Strategy::Safe).await {
        Err(ControlError::Refused(r)) => assert_eq!(r.needs, "KNOWN"),
        other => panic!("{other:?}"),
    }
    let m = c.measure(&sim.metrology()).await.unwrap();
    assert_eq!(m.restored, on_gw1);
    assert!(c.status().known && !c.status().safe);
    // Each restored FPU was caught part way along its path.
    for &f in &on_gw1 {
        let p = c.positions()[f];
        assert!(p[0] > 0 && p[0] < delta[0], "FPU {f} at {p:?}");
    }
    let report = c.initialise().await.unwrap();
    assert!(report.moves >= 1);
    assert!(c.status().initialised && c.status().safe);
    assert!(c.positions().iter().all(|p| *p == [0, 0]));
    assert!(sim.grid.lock().unwrap().world.contacts.is_empty());
}

/// Per-FPU limits recorded in the status database are the ranges the controller plans and
/// verifies in: an FPU whose alpha range an engineer narrowed cannot be sent past it.
#[tokio::test(start_paused = true)]
async fn per_fpu_limits_of_the_database_bound_plans_and_moves() {
    let inst = instrument(7);
    let mut sim = Sim::new(inst.layout.clone(), vec![]);
    let dir = tempfile::tempdir().unwrap();
    let c = initialised(&mut sim, &inst, dir.path()).await;
    assert_eq!(c.instrument.ranges, Ranges::Driver);
    let serial = c.serials[3].clone();
    let mut r = c.db.get(&serial).unwrap().unwrap();
    r.alpha_limits = (-180.2, -90.0);
    c.db.put(&[r]).unwrap();
    c.shutdown().await.unwrap();

    let mut c = started(&mut sim, &inst, dir.path()).await;
    assert!(matches!(c.instrument.ranges, Ranges::PerFpu(_)));
    assert_eq!(
        c.instrument.verifier.arms()[3].alpha_limits,
        (-180.0, -90.0),
        "narrowed within the layout's limits"
    );
    assert_eq!(
        c.instrument.verifier.arms()[2].alpha_limits,
        (-180.0, 159.0)
    );
    // FPU 3 to alpha −60°: refused by the gate; the same turn of FPU 2 runs.
    let mut to = c.positions();
    to[3][0] = kinematics::alpha_steps(-60.0);
    let mv = Move::direct(&c.positions(), &to, &Limits::default());
    match c.move_to(&mv, "past the recorded limit").await {
        Err(ControlError::Unverified(why)) => assert!(why.contains("limit"), "{why}"),
        other => panic!("{other:?}"),
    }
    let mut to = c.positions();
    to[2][0] = kinematics::alpha_steps(-60.0);
    let mv = Move::direct(&c.positions(), &to, &Limits::default());
    c.move_to(&mv, "within the limits").await.unwrap();
}

/// Model separation (mm) of FPUs `a` and `b` at step counts `p`.
fn separation(inst: &Instrument, p: &[[i32; 2]], a: usize, b: usize) -> f64 {
    let g = &inst.geometry;
    let placed = |i: usize| g.placed(i, [p[i][0] as f64, p[i][1] as f64]);
    focal_plane::contact::distance(&g.zones, &placed(a), &placed(b))
}

#[tokio::test(start_paused = true)]
async fn a_pair_left_nearly_touching_is_parted_before_recovery_plans() {
    // A move may end two FPUs a few hundredths of a millimetre apart (a cut-short move
    // does): no circuit is closed, the free commands cannot help, and the planners'
    // conservative engine cannot start that close. Recovery parts them with a small
    // verified move first.
    let inst = instrument(7);
    let (a, b) = (0, inst.geometry.reach[0][0]);
    // Both turned out towards each other; a's beta bisected to 0.005..0.045 mm from b,
    // where the direct move from the datum verifies.
    let mut found = None;
    'search: for b_at in [
        [20_000, 6_000],
        [20_000, -6_000],
        [10_000, 9_000],
        [30_000, 9_000],
    ] {
        for alpha in (2_000..38_000).step_by(1_000) {
            for sign in [1, -1] {
                let config = |beta: i32| {
                    let mut p = vec![[0, 0]; 7];
                    p[b] = b_at;
                    p[a] = [alpha, sign * beta];
                    p
                };
                let apart = |beta: i32| separation(&inst, &config(beta), a, b);
                if apart(0) < 0.045 {
                    continue;
                }
                let Some(mut hi) = (0..11_000).step_by(100).find(|&beta| apart(beta) < 0.045)
                else {
                    continue;
                };
                let mut lo = hi - 100;
                while hi - lo > 1 {
                    let mid = (lo + hi) / 2;
                    if apart(mid) < 0.045 {
                        hi = mid
                    } else {
                        lo = mid
                    }
                }
                let d = apart(hi);
                let end = config(hi);
                let mv = Move::direct(&[[0, 0]; 7], &end, &Limits::default());
                if d > 0.005 && inst.verifier.verify(&[[0, 0]; 7], &mv).ok() {
                    found = Some(end);
                    break 'search;
                }
            }
        }
    }
    let end = found.expect("a configuration 0.005..0.045 mm from the neighbour");
    let mut sim = Sim::new(inst.layout.clone(), vec![]);
    let dir = tempfile::tempdir().unwrap();
    let mut c = initialised(&mut sim, &inst, dir.path()).await;
    let start = c.positions();
    let mv = Move::direct(&start, &end, &Limits::default());
    c.move_to(&mv, "near contact").await.unwrap();
    assert_eq!(c.positions(), end);
    assert!(c.driver.core.fpus.iter().all(|m| !m.status.collision()));
    // The controller that ran the move would play it backwards; one started after it
    // ended holds no move to retrace, and the pair is parted.
    c.shutdown().await.unwrap();
    let mut c = started(&mut sim, &inst, dir.path()).await;
    let report = c.recover(Strategy::Safe).await.unwrap();
    assert_eq!(report.parted, 1, "{report:?}");
    assert!(report.safe, "{report:?}");
    assert!(
        c.journal.iter().any(|l| l.starts_with("parting move 1:")),
        "{:?}",
        c.journal
    );
    assert!(separation(&inst, &c.positions(), a, b) >= 0.045);
    c.initialise().await.unwrap();
    assert!(c.status().initialised);
}

/// An FPU that restarts far from its datum counts from zero there: its counters (alpha
/// −10000..55535 on the wire) cannot report the way back. Metrology sets them to the
/// measured position, and the way home is no longer refused.
#[tokio::test(start_paused = true)]
async fn a_restart_far_from_the_datum_gets_its_counters_set_and_goes_home() {
    let inst = instrument(7);
    let mut sim = Sim::new(inst.layout.clone(), vec![]);
    let dir = tempfile::tempdir().unwrap();
    let mut c = initialised(&mut sim, &inst, dir.path()).await;
    let far = [kinematics::alpha_steps(120.0), 0];
    c.calibrate(far).await.unwrap();
    sim.fault(Fault::PowerOff(Scope::Fpu(0)));
    sim.fault(Fault::PowerOn(Scope::Fpu(0)));
    let m = c.measure(&sim.metrology()).await.unwrap();
    let fixed: Vec<usize> = m
        .restored
        .iter()
        .copied()
        .chain(m.corrected.iter().map(|c| c.0))
        .collect();
    assert_eq!(fixed, vec![0]);
    let p = c.positions()[0];
    assert!((p[0] - far[0]).abs() < 200, "FPU 0 measured at {p:?}");
    assert_eq!(c.knowledge[0].offset, [0, 0]);
    assert_eq!(
        c.driver.core.fpus[0].steps, p,
        "the counters hold the position"
    );
    c.initialise().await.unwrap();
    assert!(c.status().initialised && c.status().known);
    assert!(c.positions().iter().all(|p| *p == [0, 0]));
    let truth = sim.grid.lock().unwrap().nodes[0].physical.angles();
    assert!(
        (truth.alpha - kinematics::ALPHA_DATUM_DEG).abs() < 0.1,
        "{truth:?}"
    );
}

/// A datum search that runs out of its travel has shown that the FPU was not where it
/// was believed (here its alpha motor is stuck, so the move before counted steps it never
/// made): the FPU is UNKNOWN, not left at the datum or at its counts.
#[tokio::test(start_paused = true)]
async fn a_datum_search_that_times_out_leaves_its_fpu_unknown() {
    let inst = instrument(7);
    let mut sim = Sim::new(inst.layout.clone(), vec![]);
    let dir = tempfile::tempdir().unwrap();
    let mut c = initialised(&mut sim, &inst, dir.path()).await;
    c.calibrate([kinematics::alpha_steps(-120.0), 0])
        .await
        .unwrap();
    sim.fault(Fault::StuckMotor {
        fpu: 0,
        arm: 0,
        on: true,
    });
    c.calibrate([-kinematics::alpha_steps(-120.0), 0])
        .await
        .unwrap();
    // Believed at the datum, truly at −120°.
    assert_eq!(c.positions()[0], [0, 0]);
    match c.initialise().await {
        Err(ControlError::Driver(DriverError::DatumTimeout(v))) => assert_eq!(v, vec![0]),
        other => panic!("{other:?}"),
    }
    assert!(c.knowledge[0].unknown);
    assert!((1..7).all(|f| !c.knowledge[f].unknown));
    sim.fault(Fault::StuckMotor {
        fpu: 0,
        arm: 0,
        on: false,
    });
    let m = c.measure(&sim.metrology()).await.unwrap();
    assert_eq!(m.restored, vec![0]);
    let p = c.positions()[0];
    assert!(
        (p[0] - kinematics::alpha_steps(-120.0)).abs() < 200,
        "{p:?}"
    );
    c.initialise().await.unwrap();
    assert!(c.status().initialised && c.status().known);
}

/// A SYNC starts every FPU holding a loaded waveform. An FPU silent when a controller
/// starts may hold one of its predecessor's: before a SYNC it is asked and its waveform
/// discarded, and while it does not answer the movers are started one by one.
#[tokio::test(start_paused = true)]
async fn a_waveform_left_outside_a_move_is_discarded_or_kept_out_of_the_sync() {
    let inst = instrument(80);
    let mut sim = Sim::new(inst.layout.clone(), vec![]);
    let dir = tempfile::tempdir().unwrap();
    let (x, bus) = {
        let g = sim.grid.lock().unwrap();
        let first = &g.nodes[0];
        let n = g
            .nodes
            .iter()
            .find(|n| (n.gateway, n.bus) != (first.gateway, first.bus))
            .expect("FPUs on two buses");
        (n.index, n.gateway * 5 + n.bus)
    };
    let on_bus: Vec<usize> = {
        let g = sim.grid.lock().unwrap();
        let b = (g.nodes[x].gateway, g.nodes[x].bus);
        g.nodes
            .iter()
            .filter(|n| (n.gateway, n.bus) == b)
            .map(|n| n.index)
            .collect()
    };
    {
        // A predecessor loaded FPU x and went before executing it.
        let mut a = initialised(&mut sim, &inst, dir.path()).await;
        let waveform = vec![[40, 0], [80, 0], [80, 0], [40, 0]];
        a.driver
            .config_motion(&[(x, waveform)], UploadOptions::default())
            .await
            .unwrap();
    }
    let truth = |sim: &Sim, f: usize| sim.grid.lock().unwrap().nodes[f].physical.steps;
    let x_before = truth(&sim, x);
    let moved_before = truth(&sim, 0);
    sim.fault(Fault::FrameLoss {
        bus,
        probability: 1.0,
    });
    let mut b = started(&mut sim, &inst, dir.path()).await;
    assert!(on_bus.iter().all(|&f| b.knowledge[f].fixed));
    // Heard once (the driver moves nothing while an FPU's state is unknown), then
    // silent again: the movers start one by one.
    sim.fault(Fault::FrameLoss {
        bus,
        probability: 0.0,
    });
    b.driver.ping(&[]).await.unwrap();
    assert_eq!(
        b.driver.core.fpus[x].state,
        fpu_firmware::wire::FpuState::ReadyForward
    );
    sim.fault(Fault::FrameLoss {
        bus,
        probability: 1.0,
    });
    if let Err(e) = b.calibrate([300, 0]).await {
        panic!("{e:?}: {:#?}", b.journal);
    }
    assert!(
        b.journal.iter().any(|l| l.contains("started one by one")),
        "{:#?}",
        b.journal
    );
    assert_eq!(truth(&sim, x), x_before);
    assert_eq!(truth(&sim, 0)[0], moved_before[0] + 300);
    // It answers again: its waveform is discarded, and the next move goes by SYNC.
    sim.fault(Fault::FrameLoss {
        bus,
        probability: 0.0,
    });
    b.calibrate([-300, 0]).await.unwrap();
    assert!(
        b.journal
            .iter()
            .any(|l| l.contains("outside the move discarded")),
        "{:#?}",
        b.journal
    );
    assert_eq!(truth(&sim, x), x_before);
    assert_eq!(
        sim.grid.lock().unwrap().nodes[x]
            .firmware
            .as_ref()
            .unwrap()
            .state(),
        fpu_firmware::wire::FpuState::Resting
    );
    assert_eq!(truth(&sim, 0), moved_before);
}

/// Power cut while a datum search backs out of the alpha switch leaves the arm in the
/// switch band, where FIND_DATUM is refused: the FPU is freed off the switch first (a
/// breach provoked by a step off it, then FREE_ALPHA_LIMIT_BREACH), and the datum found.
#[tokio::test(start_paused = true)]
async fn an_fpu_restarted_on_its_alpha_switch_is_freed_and_datumed() {
    let inst = instrument(7);
    let mut sim = Sim::new(inst.layout.clone(), vec![]);
    let dir = tempfile::tempdir().unwrap();
    let mut c = initialised(&mut sim, &inst, dir.path()).await;
    {
        let mut g = sim.grid.lock().unwrap();
        let switches = g.config.switches;
        let in_band = focal_plane::kinematics::ArmAngles {
            alpha: kinematics::ALPHA_DATUM_DEG - 0.9,
            beta: 0.0,
        };
        g.nodes[0].physical = gateway_sim::node::Physical::at(in_band, &switches);
    }
    sim.fault(Fault::PowerOff(Scope::Fpu(0)));
    sim.fault(Fault::PowerOn(Scope::Fpu(0)));
    // Seen a hair beyond the travel's end, which metrology takes for noise: it is at
    // the datum for the controller, and on the switch.
    c.measure(&sim.metrology()).await.unwrap();
    if let Err(e) = c.initialise().await {
        panic!("{e:?}: {:#?}", c.journal);
    }
    assert!(
        c.journal.iter().any(|l| l.contains("alpha limit switch")),
        "{:#?}",
        c.journal
    );
    assert!(c.status().initialised && c.status().known);
    let truth = sim.grid.lock().unwrap().nodes[0].physical.angles();
    assert!(
        (truth.alpha - kinematics::ALPHA_DATUM_DEG).abs() < 0.1,
        "{truth:?}"
    );
}

/// Steps lost below the camera's resolution: metrology agrees with the counts, so the
/// record must claim no more than the camera vouches for, and it holds the true angles.
/// Metrology without a connection to the grid has no counts to go by: an error.
#[tokio::test(start_paused = true)]
async fn metrology_records_what_the_camera_vouches_for_and_needs_the_grid() {
    let inst = instrument(7);
    let mut sim = Sim::new(inst.layout.clone(), vec![]);
    let dir = tempfile::tempdir().unwrap();
    let mut c = initialised(&mut sim, &inst, dir.path()).await;
    // One alpha step in 50 lost over 15°: 0.3° short, folded at beta 0 (the alpha
    // arm's lever short), so the fibre stays within the agreement distance.
    sim.fault(Fault::StepLoss {
        fpu: 0,
        arm: 0,
        every: 50,
    });
    c.calibrate([kinematics::turn_steps(15.0, 0.0)[0], 0])
        .await
        .unwrap();
    sim.fault(Fault::StepLoss {
        fpu: 0,
        arm: 0,
        every: 0,
    });
    let truth = sim.grid.lock().unwrap().nodes[0].physical.angles();
    let record = c.db.get(&c.serials[0]).unwrap().unwrap();
    assert!(
        !record.alpha.contains(truth.alpha, 0.0),
        "the counts overstate the move: {record:?} vs {truth:?}"
    );
    let m = c.measure(&sim.metrology()).await.unwrap();
    let record = c.db.get(&c.serials[0]).unwrap().unwrap();
    assert!(m.corrected.is_empty(), "the camera saw it: {m:?}");
    assert!(
        record.alpha.contains(truth.alpha, 0.0) && record.beta.contains(truth.beta, 0.0),
        "not widened to the truth: {record:?} vs {truth:?}"
    );
    assert!(c.knowledge[0].spread[0] > 0);
    // FPUs whose counts were exact are within their record too.
    for f in 1..7 {
        let t = sim.grid.lock().unwrap().nodes[f].physical.angles();
        let r = c.db.get(&c.serials[f]).unwrap().unwrap();
        assert!(
            r.alpha.contains(t.alpha, 0.0) && r.beta.contains(t.beta, 0.0),
            "FPU {f}"
        );
    }
    // The next datum needs no camera: the spread goes with it.
    c.initialise().await.unwrap();
    assert_eq!(c.knowledge[0].spread, [0, 0]);

    sim.fault(Fault::TcpDisconnect { gateway: 0 });
    match c.measure(&sim.metrology()).await {
        Err(ControlError::Driver(DriverError::NoConnection { gateway: 0, .. })) => {}
        other => panic!("metrology without the grid: {other:?}"),
    }
}

/// Poses turned out at each of `betas`, alpha every 5° of the turn.
fn turned_out(betas: &[f64]) -> impl Iterator<Item = [i32; 2]> + '_ {
    (0..72).flat_map(move |k| {
        betas.iter().map(move |&beta| {
            [
                kinematics::alpha_steps(-180.0 + 5.0 * k as f64),
                kinematics::beta_steps(beta),
            ]
        })
    })
}

/// A neighbour locked while turned out over an FPU's patrol area: the FPU's datum search
/// (both arms stepping together to the switches) would run into it, and no search is
/// sent; back in service, the neighbour is folded and the datum found.
#[tokio::test(start_paused = true)]
async fn a_datum_search_that_would_run_into_a_locked_neighbour_is_refused() {
    let inst = instrument(7);
    let g = &inst.geometry;
    let (a, b) = (0, inst.geometry.reach[0][0]);
    let apart =
        |pa: [i32; 2], pb: [i32; 2]| planner::planners::recovery::separation(g, a, pa, b, pb);
    // The way a search takes, sampled every 4 steps of both arms.
    let way = |from: [i32; 2]| {
        let n = from[0].abs().max(from[1].abs()) / 4 + 1;
        (0..=n).map(move |k| {
            let left = |v: i32| v.signum() * (v.abs() - 4 * k).max(0);
            [left(from[0]), left(from[1])]
        })
    };
    // `a` near the datum with its beta out (within the search's reach and SAFE), `b`
    // turned out over the arc `a`'s beta sweeps as it folds.
    let configs = turned_out(&[150.0, 120.0, 90.0, 60.0])
        .flat_map(|pb| [20.0, 15.0, -15.0].map(|ab| ([200, kinematics::beta_steps(ab)], pb)));
    let (pa, pb) = configs
        .filter(|&(pa, pb)| apart(pa, pb) > 0.3)
        .find(|&(pa, pb)| way(pa).any(|p| apart(p, pb) <= 0.0))
        .expect("a neighbour's pose over the arc of a folding beta");
    let mut sim = Sim::new(inst.layout.clone(), vec![]);
    let dir = tempfile::tempdir().unwrap();
    let mut c = initialised(&mut sim, &inst, dir.path()).await;
    // First `a` out, then `b` over it (each move verified).
    let mut end = c.positions();
    end[a] = pa;
    c.move_to(
        &Move::direct(&c.positions(), &end, &Limits::default()),
        "a out",
    )
    .await
    .unwrap();
    end[b] = pb;
    c.move_to(
        &Move::direct(&c.positions(), &end, &Limits::default()),
        "b over a",
    )
    .await
    .unwrap();
    c.lock(b).await.unwrap();
    assert!(
        c.status().movers.safe,
        "b is fixed, the others SAFE: {end:?}"
    );
    assert!(
        !c.status().safe,
        "the grid is not: b stands over a, unfolded"
    );
    match c.datum().await {
        Err(ControlError::DatumBlocked(blocked)) => {
            assert_eq!((blocked.fpu, blocked.obstacle), (a, b));
            let text = ControlError::DatumBlocked(blocked).to_string();
            assert!(
                text.contains(&format!("FPU {a} would run into FPU {b}")),
                "{text}"
            );
        }
        other => panic!("the search runs into the locked neighbour: {other:?}"),
    }
    assert_eq!(c.positions(), end, "nothing moved");
    assert_eq!(sim.grid.lock().unwrap().world.touching().count(), 0);
    // The way out the error names: the neighbour back in service (`fps fpu … unlock`,
    // with no controller running), folded by recovery, then the datum.
    c.shutdown().await.unwrap();
    let mut engineer = sim.reconnect().await;
    engineer.ping(&[]).await.unwrap();
    engineer.unlock(b).await.unwrap();
    drop(engineer);
    let mut c = started(&mut sim, &inst, dir.path()).await;
    assert!(!c.fixed()[b]);
    let report = c.recover(Strategy::Safe).await.unwrap();
    assert!(report.moves >= 1 && report.safe, "{report:?}");
    c.initialise().await.unwrap();
    assert!(c.status().initialised);
    assert_eq!(sim.grid.lock().unwrap().world.touching().count(), 0);
}

/// Seed 320875: a controller started on a dark grid holds every FPU silent, so fixed; the
/// grid's power came back, and its datum, with no working FPU, went to the whole grid
/// (the driver's empty selection): FPUs left out by a move searched their datum from
/// there and collided. Nothing is sent now (an error: there is no FPU to datum), and
/// nothing moves.
#[tokio::test(start_paused = true)]
async fn a_datum_with_every_fpu_fixed_sends_nothing() {
    let inst = instrument(7);
    let mut sim = Sim::new(inst.layout.clone(), vec![]);
    let dir = tempfile::tempdir().unwrap();
    let mut c = initialised(&mut sim, &inst, dir.path()).await;
    c.calibrate([
        kinematics::turn_steps(40.0, 0.0)[0],
        kinematics::beta_steps(30.0),
    ])
    .await
    .unwrap();
    sim.fault(Fault::PowerOff(Scope::Grid));
    drop(c);
    let driver = sim.reconnect().await;
    let db = StatusDb::open(dir.path()).unwrap();
    let mut c = Controller::start(driver, db, inst.clone()).await.unwrap().0;
    assert!(
        c.fixed().iter().all(|&f| f),
        "every FPU silent at the start"
    );
    sim.fault(Fault::PowerOn(Scope::Grid));
    let before: Vec<_> = (0..7)
        .map(|f| sim.grid.lock().unwrap().nodes[f].physical.angles())
        .collect();
    match c.datum().await {
        Err(ControlError::Driver(DriverError::NoMovableFpus)) => {}
        other => panic!("a datum of no working FPU: {other:?}"),
    }
    assert!(
        c.journal.iter().any(|l| l.contains("no working FPU")),
        "{:#?}",
        c.journal
    );
    let after: Vec<_> = (0..7)
        .map(|f| sim.grid.lock().unwrap().nodes[f].physical.angles())
        .collect();
    assert_eq!(before, after, "no FPU searched its datum");
}

/// An FPU that lost power where a move left it, turned out over a neighbour's patrol
/// area, is silent to the next controller: its counts say nothing, and it was planned
/// round as if at its datum. It is now a fixed obstacle where the database last saw it,
/// and a move into it fails the verification.
#[tokio::test(start_paused = true)]
async fn a_silent_fpu_is_an_obstacle_where_it_was_last_seen() {
    let inst = instrument(7);
    let g = &inst.geometry;
    let (a, b) = (0, inst.geometry.reach[0][0]);
    let apart =
        |pa: [i32; 2], pb: [i32; 2]| planner::planners::recovery::separation(g, a, pa, b, pb);
    let datum = vec![[0, 0]; 7];
    let with = |pa: [i32; 2], pb: [i32; 2]| {
        let mut p = datum.clone();
        p[a] = pa;
        p[b] = pb;
        p
    };
    // `b` turned out, and a place of `a` overlapping it that `a` reaches by a move the
    // verifier passes while `b` stands at its datum.
    let (pb, pa) = turned_out(&[150.0, 120.0, 90.0])
        .filter(|&pb| {
            apart([0, 0], pb) > 0.3
                && inst
                    .verifier
                    .verify(
                        &datum,
                        &Move::direct(&datum, &with([0, 0], pb), &Limits::default()),
                    )
                    .ok()
        })
        .find_map(|pb| {
            (0..36)
                .flat_map(|k| {
                    [10.0, 40.0, 80.0].map(|beta| {
                        [
                            kinematics::alpha_steps(-180.0 + 10.0 * k as f64),
                            kinematics::beta_steps(beta),
                        ]
                    })
                })
                .find(|&pa| {
                    apart(pa, pb) <= 0.0
                        && inst
                            .verifier
                            .verify(
                                &datum,
                                &Move::direct(&datum, &with(pa, [0, 0]), &Limits::default()),
                            )
                            .ok()
                })
                .map(|pa| (pb, pa))
        })
        .expect("a pose of b that a place of a overlaps");
    let mut sim = Sim::new(inst.layout.clone(), vec![]);
    let dir = tempfile::tempdir().unwrap();
    let mut c = initialised(&mut sim, &inst, dir.path()).await;
    c.move_to(
        &Move::direct(&datum, &with([0, 0], pb), &Limits::default()),
        "b out",
    )
    .await
    .unwrap();
    c.shutdown().await.unwrap();
    sim.fault(Fault::PowerOff(Scope::Fpu(b)));
    let driver = sim.reconnect().await;
    let db = StatusDb::open(dir.path()).unwrap();
    let (mut c, report) = Controller::start(driver, db, inst.clone()).await.unwrap();
    assert_eq!(report.silent, vec![b]);
    assert_eq!(c.positions()[b], pb, "where the database last saw it");
    assert!(
        c.journal
            .iter()
            .any(|l| l.contains("silent: a fixed obstacle where the database last saw it")),
        "{:#?}",
        c.journal
    );
    let start = c.positions();
    let mut end = start.clone();
    end[a] = pa;
    match c
        .move_to(&Move::direct(&start, &end, &Limits::default()), "into b")
        .await
    {
        Err(ControlError::Unverified(_)) => {}
        other => panic!("a move into the silent FPU: {other:?}"),
    }
    assert_eq!(sim.grid.lock().unwrap().world.touching().count(), 0);
}

/// An FPU whose power is cut mid-move, and then a new controller: the database last saw
/// it inside the move's envelope, so it may stand anywhere on that path. Its reach
/// neighbours are held still (no plan may move them) until metrology places it where the
/// camera sees it; then they are let go. Before, plans took it at its datum.
#[tokio::test(start_paused = true)]
async fn a_silent_fpu_cut_off_mid_move_holds_its_neighbours_until_metrology_places_it() {
    let inst = instrument(7);
    let u = 0;
    let neighbours = inst.geometry.reach[u].clone();
    assert!(!neighbours.is_empty());
    let mut sim = Sim::new(inst.layout.clone(), vec![]);
    let dir = tempfile::tempdir().unwrap();
    let mut c = initialised(&mut sim, &inst, dir.path()).await;
    let datum = vec![[0, 0]; 7];
    let mut out = datum.clone();
    out[u] = [kinematics::alpha_steps(0.0), kinematics::beta_steps(60.0)];
    let now = sim.grid.lock().unwrap().now;
    let ms = 10_000;
    sim.grid.lock().unwrap().schedule_fault(
        Trigger::At(now + 2_000 * ms),
        Fault::PowerOff(Scope::Fpu(u)),
    );
    let got = c
        .move_to(&Move::direct(&datum, &out, &Limits::default()), "u out")
        .await;
    assert!(got.is_err(), "the power cut ends the move: {got:?}");
    drop(c);
    let truth = sim.grid.lock().unwrap().nodes[u].physical.angles();
    assert!(
        truth.alpha > -170.0 && truth.alpha < -10.0,
        "stopped on its path: {truth:?}"
    );

    let driver = sim.reconnect().await;
    let db = StatusDb::open(dir.path()).unwrap();
    let (mut c, report) = Controller::start(driver, db, inst.clone()).await.unwrap();
    assert_eq!(report.silent, vec![u]);
    assert_eq!(c.unplaced(), vec![u]);
    let fixed = c.fixed();
    assert!(
        (0..7).all(|f| fixed[f] == (f == u || neighbours.contains(&f))),
        "{fixed:?}"
    );
    assert!(
        c.journal.iter().any(|l| l.contains("are held still")),
        "{:#?}",
        c.journal
    );
    assert!(
        c.status().movers.known,
        "held neighbours are out of the movers' flags"
    );
    assert!(
        !c.status().known,
        "but the silent FPU keeps the grid UNKNOWN"
    );
    // The campaign's tracking invariant sees a neighbour let go too early.
    let judged = |c: &Controller| {
        fps_app::scenario::invariants::tracking(c, &sim.grid.lock().unwrap(), "test")
            .into_iter()
            .map(|v| v.detail)
            .collect::<Vec<_>>()
    };
    assert_eq!(judged(&c), Vec::<String>::new());
    c.knowledge[neighbours[0]].held = false;
    assert!(
        judged(&c).iter().any(|d| d.contains("has no known place")),
        "{:?}",
        judged(&c)
    );
    c.knowledge[neighbours[0]].held = true;
    let start = c.positions();
    let mut end = start.clone();
    end[neighbours[0]][1] += kinematics::beta_steps(10.0);
    match c
        .move_to(
            &Move::direct(&start, &end, &Limits::default()),
            "a held one",
        )
        .await
    {
        Err(ControlError::FixedWouldMove(f)) => assert_eq!(f, neighbours[0]),
        other => panic!("a held neighbour moved: {other:?}"),
    }

    let m = c.measure(&sim.metrology()).await.unwrap();
    assert_eq!(m.placed, vec![u], "{m:?}");
    assert!(c.unplaced().is_empty());
    let fixed = c.fixed();
    assert!((0..7).all(|f| fixed[f] == (f == u)), "{fixed:?}");
    let placed = kinematics::angles_of_steps(c.positions()[u]);
    assert!(
        (placed.alpha - truth.alpha).abs() < 0.5 && (placed.beta - truth.beta).abs() < 0.5,
        "placed at {placed:?}, truly at {truth:?}"
    );
    assert!(
        c.journal.iter().any(|l| l.contains("silent FPUs placed")),
        "{:#?}",
        c.journal
    );
    assert_eq!(judged(&c), Vec::<String>::new());
    // An obstacle placed at the far end of a turn would be seen too.
    let placed_at = c.knowledge[u].last_seen;
    c.knowledge[u].last_seen = Some([kinematics::alpha_steps(truth.alpha + 180.0), 0]);
    assert!(
        judged(&c).iter().any(|d| d.contains("is an obstacle at")),
        "{:?}",
        judged(&c)
    );
    c.knowledge[u].last_seen = placed_at;
    assert_eq!(sim.grid.lock().unwrap().world.touching().count(), 0);
}

/// A CAN buffer overflow in one FPU while every FPU searches its datum: the driver fails
/// the whole call (spec: DE_FIRMWARE_CAN_BUFFER_OVERFLOW), although the searches went on.
/// The datum stands when every FPU is at its datum after all, and those that are not are
/// asked again; before, the datum failed and the campaign's run ended with no way
/// forward (seed 341670).
#[tokio::test(start_paused = true)]
async fn a_can_overflow_during_the_datum_does_not_undo_it() {
    let inst = instrument(7);
    let mut sim = Sim::new(inst.layout.clone(), vec![]);
    let dir = tempfile::tempdir().unwrap();
    let mut c = initialised(&mut sim, &inst, dir.path()).await;
    c.calibrate([250, 400]).await.unwrap();
    let now = sim.grid.lock().unwrap().now;
    let ms = 10_000;
    sim.grid
        .lock()
        .unwrap()
        .schedule_fault(Trigger::At(now + 100 * ms), Fault::CanOverflow { fpu: 3 });
    c.datum().await.unwrap();
    assert!(c.status().initialised && c.status().known);
    assert!(c.positions().iter().all(|p| *p == [0, 0]));
    assert!(
        c.journal
            .iter()
            .any(|l| l.contains("CAN buffer overflow") && l.contains("found its datum")),
        "{:#?}",
        c.journal
    );
    let g = sim.grid.lock().unwrap();
    assert!(
        g.nodes
            .iter()
            .all(|n| (n.physical.angles().alpha - kinematics::ALPHA_DATUM_DEG).abs() < 0.1),
        "every FPU truly at its datum"
    );
}
