//! `fps soak` through the binary: a short soak on a small grid repeats itself exactly,
//! every observation plans as a fresh one of the same field would, nothing touches, and
//! the database stays within what its health-log retention allows. Bad input is refused.
//! Wall times and memory are printed by the soak, never asserted here.

use std::path::Path;

mod common;

use common::{fps, refused, succeed};

const FPUS: &str = "37";
const DENSITY: &str = "6";

/// A soak of `n` observations from `seed` on the central FPUs, its JSON report.
fn soak(n: usize, seed: u64, db: &Path, keep: &str) -> serde_json::Value {
    let json = db.with_extension("json");
    succeed(
        fps()
            .args(["soak", "--fpus", FPUS, "--density", DENSITY])
            .args([
                "--observations",
                &n.to_string(),
                "--seed",
                &seed.to_string(),
            ])
            .args(["--health-keep", keep, "--db"])
            .arg(db)
            .arg("--json")
            .arg(&json),
    );
    serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap()
}

fn figures(v: &serde_json::Value) -> &Vec<serde_json::Value> {
    v["observations"].as_array().unwrap()
}

/// What must not change from one run to the next: the counts, not the times.
fn counts(v: &serde_json::Value) -> Vec<[u64; 6]> {
    figures(v)
        .iter()
        .map(|f| {
            let n = |k: &str| f[k].as_u64().unwrap();
            [
                n("seed"),
                n("targets"),
                n("planned"),
                n("reached"),
                n("on_target"),
                n("health_entries"),
            ]
        })
        .collect()
}

#[test]
fn a_short_soak_repeats_itself_and_plans_as_fresh_observations_would() {
    let dir = tempfile::tempdir().unwrap();
    // Two entries per FPU: full after the first observation (restored, datum).
    let a = soak(5, 11, &dir.path().join("a"), "2");
    let b = soak(5, 11, &dir.path().join("b"), "2");
    assert_eq!(counts(&a), counts(&b));
    let obs = figures(&a);
    assert_eq!(obs.len(), 5);
    for (i, f) in obs.iter().enumerate() {
        assert_eq!(f["index"], i + 1);
        assert_eq!(f["seed"], 11 + i as u64);
        assert_eq!(f["contacts"], 0, "{f}");
        assert_eq!(f["back_at_datum"].as_u64(), Some(37), "{f}");
        assert_eq!(f["health_entries"], 2, "{f}");
        let reached = f["reached"].as_u64().unwrap();
        assert!(reached > 0, "{f}");
        // The camera's 12 µm noise against a 50 µm tolerance: all of them here.
        assert_eq!(f["on_target"].as_u64(), Some(reached), "{f}");
        // Observation i plans the field of seed 11 + i from the datum, as a fresh
        // controller on a fresh database does.
        let fresh = soak(1, 11 + i as u64, &dir.path().join(format!("fresh{i}")), "2");
        assert_eq!(figures(&fresh)[0]["reached"].as_u64(), Some(reached), "{f}");
    }
    // The health log is at its retention from the first observation on: it takes no
    // more pages after the fifth than after the second (give or take a page of the
    // B-tree's shape). The records vary with each plan's waveforms; the data file, LMDB's
    // high-water mark, stays within a few times the live data (copy-on-write).
    let bytes = |k: usize, key: &str| obs[k][key].as_u64().unwrap();
    assert!(
        bytes(4, "db_health_bytes") <= bytes(1, "db_health_bytes") + 4096,
        "the health log grew from {} to {} bytes at its retention",
        bytes(1, "db_health_bytes"),
        bytes(4, "db_health_bytes")
    );
    let data = |k: usize| bytes(k, "db_health_bytes") + bytes(k, "db_records_bytes");
    let most = (0..5).map(data).max().unwrap();
    assert!(
        bytes(4, "db_used_bytes") <= 4 * most,
        "data.mdb uses {} bytes of pages for at most {most} bytes of data",
        bytes(4, "db_used_bytes")
    );
    let s = &a["summary"];
    assert_eq!(s["observations"], 5);
    assert!(
        s["verdicts"]
            .as_array()
            .unwrap()
            .iter()
            .all(|v| v["flat"].is_null()),
        "five observations are summarised, not judged: {s}"
    );
}

#[test]
fn bad_soak_input_is_refused_clearly() {
    let dir = tempfile::tempdir().unwrap();
    for (value, word) in [
        ("0", "0 is outside 1..=10000"),
        ("1e9", "`1e9` is not a count"),
        ("1000000000", "outside 1..=10000"),
        ("nan", "`nan` is not a count"),
        ("-3", "`-3` is not a count"),
    ] {
        refused(
            fps().args(["soak", "--fpus", FPUS, &format!("--observations={value}")]),
            30,
            &[word],
        );
    }
    let file = dir.path().join("a-file");
    std::fs::write(&file, "not a database").unwrap();
    refused(
        fps()
            .args(["soak", "--fpus", FPUS, "--observations", "1", "--db"])
            .arg(&file),
        30,
        &["--db", "not a directory"],
    );
    refused(
        fps()
            .args(["soak", "--fpus", FPUS, "--observations", "1", "--db"])
            .arg(file.join("db")),
        30,
        &["--db", "a-file", "Not a directory"],
    );
    refused(
        fps().args(["soak", "--fpus", "0", "--observations", "1"]),
        30,
        &["--fpus", "0 is outside"],
    );
}
