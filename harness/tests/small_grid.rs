//! The README's "A small grid in two terminals": `fps sim --fpus 20` as a child process on
//! free ports, and the controller's commands against it with the same `--fpus 20`; without
//! it they are refused with how many FPUs answered and the option to give.

mod common;

use common::{Sim, fps, refused, within};

#[test]
fn observe_on_a_twenty_fpu_simulator_with_fpus_20_and_the_hint_without_it() {
    let sim = Sim::start("20");
    let dir = tempfile::tempdir().unwrap();
    let gateways = sim.all();

    // Forgotten: the layout holds 1062 FPUs, the gateways answer for 20.
    let err = refused(
        fps()
            .args([
                "observe",
                "--gateways",
                &gateways,
                "--metrology",
                &sim.camera,
            ])
            .arg("--report")
            .arg(dir.path().join("refused")),
        60,
        &[
            "1042 FPUs do not answer",
            "20 of the layout's 1062 FPUs",
            "--fpus 20",
        ],
    );
    assert_eq!(
        err.matches("--fpus 20").count(),
        1,
        "the hint once, not twice: {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        !dir.path().join("refused/summary.json").exists(),
        "a refused observation writes no report"
    );

    // The same for `fps recover`, whose camera sees 20 FPUs of the 1062.
    refused(
        fps()
            .args([
                "recover",
                "--gateways",
                &gateways,
                "--metrology",
                &sim.camera,
            ])
            .arg("--db")
            .arg(dir.path().join("db-refused")),
        60,
        &["it sees 20 FPUs", "--fpus 20"],
    );

    // Given: the whole observation on the 20 FPUs, measured before and after.
    let out = within(
        fps()
            .args(["observe", "--fpus", "20", "--gateways", &gateways])
            .args(["--metrology", &sim.camera])
            .arg("--report")
            .arg(dir.path().join("report")),
        300,
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.starts_with("observation of 20 FPUs (generated:moons-like (central 20))"),
        "{stdout}"
    );
    assert!(stdout.contains("back at datum 20"), "{stdout}");
    assert!(stdout.contains("after 1 correction"), "{stdout}");
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("report/summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(summary["fpus"], 20, "{summary}");
    assert!(
        summary["reached"].as_u64().unwrap() >= 15,
        "most of the 20 FPUs on target: {summary}"
    );

    // A size the simulator does not have is refused by the option's bounds.
    refused(
        fps()
            .args(["observe", "--fpus", "2000", "--gateways", &gateways])
            .arg("--report")
            .arg(dir.path().join("too-many")),
        30,
        &["--fpus"],
    );
}
