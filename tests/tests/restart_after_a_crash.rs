//! A controller killed mid-move while one gateway is without power, and its successor
//! started on the same grid and database. Nothing closes the dead controller's links but
//! the dead controller itself (as when its process dies): its driver, dropped, must close
//! them at once. Before, a reader task kept each connection open until its gateway next
//! sent something — never, for the gateway without power — and the simulator went on
//! draining every gateway's replies into that dead link, so the successor heard no FPU:
//! every one was silent at its start, even those still running the move, and metrology
//! placed those where the camera caught them mid-move (`fps campaign --seed 9200026`).

mod common;

use std::sync::Arc;
use std::time::Duration;

use common::Sim;
use controller::control::Controller;
use controller::db::{StatusDb, TOLERANCE_DEG};
use controller::driver::DriverError;
use focal_plane::kinematics;
use fpu_firmware::wire::FpuState;
use gateway_sim::{Fault, Scope, Trigger};
use planner::instrument::Instrument;

/// FPUs on gateway 0 (the driver's CAN map: 5 buses of 76 FPUs per gateway).
const GATEWAY_0: usize = 380;

/// 381 FPUs: 380 on gateway 0, one (driver id 380) on gateway 1.
fn instrument() -> Arc<Instrument> {
    Arc::new(Instrument::of(focal_plane::grid::moons_like().central(GATEWAY_0 + 1)).unwrap())
}

#[tokio::test(start_paused = true)]
async fn a_dropped_driver_closes_its_links_so_its_successor_hears_every_powered_fpu() {
    let inst = instrument();
    let mut sim = Sim::new(inst.layout.clone(), vec![]);
    sim.fault(Fault::PowerOff(Scope::Gateway(1)));
    let mut first = sim.connect().await;
    match first.ping(&[]).await {
        Err(DriverError::Timeout(fpus)) => assert_eq!(fpus, vec![GATEWAY_0]),
        other => panic!("only the FPU of the dark gateway is silent: {other:?}"),
    }
    drop(first);
    // The successor connects beside the dead links (no one stops serving them).
    let mut next = sim.connect().await;
    match next.ping(&[]).await {
        Err(DriverError::Timeout(fpus)) => assert_eq!(
            fpus,
            vec![GATEWAY_0],
            "the replies of gateway 0 went to the dropped driver's link"
        ),
        other => panic!("only the FPU of the dark gateway is silent: {other:?}"),
    }
}

#[tokio::test(start_paused = true)]
async fn a_restart_after_a_crash_beside_a_dark_gateway_waits_for_the_fpus_still_moving() {
    let inst = instrument();
    let n = inst.layout.units.len();
    let mut sim = Sim::new(inst.layout.clone(), vec![]);
    let dir = tempfile::tempdir().unwrap();
    let mut c = {
        let driver = sim.connect().await;
        let db = StatusDb::open(dir.path()).unwrap();
        Controller::start(driver, db, inst.clone()).await.unwrap().0
    };
    c.measure(&sim.metrology()).await.unwrap();
    c.initialise().await.unwrap();
    // Gateway 1 loses power half a second into the motion; the controller dies 3 s into
    // the call (upload included), while gateway 0's FPUs still move.
    sim.grid.lock().unwrap().schedule_fault(
        Trigger::AfterReplyCode {
            code: 2,
            delay: 5_000_000,
        },
        Fault::PowerOff(Scope::Gateway(1)),
    );
    let turn = kinematics::turn_steps(120.0, 60.0);
    let crashed = tokio::time::timeout(Duration::from_millis(3000), c.calibrate(turn)).await;
    assert!(
        crashed.is_err(),
        "the move ended before the crash: {crashed:?}"
    );
    drop(c);
    let moving = |sim: &Sim| {
        let g = sim.grid.lock().unwrap();
        (0..n)
            .filter(|&f| {
                g.nodes[f]
                    .firmware
                    .as_ref()
                    .is_some_and(|fw| fw.state() == FpuState::Moving)
            })
            .count()
    };
    assert_eq!(moving(&sim), GATEWAY_0, "gateway 0's FPUs still move");

    let driver = sim.connect().await;
    let db = StatusDb::open(dir.path()).unwrap();
    let (mut c, report) = Controller::start(driver, db, inst.clone()).await.unwrap();
    assert_eq!(report.silent, vec![GATEWAY_0], "{:#?}", c.journal);
    assert_eq!(report.were_moving, (0..GATEWAY_0).collect::<Vec<_>>());
    assert_eq!(report.interrupted_moves, (0..GATEWAY_0).collect::<Vec<_>>());
    assert_eq!(moving(&sim), 0, "start waited for the move to end");
    // No record says at rest where its FPU is not; the silent one keeps its move's
    // envelope (its counts were never read after the move), and the truth is inside.
    {
        let grid = sim.grid.lock().unwrap();
        for r in c.db.all().unwrap() {
            let f = r.driver.expect("every record names its driver id");
            let truth = grid.nodes[f].physical.angles();
            assert!(
                r.alpha.contains(truth.alpha, TOLERANCE_DEG)
                    && r.beta.contains(truth.beta, TOLERANCE_DEG),
                "FPU {f} truly at {truth:?}, recorded {r:?}"
            );
            assert_eq!(r.at_rest(), f != GATEWAY_0, "FPU {f}: {r:?}");
        }
    }
    assert_eq!(c.unplaced(), vec![GATEWAY_0]);
    // Metrology places the silent FPU (without power, it stays where it stopped); the
    // campaign's tracking invariant finds nothing.
    let m = c.measure(&sim.metrology()).await.unwrap();
    assert_eq!(m.placed, vec![GATEWAY_0], "{m:?}");
    let judged =
        fps_app::scenario::invariants::tracking(&c, &sim.grid.lock().unwrap(), "after the restart");
    assert!(judged.is_empty(), "{judged:?}");
}
