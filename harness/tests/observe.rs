//! `fps observe` end to end in virtual time, and the command line's plan / verify pair.

use std::path::PathBuf;

mod common;

use common::{fps, succeed};
use fps_app::observe::{self, ObserveOptions};
use fps_app::setup::{Instrument, Planner};
use planner::check::pathfile::PathFile;

fn data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/moons")
}

fn check(obs: &observe::Observation) {
    assert_eq!(obs.contacts, Some(0), "{obs:?}");
    assert_eq!(obs.timeouts, 0, "{obs:?}");
    assert_eq!(obs.back_at_datum, obs.fpus, "{obs:?}");
    let m = obs.metrology.as_ref().unwrap();
    assert_eq!(m.measured, obs.reached);
    // The simulated gearboxes and metrology noise (12 µm) stay within 50 µm of the target:
    // a radial error over 50 µm is a 4σ event, about one in 6000 FPUs, so allow 0.2 %.
    assert!(m.on_target * 1000 >= obs.reached * 998, "{m:?}");
    assert!(obs.virtual_s.execute > 0.0 && obs.virtual_s.reverse > 0.0);
}

fn run(
    inst: Instrument,
    set: &focal_plane::targets::TargetSet,
    options: &ObserveOptions,
) -> (observe::Observation, planner::Problem, planner::Plan) {
    observe::virtual_runtime()
        .unwrap()
        .block_on(observe::observe(
            std::sync::Arc::new(inst),
            observe::Arrival::Targets(set),
            options,
        ))
        .unwrap()
}

#[test]
fn observe_a_small_generated_grid() {
    let layout = focal_plane::grid::moons_like().central(37);
    let set = Instrument::of(layout.clone())
        .unwrap()
        .targets(None, 6.0, 3)
        .unwrap();
    for planner in [Planner::Scrooge, Planner::Dnf] {
        let options = ObserveOptions {
            planner,
            ..ObserveOptions::default()
        };
        let (obs, _, plan) = run(Instrument::of(layout.clone()).unwrap(), &set, &options);
        check(&obs);
        assert_eq!(obs.reached, plan.reached());
        if planner == Planner::Scrooge {
            assert!(obs.reached * 100 >= obs.planned * 90, "{obs:?}");
        }
    }
}

#[test]
fn observe_a_real_field_on_the_real_layout() {
    let inst = Instrument::load(Some(&data().join("layout/mpmcfgINSfps_2016_07_25.cfg"))).unwrap();
    let set = inst
        .targets(Some(&data().join("fields/field_4.txt")), 0.0, 1)
        .unwrap();
    let (obs, _, _) = run(inst, &set, &ObserveOptions::default());
    check(&obs);
    assert_eq!(obs.fpus, 1051);
    assert!(obs.reached * 100 >= obs.planned * 97, "{obs:?}");
    // 64 s of moves plus the upload, all in a fraction of that.
    assert!(obs.virtual_s.total > 60.0);
}

