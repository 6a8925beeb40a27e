//! A real process kill of the controller mid-upload and mid-move, then a restart on the
//! same status database against the same (real-time) simulator process; and a second
//! controller on the same database or the same grid refused.

mod common;

use std::process::Command;
use std::time::Duration;

use common::{Sim, fps, spawn_until, succeed};

const FPUS: &str = "380";

fn controller(sim: &Sim, db: &std::path::Path, args: &[&str]) -> Command {
    let mut c = fps();
    c.args(args)
        .args(["--gateways", &sim.address, "--fpus", FPUS, "--db"])
        .arg(db);
    c
}

fn status(sim: &Sim, db: &std::path::Path) -> serde_json::Value {
    let out = succeed(&mut controller(
        sim,
        db,
        &["status", "--json", "--log-level", "warn"],
    ));
    serde_json::from_str(&out).unwrap()
}

fn all_at(v: &serde_json::Value, at: [i64; 2]) -> bool {
    v["positions"]
        .as_array()
        .unwrap()
        .iter()
        .all(|p| p[0].as_i64() == Some(at[0]) && p[1].as_i64() == Some(at[1]))
}

const CALIBRATE: [&str; 6] = [
    "calibrate",
    "--alpha-deg",
    "120",
    "--beta-deg",
    "10",
    "--adopt-counts",
];
/// 120° and 10° in steps.
const DELTA: [i64; 2] = [13_668, 843];

#[test]
fn killed_mid_move_the_restart_finds_the_move_done_inside_its_envelope() {
    let sim = Sim::start(FPUS);
    let db = tempfile::tempdir().unwrap();
    let mut child = spawn_until(
        controller(&sim, db.path(), &CALIBRATE),
        "calibration: executing",
    );
    std::thread::sleep(Duration::from_secs(2));
    child.kill().unwrap();
    child.wait().unwrap();

    let s = status(&sim, db.path());
    let n: usize = FPUS.parse().unwrap();
    assert_eq!(
        s["start"]["were_moving"].as_array().unwrap().len(),
        n,
        "{}",
        s["start"]
    );
    assert_eq!(s["start"]["interrupted_moves"].as_array().unwrap().len(), n);
    assert!(s["start"]["mismatched"].as_array().unwrap().is_empty());
    assert_eq!(s["fps"]["known"], true);
    assert!(all_at(&s, DELTA), "{}", s["positions"]);
    let r = &s["records"][0];
    assert_eq!(
        r["counters"]["moves"], 1,
        "the interrupted move counted once: {r}"
    );
    assert_eq!(r["counters"]["datums"], 1);
    assert!(r["waveform"].is_array(), "the waveform is kept");

    succeed(&mut controller(
        &sim,
        db.path(),
        &["recover", "--log-level", "warn"],
    ));
    let s = status(&sim, db.path());
    assert!(all_at(&s, [0, 0]), "{}", s["positions"]);
    assert_eq!(s["fps"]["initialised"], true);
    assert_eq!(s["records"][0]["counters"]["datums"], 2);
}

#[test]
fn killed_mid_upload_the_restart_discards_the_partial_waveforms_and_a_second_controller_is_refused()
{
    let sim = Sim::start(FPUS);
    let db = tempfile::tempdir().unwrap();
    // Killed once the first segment is confirmed (every FPU LOADING), while the next
    // round of 24 is on its way; the whole upload takes ~0.6 s.
    let mut child = spawn_until(
        controller(&sim, db.path(), &CALIBRATE),
        "upload: 1 of 59 segments confirmed",
    );
    child.kill().unwrap();
    child.wait().unwrap();

    let s = status(&sim, db.path());
    assert!(
        !s["start"]["interrupted_uploads"]
            .as_array()
            .unwrap()
            .is_empty(),
        "{}",
        s["start"]
    );
    assert!(
        s["start"]["interrupted_moves"]
            .as_array()
            .unwrap()
            .is_empty()
    );
    assert_eq!(s["fps"]["known"], true);
    assert!(all_at(&s, [0, 0]), "nothing moved");
    assert_eq!(s["records"][0]["counters"]["moves"], 0);

    // The restarted calibration runs to its end; meanwhile a second controller is
    // refused, on the same database and on the same grid with another database.
    let mut child = spawn_until(
        controller(&sim, db.path(), &CALIBRATE),
        "calibration: executing",
    );
    let same_db = controller(&sim, db.path(), &["status"]).output().unwrap();
    assert!(!same_db.status.success());
    let text = String::from_utf8_lossy(&same_db.stderr);
    assert!(text.contains("in use by another controller"), "{text}");
    let other = tempfile::tempdir().unwrap();
    let same_grid = controller(&sim, other.path(), &["status"])
        .output()
        .unwrap();
    assert!(!same_grid.status.success());
    let text = String::from_utf8_lossy(&same_grid.stderr);
    assert!(text.contains("gateway 0"), "{text}");
    assert!(child.wait().unwrap().success());
    let s = status(&sim, db.path());
    assert!(all_at(&s, DELTA), "{}", s["positions"]);
    assert_eq!(s["records"][0]["counters"]["moves"], 1);
}
