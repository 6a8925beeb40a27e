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

/// A database with a few records and health entries, closed; returns its `data.mdb`.
fn written(dir: &std::path::Path) -> std::path::PathBuf {
    let db = StatusDb::open(dir).unwrap();
    let records: Vec<FpuRecord> = (0..40)
        .map(|i| FpuRecord::new(&format!("S{i:05}"), -180.0, 0.0))
        .collect();
    db.put(&records).unwrap();
    for i in 0..200 {
        db.log_health(
            "S00001",
            &HealthEntry {
                at_s: i,
                event: "datum".into(),
                counters: Counters::default(),
            },
        )
        .unwrap();
    }
    drop(db);
    dir.join("data.mdb")
}

/// Issue 13: a truncated `data.mdb` was a SIGBUS (LMDB maps it), an empty one silently a
/// fresh database. Both are refused before the file is mapped, naming the file and the way
/// out, and the file is left as it was.
#[test]
fn a_truncated_or_empty_data_file_is_refused_before_it_is_mapped() {
    let dir = tempfile::tempdir().unwrap();
    let data = written(dir.path());
    let full = std::fs::read(&data).unwrap();
    assert!(full.len() > 3 * 4096, "{} bytes", full.len());
    for len in [0, 100, 4096, 6000, 8192, 12288, full.len() - 4096] {
        std::fs::write(&data, &full[..len]).unwrap();
        let e = match StatusDb::open(dir.path()) {
            Err(e) => e,
            Ok(_) => panic!("{len} bytes: opened"),
        };
        assert!(
            matches!(e, controller::db::DbError::Damaged { .. }),
            "{len}: {e}"
        );
        let text = e.to_string();
        assert!(
            text.contains("data.mdb") && text.contains("backup") && text.contains("metrology"),
            "{len}: {text}"
        );
        assert_eq!(std::fs::metadata(&data).unwrap().len(), len as u64);
    }
    std::fs::write(&data, &full).unwrap();
    assert!(
        StatusDb::open(dir.path())
            .unwrap()
            .get("S00039")
            .unwrap()
            .is_some()
    );
}

/// Issue 13: a flipped byte gave "error while decoding: expected `,`…" with no record
/// named; the error names the table and the FPU serial.
#[test]
fn a_damaged_record_is_named_by_its_serial() {
    let dir = tempfile::tempdir().unwrap();
    {
        let db = StatusDb::open(dir.path()).unwrap();
        db.put(&[FpuRecord::new("S04242", -180.0, 0.0)]).unwrap();
    }
    let data = dir.path().join("data.mdb");
    let mut bytes = std::fs::read(&data).unwrap();
    let at = bytes
        .windows(8)
        .position(|w| w == b"\"alpha\":")
        .expect("the record's JSON");
    bytes[at + 7] = b';';
    std::fs::write(&data, &bytes).unwrap();
    let db = StatusDb::open(dir.path()).unwrap();
    for e in [db.get("S04242").unwrap_err(), db.all().unwrap_err()] {
        let text = e.to_string();
        assert!(text.contains("S04242") && text.contains("fpu"), "{text}");
    }
}

/// Issue 13: the health log grew by one entry per FPU per observation for ever. It keeps
/// the newest entries per FPU (by time), deleting the oldest as new ones come; other FPUs'
/// logs are untouched.
#[test]
fn the_health_log_keeps_only_the_newest_entries_per_fpu() {
    let dir = tempfile::tempdir().unwrap();
    let mut db = StatusDb::open(dir.path()).unwrap();
    db.keep_health(3);
    let entry = |t: u64| HealthEntry {
        at_s: t,
        event: format!("event {t}"),
        counters: Counters::default(),
    };
    db.log_health("S00008", &entry(1)).unwrap();
    for t in 1..=10 {
        db.log_health("S00007", &entry(t)).unwrap();
    }
    let log: Vec<u64> = db
        .health_log("S00007")
        .unwrap()
        .iter()
        .map(|h| h.at_s)
        .collect();
    assert_eq!(log, [8, 9, 10]);
    assert_eq!(db.health_log("S00008").unwrap().len(), 1);
    assert_eq!(controller::db::HEALTH_KEEP, 100);
}

/// Where an FPU's motions since the datum took it outlives the session (a later one
/// decides between the two ends of a full alpha turn by it); records written before the
/// field was kept still read, without it.
#[test]
fn the_travel_since_the_datum_survives_a_reopen_and_old_records_read_without_it() {
    let dir = tempfile::tempdir().unwrap();
    {
        let db = StatusDb::open(dir.path()).unwrap();
        let mut r = FpuRecord::new("S00007", -180.0, 0.0);
        r.travelled = Some([[0, 13_600], [-1_000, 0]]);
        db.put(&[r]).unwrap();
    }
    let db = StatusDb::open(dir.path()).unwrap();
    let r = db.get("S00007").unwrap().unwrap();
    assert_eq!(r.travelled, Some([[0, 13_600], [-1_000, 0]]));
    let mut json = serde_json::to_value(&r).unwrap();
    json.as_object_mut().unwrap().remove("travelled");
    let old: FpuRecord = serde_json::from_value(json).unwrap();
    assert_eq!(old.travelled, None);
    assert_eq!(old.alpha, r.alpha);
}

/// LMDB refuses an empty key with MDB_BAD_VALSIZE, which named nothing; a serial number
/// with a `/` would mix its health log with another FPU's. Each is refused by name,
/// before any transaction, and the database is unchanged.
#[test]
fn a_serial_number_that_cannot_key_a_record_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let db = StatusDb::open(dir.path()).unwrap();
    db.put(&[FpuRecord::new("S00001", -180.0, 0.0)]).unwrap();
    let long = "S".repeat(600);
    let entry = HealthEntry {
        at_s: 1,
        event: "x".into(),
        counters: Counters::default(),
    };
    for (serial, why) in [("", "empty"), (long.as_str(), "too long"), ("S1/2", "`/`")] {
        let errors = [
            db.get(serial).unwrap_err(),
            db.put(&[FpuRecord::new(serial, 0.0, 0.0)]).unwrap_err(),
            db.update(&["S00001", serial], (0.0, 0.0), |_, r| {
                r.alpha = Interval::at(9.0)
            })
            .unwrap_err(),
            db.log_health(serial, &entry).unwrap_err(),
            db.health_log(serial).unwrap_err(),
        ];
        for e in errors {
            let text = e.to_string();
            assert!(
                matches!(e, controller::db::DbError::BadSerial { .. })
                    && text.contains(&format!("{serial:?}"))
                    && text.contains(why),
                "{text}"
            );
        }
    }
    // The update that met the bad serial changed no record.
    assert_eq!(
        db.get("S00001").unwrap().unwrap().alpha,
        Interval::at(-180.0)
    );
    assert_eq!(db.all().unwrap().len(), 1);
}