#[test]
fn plan_then_verify_a_test_case_and_refuse_a_tampered_file() {
    let dir = tempfile::tempdir().unwrap();
    let cases = data().join("testcases");
    let layout = cases.join("config_19fp_cases.cfg");
    let paths = dir.path().join("paths.json");
    let planned = succeed(
        fps()
            .args(["plan", "--layout"])
            .arg(&layout)
            .arg("--targets")
            .arg(cases.join("targets_19fp_case_3.txt"))
            .arg("--out")
            .arg(&paths),
    );
    // "N of N planned FPUs on target".
    let counts: Vec<&str> = planned
        .split(" planned")
        .next()
        .unwrap()
        .rsplit(": ")
        .next()
        .unwrap()
        .split(" of ")
        .collect();
    assert!(counts.len() == 2 && counts[0] == counts[1], "{planned}");
    let verified = succeed(fps().arg("verify").arg(&paths).arg("--layout").arg(&layout));
    assert!(verified.contains("verified"));
    // `fps verify` of a damaged copy fails and says why on standard output.
    let refused = |file: &PathFile| {
        let damaged = dir.path().join("damaged.json");
        std::fs::write(&damaged, file.to_json()).unwrap();
        let out = fps()
            .arg("verify")
            .arg(&damaged)
            .arg("--layout")
            .arg(&layout)
            .output()
            .unwrap();
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    // A "reached" FPU whose steps end 34 µm from its target is named.
    let text = std::fs::read_to_string(&paths).unwrap();
    let mut file = PathFile::from_json(&text).unwrap();
    let f = file
        .fpus
        .iter_mut()
        .find(|f| f.outcome == planner::check::pathfile::Outcome::Reached)
        .unwrap();
    let id = f.fpu;
    f.target.as_mut().unwrap().x_mm += 0.034;
    let stdout = refused(&file);
    assert!(
        stdout.contains(&format!("FPU {id} labelled reached but ends 3"))
            && stdout.contains("µm from its target (tolerance 20.0 µm)"),
        "{stdout}"
    );
    // A segment beyond the motor limits is named.
    let mut file = PathFile::from_json(&text).unwrap();
    let f = file
        .fpus
        .iter_mut()
        .find(|f| !f.segments.is_empty())
        .unwrap();
    f.segments[0] = [400, 0];
    let stdout = refused(&file);
    assert!(
        stdout.contains("motor rule") && stdout.contains("segment 0"),
        "{stdout}"
    );
    // Bad input: a missing file is named, nothing panics.
    let out = fps()
        .args(["verify", "no-such-file.json"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no-such-file.json"));
}

#[test]
fn sim_serves_gateways_until_stopped() {
    use std::io::{BufRead, BufReader};
    let mut child = fps()
        .args(["sim", "--fpus", "7", "--port", "0"])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // 7 FPUs sit on one gateway, but all three listen (the real driver connects to
    // three; issue 16); the header says how many there are.
    let mut gateways = None;
    let mut listening = Vec::new();
    for line in BufReader::new(child.stdout.take().unwrap()).lines() {
        let line = line.unwrap();
        if let Some(n) = line
            .split(" on ")
            .nth(1)
            .and_then(|r| r.strip_suffix(" gateways, in-process backend"))
        {
            gateways = n.parse::<usize>().ok();
        }
        if let Some(addr) = line
            .strip_prefix("gateway ")
            .and_then(|l| l.split(" listening on ").nth(1))
        {
            listening.push(addr.to_string());
        }
        if gateways.is_some_and(|g| listening.len() == g) {
            break;
        }
    }
    assert_eq!(gateways, Some(3));
    assert_eq!(listening.len(), 3, "{listening:?}");
    // A client can connect.
    for a in &listening {
        std::net::TcpStream::connect(a).unwrap();
    }
    child.kill().unwrap();
    child.wait().unwrap();
    // Bad input is named, nothing panics.
    let out = fps()
        .args(["sim", "--layout", "nowhere.cfg"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("nowhere.cfg"));
}

#[test]
fn help_everywhere() {
    for sub in [
        &["--help"][..],
        &["observe", "--help"],
        &["soak", "--help"],
        &["plan", "--help"],
        &["verify", "--help"],
        &["sim", "--help"],
        &["sync-test", "--help"],
        &["status", "--help"],
        &["calibrate", "--help"],
        &["recover", "--help"],
        &["scenario", "--help"],
        &["replay", "--help"],
        &["fpu", "--help"],
        &["conformance", "--help"],
    ] {
        let out = fps().args(sub).output().unwrap();
        assert!(out.status.success());
        assert!(String::from_utf8_lossy(&out.stdout).contains("Usage"));
    }
}

#[test]
fn an_observation_is_recorded_and_replays_identically() {
    let inst = Instrument::of(focal_plane::grid::moons_like().central(37)).unwrap();
    let set = inst.targets(None, 6.0, 2).unwrap();
    let options = ObserveOptions {
        record: Some(fps_app::record::Source::Observe {
            layout: None,
            central: Some(37),
            seed: 1,
            errors: gateway_sim::ErrorModel::none(),
        }),
        ..ObserveOptions::default()
    };
    let (obs, _, _) = run(inst, &set, &options);
    let rec = obs.recording.expect("recorded");
    assert!(rec.frames.len() > 1000);
    assert_eq!(fps_app::replay::replay(&rec).unwrap(), Ok(rec.frames.len()));
    let mut other_seed = rec.clone();
    other_seed.source = fps_app::record::Source::Observe {
        layout: None,
        central: Some(37),
        seed: 2,
        errors: gateway_sim::ErrorModel::none(),
    };
    // A different seed is a different simulator: the replay finds where it departs.
    assert!(fps_app::replay::replay(&other_seed).unwrap().is_err());
}

#[test]
fn an_observation_with_the_error_model_and_a_correction_replays_identically() {
    let inst = Instrument::of(focal_plane::grid::moons_like().central(37))
        .unwrap()
        .with_margin(fps_app::observe::MOONS_MARGIN_UM / 1000.0)
        .unwrap();
    let set = inst.targets(None, 6.0, 2).unwrap();
    let source = |errors| fps_app::record::Source::Observe {
        layout: None,
        central: Some(37),
        seed: 1,
        errors,
    };
    let options = ObserveOptions {
        record: Some(source(gateway_sim::ErrorModel::moons())),
        errors: gateway_sim::ErrorModel::moons(),
        corrections: 1,
        exposures: 3,
        lost_steps_mm: Some(0.3),
        ..ObserveOptions::default()
    };
    let (obs, _, _) = run(inst, &set, &options);
    assert_eq!(obs.corrected.len(), 1);
    assert!(obs.corrected[0].corrected > 0, "{:?}", obs.corrected);
    let rec = obs.recording.expect("recorded");
    assert_eq!(fps_app::replay::replay(&rec).unwrap(), Ok(rec.frames.len()));
    // The recording names its error model, and the replay rebuilds it.
    let text = serde_json::to_string(&rec).unwrap();
    let back: fps_app::record::RunRecording = serde_json::from_str(&text).unwrap();
    assert!(matches!(
        &back.source,
        fps_app::record::Source::Observe { errors, .. } if *errors == gateway_sim::ErrorModel::moons()
    ));
}

#[test]
fn observe_with_the_moons_error_model_corrects_and_prints_true_and_measured_accuracy() {
    let dir = tempfile::tempdir().unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_fps"))
        .args([
            "observe",
            "--errors",
            "moons",
            "--corrections",
            "1",
            "--density",
            "0.3",
        ])
        .arg("--report")
        .arg(dir.path().join("r"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let um = |line: &str| -> f64 {
        let l = stdout
            .lines()
            .find(|l| l.trim_start().starts_with(line))
            .unwrap();
        let v = l
            .split("true rms ")
            .nth(1)
            .unwrap()
            .split(' ')
            .next()
            .unwrap();
        v.parse().unwrap()
    };
    let (blind, after) = (um("blind move:"), um("after 1 correction:"));
    assert!(blind > 20.0, "the blind move errs by tens of µm: {stdout}");
    assert!(after < blind / 2.0, "the correction cuts it: {stdout}");
    assert!(stdout.contains("measured rms"), "{stdout}");
    assert!(
        stdout.contains("contacts 0") && stdout.contains("back at datum 1062"),
        "{stdout}"
    );
}

/// Seed §4.1: paths planned in advance (`fps plan`) are executed later (`fps observe
/// --paths`), verified again against the grid as the controller finds it; a file whose
/// start is not where the grid is, is refused before anything moves, naming the FPU.
#[test]
fn a_path_file_planned_earlier_is_observed_and_one_starting_elsewhere_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let paths = dir.path().join("paths.json");
    let fps = || std::process::Command::new(env!("CARGO_BIN_EXE_fps"));
    let planned = fps()
        .args(["plan", "--density", "0.3", "--out"])
        .arg(&paths)
        .output()
        .unwrap();
    assert!(planned.status.success(), "{planned:?}");
    let out = fps()
        .args(["observe", "--paths"])
        .arg(&paths)
        .arg("--report")
        .arg(dir.path().join("r"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("after 1 correction: true rms"), "{stdout}");
    assert!(stdout.contains("contacts 0"), "{stdout}");
    assert!(
        stdout.contains("planning 0.00 s"),
        "nothing planned: {stdout}"
    );

    let mut file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&paths).unwrap()).unwrap();
    let fpu14 = file["fpus"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .find(|f| f["fpu"] == 14)
        .unwrap();
    fpu14["start_steps"] = serde_json::json!([-500, 0]);
    let elsewhere = dir.path().join("elsewhere.json");
    std::fs::write(&elsewhere, file.to_string()).unwrap();
    let out = fps()
        .args(["observe", "--paths"])
        .arg(&elsewhere)
        .arg("--report")
        .arg(dir.path().join("r2"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("does not start where the grid is") && stderr.contains("FPU 14"),
        "{stderr}"
    );
    assert!(
        !stderr.contains("observation move"),
        "nothing moved: {stderr}"
    );
}

/// Issue 30 §2: `--tables measure` measures every FPU's gearbox curve from the datum
/// before the observation and plans through it, so the blind move lands several times
/// closer than the nominal counts (`--tables ignore`) on the same field; a word other
/// than stored, measure or ignore is refused before anything runs.
#[test]
fn measured_calibration_tables_bring_the_blind_move_closer() {
    let dir = tempfile::tempdir().unwrap();
    let blind = |tables: &str| -> (f64, String) {
        let stdout = succeed(
            fps()
                .args([
                    "observe",
                    "--fpus",
                    "61",
                    "--density",
                    "8",
                    "--tables",
                    tables,
                ])
                .arg("--report")
                .arg(dir.path().join(tables)),
        );
        let line = stdout
            .lines()
            .find(|l| l.trim_start().starts_with("blind move:"))
            .unwrap_or_else(|| panic!("{stdout}"));
        let rms = line.split("true rms ").nth(1).unwrap();
        (rms.split(' ').next().unwrap().parse().unwrap(), stdout)
    };
    let (without, out) = blind("ignore");
    assert!(out.contains("calibration tables: none"), "{out}");
    let (with, out) = blind("measure");
    assert!(
        out.contains("calibration tables: 61 FPUs measured (0 left without)"),
        "{out}"
    );
    assert!(
        without > 30.0,
        "nominal counts err by tens of µm: {without}"
    );
    assert!(
        with < without / 2.5,
        "tables: blind {with} µm rms, without {without} µm"
    );
    assert!(out.contains("contacts 0"), "{out}");
    let out = fps()
        .args(["observe", "--tables", "sometimes"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("`sometimes` is not stored, measure or ignore"),
        "{err}"
    );
}
