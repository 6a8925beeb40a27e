//! A way forward from every state, as a user gets there with the `fps` CLI against an
//! `fps sim` process: the simulator killed mid-move and restarted (every FPU contradicts
//! the database), a datum search sent by hand on a fresh grid, the conformance suite;
//! `fps recover --metrology` measures the FPUs with the simulator's camera and brings
//! the grid to its datum. And gateways given in another order are refused.

mod common;

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use common::{Sim, fps, refused, spawn_until, succeed, within};

const FPUS: &str = "20";

/// A controller command on the simulator's gateways with the status database `db`.
fn controller(gateways: &str, db: &Path, args: &[&str]) -> Command {
    let mut c = fps();
    c.args(args)
        .args(["--gateways", gateways, "--fpus", FPUS, "--db"])
        .arg(db);
    c
}

fn status(gateways: &str, db: &Path) -> serde_json::Value {
    let out = succeed(&mut controller(
        gateways,
        db,
        &["status", "--json", "--log-level", "warn"],
    ));
    serde_json::from_str(&out).unwrap()
}

fn at_datum(v: &serde_json::Value) -> bool {
    v["fps"]["known"] == true
        && v["fps"]["initialised"] == true
        && v["positions"]
            .as_array()
            .unwrap()
            .iter()
            .all(|p| p[0] == 0 && p[1] == 0)
}

/// `fps recover` without a camera: refused, naming the UNKNOWN FPUs and the command.
fn recover_without_camera_is_refused(gateways: &str, db: &Path) {
    refused(
        &mut controller(gateways, db, &["recover", "--log-level", "warn"]),
        60,
        &["UNKNOWN", "fps recover", "--metrology"],
    );
}

fn recover_with_camera(sim: &Sim, db: &Path) -> String {
    let out = within(
        &mut controller(
            &sim.address,
            db,
            &["recover", "--log-level", "warn", "--metrology", &sim.camera],
        ),
        120,
    );
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{err}");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        text.contains("recovered: INITIALISED, KNOWN, SAFE"),
        "{text}\n{err}"
    );
    text
}

#[test]
fn a_simulator_restarted_mid_move_is_recovered_through_its_camera() {
    let sim = Sim::start(FPUS);
    let db = tempfile::tempdir().unwrap();
    let mut child = spawn_until(
        controller(
            &sim.address,
            db.path(),
            &[
                "calibrate",
                "--alpha-deg",
                "120",
                "--beta-deg",
                "10",
                "--adopt-counts",
            ],
        ),
        "calibration: executing",
    );
    std::thread::sleep(Duration::from_millis(1500));
    drop(sim);
    let sim = Sim::start(FPUS);
    let _ = child.wait();

    // Every FPU contradicts the database: counters restarted inside the move's envelope.
    let out = within(
        &mut controller(&sim.address, db.path(), &["status", "--log-level", "warn"]),
        60,
    );
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(log.contains("counters restarted"), "{log}");
    assert!(
        !log.contains("lie outside"),
        "counts 0 (−180°) are inside −180..−60°; the warning must not say outside:\n{log}"
    );
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        table.contains("counters restarted inside a move's envelope")
            && table.contains("way out: measure them")
            && table.contains("--metrology"),
        "{table}"
    );
    recover_without_camera_is_refused(&sim.address, db.path());
    // --adopt-counts is for FPUs new to the database, not for these: the refusal says
    // what to do instead.
    refused(
        &mut controller(
            &sim.address,
            db.path(),
            &[
                "calibrate",
                "--alpha-deg",
                "10",
                "--beta-deg",
                "1",
                "--adopt-counts",
                "--log-level",
                "warn",
            ],
        ),
        60,
        &["fps recover", "--metrology"],
    );
    let text = recover_with_camera(&sim, db.path());
    assert!(text.contains("metrology: 20 FPUs restored"), "{text}");
    assert!(at_datum(&status(&sim.address, db.path())));
}

