//! Gearbox calibration tables in the status database: versioned, dated, an old database
//! without the table opens, a damaged record is an error naming its serial. (Measured on
//! a simulated grid: `tests/tests/calibration.rs`, outside the controller, which does not
//! depend on the simulator.)

use controller::db::{CALIBRATION_FORMAT, DbError, FpuRecord, StatusDb};
use planner::model::calibration::{ArmTable, FpuCalibration};

fn table(v: f64) -> FpuCalibration {
    FpuCalibration {
        arms: [
            ArmTable {
                knots: vec![-180.0, 0.0, 159.0],
                values: vec![0.0, v, -v],
            },
            ArmTable {
                knots: vec![-179.0, 141.0],
                values: vec![v, 0.0],
            },
        ],
    }
}

#[test]
fn tables_round_trip_and_their_versions_count_up() {
    let dir = tempfile::tempdir().unwrap();
    let db = StatusDb::open(dir.path()).unwrap();
    assert!(db.get_calibration("FPU-1").unwrap().is_none());
    assert!(db.calibrations().unwrap().is_empty());
    let first = db
        .put_calibration("FPU-1", &table(0.1), [0.002, 0.003], [25, 24], 12.5)
        .unwrap();
    assert_eq!(
        (first.version, first.format.as_str()),
        (1, CALIBRATION_FORMAT)
    );
    assert!(first.stored_unix_s > 1_600_000_000, "{first:?}");
    assert_eq!(db.get_calibration("FPU-1").unwrap(), Some(first.clone()));
    let second = db
        .put_calibration("FPU-1", &table(0.2), [0.001, 0.001], [25, 24], 99.0)
        .unwrap();
    assert_eq!(second.version, 2);
    db.put_calibration("FPU-2", &table(0.3), [0.0; 2], [2, 2], 0.0)
        .unwrap();
    drop(db);
    // Durable: a new session reads the newest.
    let db = StatusDb::open(dir.path()).unwrap();
    let got = db.get_calibration("FPU-1").unwrap().unwrap();
    assert_eq!(
        (got.version, got.measured_at_s, got.table),
        (2, 99.0, table(0.2))
    );
    let all = db.calibrations().unwrap();
    assert_eq!(
        all.iter()
            .map(|r| (r.serial.as_str(), r.version))
            .collect::<Vec<_>>(),
        [("FPU-1", 2), ("FPU-2", 1)]
    );
    // Bad serial numbers are refused as for FPU records.
    assert!(matches!(
        db.put_calibration("a/b", &table(0.0), [0.0; 2], [0; 2], 0.0),
        Err(DbError::BadSerial { .. })
    ));
}

#[test]
fn a_damaged_table_is_an_error_naming_its_serial() {
    let dir = tempfile::tempdir().unwrap();
    let db = StatusDb::open(dir.path()).unwrap();
    db.put_calibration_bytes("FPU-7", b"{\"format\": 3")
        .unwrap();
    let e = db.get_calibration("FPU-7").unwrap_err();
    assert!(
        matches!(&e, DbError::BadRecord { table: "calibration", key, .. } if key == "FPU-7"),
        "{e:?}"
    );
    assert!(e.to_string().contains("FPU-7"), "{e}");
    assert!(db.calibrations().is_err());
    // Well-formed JSON of another format, or knots and values that do not pair up.
    let mut r = db
        .put_calibration("FPU-8", &table(0.1), [0.0; 2], [2, 2], 0.0)
        .unwrap();
    r.format = "something-else/9".into();
    db.put_calibration_bytes("FPU-8", &serde_json::to_vec(&r).unwrap())
        .unwrap();
    let e = db.get_calibration("FPU-8").unwrap_err().to_string();
    assert!(e.contains("FPU-8") && e.contains("something-else/9"), "{e}");
    r.format = CALIBRATION_FORMAT.into();
    r.table.arms[1].values.pop();
    db.put_calibration_bytes("FPU-8", &serde_json::to_vec(&r).unwrap())
        .unwrap();
    let e = db.get_calibration("FPU-8").unwrap_err().to_string();
    assert!(e.contains("FPU-8") && e.contains("beta"), "{e}");
}

#[test]
fn a_database_written_before_the_tables_still_opens() {
    let dir = tempfile::tempdir().unwrap();
    // What `StatusDb::open` wrote before: two named databases only.
    {
        let env = unsafe {
            heed::EnvOpenOptions::new()
                .map_size(1 << 30)
                .max_dbs(4)
                .open(dir.path())
                .unwrap()
        };
        let wtxn = env.write_txn().unwrap();
        let fpus = env
            .create_databases_and_commit(wtxn, |dbo, wtxn| -> Result<_, heed::Error> {
                let fpus = dbo
                    .create_database::<heed::types::Str, heed::types::SerdeJson<FpuRecord>>(
                        wtxn,
                        Some("fpu"),
                    )?;
                dbo.create_database::<heed::types::Str, heed::types::Bytes>(
                    wtxn,
                    Some("healthlog"),
                )?;
                Ok(heed::CommitOrAbort::<_, ()>::Commit(fpus))
            })
            .unwrap()
            .unwrap_commit();
        let mut wtxn = env.write_txn().unwrap();
        fpus.put(&mut wtxn, "OLD-1", &FpuRecord::new("OLD-1", -180.0, 0.0))
            .unwrap();
        wtxn.commit().unwrap();
    }
    let db = StatusDb::open(dir.path()).unwrap();
    assert_eq!(db.get("OLD-1").unwrap().unwrap().serial, "OLD-1");
    assert!(db.calibrations().unwrap().is_empty());
    assert_eq!(
        db.put_calibration("OLD-1", &table(0.1), [0.0; 2], [2, 2], 0.0)
            .unwrap()
            .version,
        1
    );
}
