//! Against an `fps sim` process, as a user works with external gateways: `fps observe
//! --gateways … --metrology …` measures the FPUs with the simulator's camera before
//! planning (so a fresh database needs no adopted counts) and after the move; `fps fpu`
//! without `--db` refuses gateways whose FPU populations say they are in another order.

mod common;

use std::path::PathBuf;

use common::{Sim, fps, refused, succeed, within};

fn case(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data/moons/testcases")
        .join(name)
}

#[test]
fn an_observation_on_external_gateways_measures_with_the_camera() {
    // Two FPUs and a field whose move is short (under 6 s each way in real time).
    let layout = case("config_2fp_cases.cfg");
    let sim = Sim::start_with("2", &["--layout".as_ref(), layout.as_os_str()]);
    let dir = tempfile::tempdir().unwrap();
    let observe = |more: &[&str]| {
        let mut c = fps();
        c.args(["observe", "--log-level", "warn", "--layout"])
            .arg(&layout)
            .arg("--targets")
            .arg(case("targets_2fp_case_4_full.txt"))
            .args(["--gateways", &sim.all(), "--db"])
            .arg(dir.path().join("db"))
            .arg("--report")
            .arg(dir.path().join("report"))
            .args(more);
        c
    };
    // A fresh database and no camera: refused, pointing at --metrology; nothing moved.
    refused(
        &mut observe(&[]),
        60,
        &["new to the database", "--metrology HOST:PORT"],
    );
    let out = within(&mut observe(&["--metrology", &sim.camera]), 120);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("metrology: 1 of 1 within 50 µm"), "{text}");
    assert!(!text.contains("no metrology camera"), "{text}");
    assert!(
        !text.contains("contacts"),
        "no world to count contacts in: {text}"
    );
    assert!(text.contains("back at datum 2"), "{text}");
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("report/summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(summary["start"]["new"].as_array().unwrap().len(), 2);
    assert_eq!(summary["metrology"]["on_target"], 1);
    // The camera goes with external gateways only.
    refused(
        fps().args(["observe", "--metrology", &sim.camera]),
        30,
        &["--gateways"],
    );
}

#[test]
fn fps_fpu_without_a_database_refuses_gateways_of_the_wrong_population() {
    // 390 FPUs: gateway 0 holds 380, gateway 1 the other 10.
    let sim = Sim::start("390");
    let fpu = |gateways: &str| {
        let mut c = fps();
        c.args(["fpu", "--gateways", gateways, "--fpus", "390", "--fpu", "0"])
            .arg("ping");
        c
    };
    let swapped = format!(
        "{},{},{}",
        sim.gateways[1], sim.gateways[0], sim.gateways[2]
    );
    let err = refused(
        &mut fpu(&swapped),
        60,
        &[
            &format!("gateway 0 ({})", sim.gateways[1]),
            "puts 380 FPUs there",
            "at most 10",
            "another order",
            "Nothing was sent",
            "--db DIR",
        ],
    );
    assert!(!err.contains("PingFpu reply"), "{err}");
    // In their order the command goes through.
    let text = succeed(&mut fpu(&sim.all()));
    assert!(text.contains("FPU 0: PingFpu"), "{text}");
}
