//! The LMDB status database.

use controller::db::{Consistency, Counters, FpuRecord, HealthEntry, Interval, StatusDb};

#[test]
fn records_survive_a_reopen_and_a_second_controller_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let db = StatusDb::open(dir.path()).unwrap();
    db.put(&[
        FpuRecord::new("S00001", -180.0, 0.0),
        FpuRecord::new("S00002", -170.0, 5.0),
    ])
    .unwrap();
    assert!(matches!(
        StatusDb::open(dir.path()),
        Err(controller::db::DbError::Locked(_))
    ));
    drop(db);
    let db = StatusDb::open(dir.path()).unwrap();
    assert_eq!(
        db.get("S00002").unwrap().unwrap().alpha,
        Interval::at(-170.0)
    );
    assert_eq!(db.get("S99999").unwrap(), None);
}

#[test]
fn a_crash_mid_move_leaves_the_envelope_and_a_power_cut_is_a_mismatch() {
    let dir = tempfile::tempdir().unwrap();
    {
        let db = StatusDb::open(dir.path()).unwrap();
        db.put(&[FpuRecord::new("S00007", -180.0, 0.0)]).unwrap();
        let wf = [[62, 62], [100, 100], [62, 62]];
        db.before_move(&[(
            "S00007",
            Interval {
                lo: -180.0,
                hi: -178.0,
            },
            Interval { lo: 0.0, hi: 2.7 },
            &wf,
        )])
        .unwrap();
        // The controller dies here, mid-move: nothing more is written.
    }
    let db = StatusDb::open(dir.path()).unwrap();
    let r = db.get("S00007").unwrap().unwrap();
    assert_eq!(
        (r.alpha, r.beta),
        (
            Interval {
                lo: -180.0,
                hi: -178.0
            },
            Interval { lo: 0.0, hi: 2.7 }
        )
    );
    // Counts somewhere inside the envelope: consistent.
    assert_eq!(db.check("S00007", -179.1, 1.3).unwrap(), Consistency::Known);
    // Later the arm is measured at beta 30°; then its power fails and the counters
    // restart at zero, which the tracked position does not allow.
    db.measured(&[("S00007", -178.0, 30.0)], true).unwrap();
    let mismatch = db.check("S00007", -180.0, 0.0).unwrap();
    assert!(
        matches!(
            mismatch,
            Consistency::Mismatch {
                counted: (-180.0, 0.0),
                ..
            }
        ),
        "{mismatch:?}"
    );
    // Nothing was overwritten by the check.
    assert_eq!(db.get("S00007").unwrap().unwrap().beta, Interval::at(30.0));
    let r = db.get("S00007").unwrap().unwrap();
    assert_eq!(r.counters.moves, 1);
    assert_eq!(r.counters.steps, [224, 224]);
    assert_eq!(
        db.check("S12345", 0.0, 0.0).unwrap(),
        Consistency::NotInDatabase
    );
}

#[test]
fn the_health_log_keeps_its_order() {
    let dir = tempfile::tempdir().unwrap();
    let db = StatusDb::open(dir.path()).unwrap();
    for (t, e) in [(30, "datum"), (10, "power on"), (20, "collision")] {
        db.log_health(
            "S00003",
            &HealthEntry {
                at_s: t,
                event: e.into(),
                counters: Counters::default(),
            },
        )
        .unwrap();
    }
    db.log_health(
        "S00004",
        &HealthEntry {
            at_s: 5,
            event: "other".into(),
            counters: Counters::default(),
        },
    )
    .unwrap();
    let log: Vec<String> = db
        .health_log("S00003")
        .unwrap()
        .into_iter()
        .map(|h| h.event)
        .collect();
    assert_eq!(log, ["power on", "collision", "datum"]);
}