#[test]
fn a_grid_power_loss_mid_move_is_recovered_from_where_the_camera_finds_the_fpus() {
    // The power fails 1.5 s into the calibration move and comes back a second later:
    // every counter restarts at 0 while the arms stand part-way along their paths.
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("power.faults");
    std::fs::write(
        &script,
        "on 2+1500 power-off grid\non 2+2500 power-on grid\n",
    )
    .unwrap();
    let sim = Sim::start_with(FPUS, &["--faults".as_ref(), script.as_os_str()]);
    let db = dir.path().join("db");
    // The session would wait out the firmware's time-outs; the operator stops it once
    // the power is back.
    let mut child = spawn_until(
        controller(
            &sim.address,
            &db,
            &[
                "calibrate",
                "--alpha-deg",
                "120",
                "--beta-deg",
                "30",
                "--adopt-counts",
            ],
        ),
        "calibration: executing",
    );
    std::thread::sleep(Duration::from_millis(3000));
    child.kill().unwrap();
    child.wait().unwrap();
    recover_without_camera_is_refused(&sim.address, &db);
    let out = within(
        &mut controller(
            &sim.address,
            &db,
            &[
                "recover",
                "--json",
                "--log-level",
                "warn",
                "--metrology",
                &sim.camera,
            ],
        ),
        120,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        r["measured"]["restored"].as_array().unwrap().len(),
        20,
        "{r}"
    );
    // Found part-way: alpha well past the datum, beta turned too (120° is 13 668 steps).
    let at = r["measured_at"].as_array().unwrap();
    assert!(
        at.iter()
            .all(|p| p[0].as_i64().unwrap() > 1_000 && p[0].as_i64().unwrap() < 13_668),
        "{at:?}"
    );
    assert!(at_datum(&status(&sim.address, &db)));
}

#[test]
fn a_datum_search_by_hand_on_a_fresh_grid_is_recovered_through_the_camera() {
    let sim = Sim::start(FPUS);
    let db = tempfile::tempdir().unwrap();
    // The README's example: a datum search sent by hand, anti-clockwise, to FPU 0.
    let _ = within(
        fps()
            .args(["fpu", "--gateways", &sim.address, "--fpus", FPUS])
            .args(["--fpu", "0", "datum", "acw"]),
        60,
    );
    recover_without_camera_is_refused(&sim.address, db.path());
    recover_with_camera(&sim, db.path());
    let s = status(&sim.address, db.path());
    assert!(at_datum(&s), "{}", s["positions"]);
    assert!(
        s["states"]
            .as_array()
            .unwrap()
            .iter()
            .all(|v| v == "AT_DATUM"),
        "{}",
        s["states"]
    );
}

#[test]
fn the_conformance_suite_leaves_its_fpus_at_the_datum() {
    let sim = Sim::start("8");
    let out = within(
        fps().args(["conformance", "--gateways", &sim.address, "--fpus", "8"]),
        120,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let db = tempfile::tempdir().unwrap();
    let v: serde_json::Value = serde_json::from_str(&succeed(
        fps()
            .args(["status", "--json", "--log-level", "warn"])
            .args(["--gateways", &sim.address, "--fpus", "8", "--db"])
            .arg(db.path()),
    ))
    .unwrap();
    assert!(
        v["states"]
            .as_array()
            .unwrap()
            .iter()
            .all(|s| s == "AT_DATUM"),
        "no FPU left ABORTED or UNINITIALIZED: {}",
        v["states"]
    );
}

#[test]
fn gateways_given_in_another_order_are_refused_naming_them() {
    // 390 FPUs: gateway 0 holds 380, gateway 1 the other 10.
    let sim = Sim::start("390");
    let db = tempfile::tempdir().unwrap();
    let run = |gateways: &str, args: &[&str]| {
        let mut c = fps();
        c.args(args)
            .args(["--gateways", gateways, "--fpus", "390", "--db"])
            .arg(db.path());
        c
    };
    let text = succeed(&mut run(
        &sim.all(),
        &["recover", "--log-level", "warn", "--metrology", &sim.camera],
    ));
    assert!(text.contains("recovered: INITIALISED"), "{text}");
    let swapped = format!(
        "{},{},{}",
        sim.gateways[1], sim.gateways[0], sim.gateways[2]
    );
    let err = refused(
        &mut run(&swapped, &["status", "--log-level", "warn"]),
        60,
        &["another order", &sim.gateways[0], &sim.gateways[1]],
    );
    assert!(
        err.contains(&format!("the database's order is --gateways {}", sim.all())),
        "{err}"
    );
    // `fps fpu --db` refuses before it sends the command to someone else's FPU.
    let err = refused(
        fps()
            .args([
                "fpu",
                "--gateways",
                &swapped,
                "--fpus",
                "390",
                "--fpu",
                "0",
                "--db",
            ])
            .arg(db.path())
            .args(["datum"]),
        60,
        &["S00380", "nothing was sent", "another order"],
    );
    assert!(!err.contains("FindDatum"), "{err}");
    // In the right order all is well.
    assert!(status_ok(&sim.all(), db.path()));
}

fn status_ok(gateways: &str, db: &Path) -> bool {
    let mut c = fps();
    c.args([
        "status",
        "--log-level",
        "warn",
        "--gateways",
        gateways,
        "--fpus",
        "390",
        "--db",
    ])
    .arg(db);
    c.output().unwrap().status.success()
}
