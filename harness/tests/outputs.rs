//! What a person reads from the `fps` command line (issue 15, part 1): one FPU numbering
//! (layout ids, driver ids beside them), tables and words instead of `Debug` output, plain
//! logs off a terminal, where every file went, output paths checked before the work,
//! why an FPU is off target, which layout `verify` took, help that names its files, and
//! pictures with legends, tooltips and a scale bar that a browser opens quickly.

use std::path::{Path, PathBuf};

mod common;

use common::{Sim, fps, refused, succeed, within};

fn data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/moons")
}

/// Seconds a refusal may take: the point is that nothing plans, moves or runs first.
const QUICK: u64 = 30;

/// A regular file, so that any folder "inside" it cannot be created.
fn blocker(dir: &Path) -> PathBuf {
    let f = dir.join("not-a-folder");
    std::fs::write(&f, "").unwrap();
    f
}

#[test]
fn unwritable_outputs_are_refused_before_the_work_starts() {
    let dir = tempfile::tempdir().unwrap();
    let b = blocker(dir.path());
    let scenario = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/pincer.toml");
    let cases: Vec<(Vec<std::ffi::OsString>, &str)> = vec![
        (
            vec!["plan".into(), "--out".into(), b.join("p.json").into()],
            "--out",
        ),
        (
            vec!["plan".into(), "--svg".into(), b.join("p.svg").into()],
            "--svg",
        ),
        (
            vec!["observe".into(), "--report".into(), b.join("r").into()],
            "--report",
        ),
        (
            vec!["observe".into(), "--record".into(), b.join("r.json").into()],
            "--record",
        ),
        (
            vec![
                "sync-test".into(),
                "--runs".into(),
                "3".into(),
                "--report".into(),
                b.join("s").into(),
            ],
            "--report",
        ),
        (
            vec![
                "scenario".into(),
                scenario.clone().into(),
                "--report".into(),
                b.join("x").into(),
            ],
            "--report",
        ),
    ];
    for (args, option) in cases {
        let mut cmd = fps();
        cmd.args(&args).current_dir(dir.path());
        let name = b.display().to_string();
        refused(&mut cmd, QUICK, &[option, &name]);
        // Nothing was planned, observed or run first: those print their results.
        let out = within(fps().args(&args).current_dir(dir.path()), QUICK);
        assert!(
            out.stdout.is_empty(),
            "{args:?} worked before refusing: {}",
            String::from_utf8_lossy(&out.stdout)
        );
    }
}

/// The numbers of "… (1056 targets: 128 dropped in conflict, 7 beyond reach), …".
fn counts(line: &str) -> (usize, usize) {
    let num = |before: &str| -> usize {
        let head = line.split(before).next().unwrap();
        head.rsplit(' ').next().unwrap().parse().unwrap()
    };
    (num(" dropped in conflict"), num(" beyond reach"))
}

#[test]
fn plan_counts_and_explains_the_fpus_off_target_says_where_it_wrote_and_draws_for_people() {
    let dir = tempfile::tempdir().unwrap();
    let paths = dir.path().join("paths.json");
    let svg = dir.path().join("end.svg");
    let out = succeed(
        fps()
            .args(["plan", "--density", "5", "--out"])
            .arg(&paths)
            .arg("--svg")
            .arg(&svg),
    );
    assert!(
        out.contains(&format!("wrote {}, {}", paths.display(), svg.display())),
        "{out}"
    );
    let (conflict, beyond) = counts(out.lines().next().unwrap());
    assert!(
        conflict > 0 && beyond > 0,
        "the default field has both: {out}"
    );
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&paths).unwrap()).unwrap();
    let fpus = file["fpus"].as_array().unwrap();
    let why = |f: &serde_json::Value| f["why"].as_str().unwrap_or("").to_string();
    let in_conflict: Vec<&serde_json::Value> = fpus
        .iter()
        .filter(|f| why(f).starts_with("conflict with FPU "))
        .collect();
    let out_of_reach: Vec<&serde_json::Value> =
        fpus.iter().filter(|f| why(f) == "beyond reach").collect();
    assert_eq!(in_conflict.len(), conflict);
    assert_eq!(out_of_reach.len(), beyond);
    let ids: Vec<u64> = fpus.iter().map(|f| f["fpu"].as_u64().unwrap()).collect();
    for f in in_conflict.iter().chain(&out_of_reach) {
        assert!(f["target"].is_object(), "the target is kept: {f}");
        if let Some(other) = why(f).strip_prefix("conflict with FPU ") {
            assert!(ids.contains(&other.parse().unwrap()), "{f}");
        }
    }
    assert!(
        fpus.iter()
            .filter(|f| f["outcome"] == "reached")
            .all(|f| f.get("why").is_none())
    );
    // verify without --layout takes the generated grid the file names, and says so.
    let verified = succeed(fps().arg("verify").arg(&paths));
    assert!(
        verified.starts_with(
            "layout generated:moons-like (the generated grid, named by the path file)"
        ),
        "{verified}"
    );
    // The end picture: a legend, a scale bar, an FPU's ids and why on hover, a fitting
    // title, small enough for a browser.
    let text = std::fs::read_to_string(&svg).unwrap();
    for part in [
        "FPU: on target</text>",
        "target reached</text>",
        " mm</text>",
        "<title>FPU ",
        "(driver ",
        "beyond reach</title>",
        "planned FPUs on target",
    ] {
        assert!(text.contains(part), "{part} not in the picture");
    }
    assert!(text.len() < 1_000_000, "{} bytes", text.len());
}

#[test]
fn verify_takes_the_layout_file_the_path_file_names_and_says_which() {
    let dir = tempfile::tempdir().unwrap();
    let cases = data().join("testcases");
    let layout = cases.join("config_19fp_cases.cfg");
    let paths = dir.path().join("paths.json");
    succeed(
        fps()
            .args(["plan", "--layout"])
            .arg(&layout)
            .arg("--targets")
            .arg(cases.join("targets_19fp_case_3.txt"))
            .arg("--out")
            .arg(&paths),
    );
    let out = succeed(fps().arg("verify").arg(&paths));
    assert!(
        out.contains("config_19fp_cases.cfg (named by the path file)") && out.contains("verified"),
        "{out}"
    );
    let out = succeed(fps().arg("verify").arg(&paths).arg("--layout").arg(&layout));
    assert!(out.contains("(--layout)"), "{out}");
    // A named layout that is not here is refused, naming it and --layout.
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&paths).unwrap()).unwrap();
    v["layout"] = serde_json::json!("elsewhere/config_19fp_cases.cfg");
    let moved = dir.path().join("moved.json");
    std::fs::write(&moved, v.to_string()).unwrap();
    refused(
        fps().arg("verify").arg(&moved),
        QUICK,
        &["moved.json", "elsewhere/config_19fp_cases.cfg", "--layout"],
    );
}

#[test]
fn help_lists_the_report_files_the_fault_script_documentation_and_15_buses() {
    let help = |args: &[&str]| succeed(fps().args(args));
    let observe = help(&["observe", "--help"]);
    for f in ["summary.json", "paths.json", "focal-plane.svg", "paths.svg"] {
        assert!(observe.contains(f), "{f} not in observe --help:\n{observe}");
    }
    let sim = help(&["sim", "--help"]);
    assert!(sim.contains("README, section \"Fault scripts\""), "{sim}");
    assert!(!sim.contains("crate::"), "{sim}");
    let top = help(&["--help"]);
    assert!(top.contains("15 buses"), "{top}");
    let fpu = help(&["fpu", "--help"]);
    assert!(
        fpu.contains("buses 0..4 of each gateway: 15 buses"),
        "{fpu}"
    );
    let readme =
        std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../README.md"))
            .unwrap();
    assert!(readme.contains("15 CAN buses"));
    assert!(
        readme.contains("### Fault scripts"),
        "the section sim --help names"
    );
}

#[test]
fn status_prints_a_table_with_who_needs_attention_and_logs_without_colour_off_a_terminal() {
    let sim = Sim::start("7");
    let db = tempfile::tempdir().unwrap();
    let run = |extra: &[&str]| {
        within(
            fps()
                .args(["status", "--gateways", &sim.address, "--fpus", "7", "--db"])
                .arg(db.path())
                .args(["--log-level", "info"])
                .args(extra),
            60,
        )
    };
    let out = run(&[]);
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{stderr}");
    assert!(!stderr.is_empty(), "info logs expected on standard error");
    assert!(
        !stderr.contains('\u{1b}'),
        "colour codes in a piped log:\n{stderr}"
    );
    assert!(
        stdout.starts_with("7 FPUs (generated:moons-like"),
        "{stdout}"
    );
    assert!(
        stdout.contains("state") && stdout.contains("FPS: "),
        "{stdout}"
    );
    assert!(stdout.contains("needing attention: 7 FPUs"), "{stdout}");
    assert!(stdout.contains("new to the database"), "{stdout}");
    assert!(
        !stdout.contains("FpsStatus") && !stdout.contains("α steps"),
        "{stdout}"
    );
    let out = run(&["--positions"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("α steps"), "{stdout}");
    let rows = stdout
        .lines()
        .skip_while(|l| !l.contains("α steps"))
        .skip(1)
        .count();
    assert_eq!(rows, 7, "one row per FPU:\n{stdout}");
    // Calibration and recovery say where the FPUs are and which FPS states hold, in words.
    let session = |cmd: &[&str]| {
        succeed(
            fps()
                .args(cmd)
                .args(["--gateways", &sim.address, "--fpus", "7", "--db"])
                .arg(db.path())
                .args(["--log-level", "warn"]),
        )
    };
    let out = session(&[
        "calibrate",
        "--alpha-deg",
        "10",
        "--beta-deg",
        "5",
        "--adopt-counts",
    ]);
    assert!(
        out.contains("calibration move done: 7 FPUs, all at alpha ")
            && out.contains(" steps (")
            && !out.contains("Some("),
        "{out}"
    );
    let out = session(&["recover"]);
    assert!(out.contains("recovered: INITIALISED, KNOWN, SAFE"), "{out}");
}

#[test]
fn summary_json_names_what_start_found_by_layout_and_driver_id() {
    use fps_app::observe::{self, ObserveOptions};
    use fps_app::setup::Instrument;
    let layout = focal_plane::grid::moons_like().central(19);
    let inst = Instrument::of(layout.clone()).unwrap();
    let set = inst.targets(None, 6.0, 3).unwrap();
    let (obs, _, _) = observe::virtual_runtime()
        .unwrap()
        .block_on(observe::observe(
            std::sync::Arc::new(inst),
            observe::Arrival::Targets(&set),
            &ObserveOptions::default(),
        ))
        .unwrap();
    let v = serde_json::to_value(&obs).unwrap();
    // A fresh database: every FPU is new, listed by both numbers.
    let new = v["start"]["new"].as_array().unwrap();
    assert_eq!(new.len(), 19);
    for (d, f) in new.iter().enumerate() {
        assert_eq!(f["driver"], serde_json::json!(d), "{f}");
        assert_eq!(f["fpu"], serde_json::json!(layout.units[d].id), "{f}");
    }
}

#[test]
fn scenario_reports_name_fpus_by_layout_and_driver_id_and_say_where_they_are() {
    let dir = tempfile::tempdir().unwrap();
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/collision-mid-move.toml");
    let report = dir.path().join("report");
    let out = succeed(
        fps()
            .arg("scenario")
            .arg(&file)
            .arg("--report")
            .arg(&report),
    );
    let json = report.join("collision-mid-move.json");
    let snapshot = report.join("collision-mid-move-snapshot.svg");
    assert!(
        out.contains(&format!(
            "report: {}, {}",
            json.display(),
            snapshot.display()
        )),
        "{out}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let layout = focal_plane::grid::moons_like().central(7);
    // The scenario names driver ids 0 and 1.
    for (k, d) in [0usize, 1].into_iter().enumerate() {
        assert_eq!(v["named"][k]["driver"], serde_json::json!(d), "{v}");
        assert_eq!(
            v["named"][k]["fpu"],
            serde_json::json!(layout.units[d].id),
            "{v}"
        );
    }
    assert!(v["fpu_numbering"].as_str().unwrap().contains("layout id"));
    let error = v["error"].as_str().unwrap();
    assert!(
        error.contains(&format!(
            "(layout ids {}, {}",
            layout.units[0].id, layout.units[1].id
        )),
        "{error}"
    );
    // The journal names FPUs by layout id too, the driver id beside it.
    let journal: Vec<&str> = v["journal"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_str().unwrap())
        .collect();
    let (a, b) = (layout.units[0].id, layout.units[1].id);
    assert!(
        journal
            .iter()
            .any(|l| l.contains("collision on FPU 0, 1")
                && l.contains(&format!("(layout ids {a}, {b}"))),
        "{journal:?}"
    );
    assert!(
        journal
            .iter()
            .any(|l| l.starts_with(&format!("free: FPU {a} (driver 0) "))),
        "{journal:?}"
    );
    let svg = std::fs::read_to_string(&snapshot).unwrap();
    assert!(svg.contains("FPU named by the error</text>"), "a legend");
    assert!(
        svg.contains(&format!(
            "<title>FPU {} (driver 0): named by the error",
            layout.units[0].id
        )),
        "hover ids"
    );
}

#[test]
fn the_paths_picture_of_the_whole_grid_is_small_and_explains_itself() {
    use fps_app::setup::{Instrument, Planner};
    let inst = Instrument::load(None).unwrap();
    let set = inst.targets(None, 5.0, 1).unwrap();
    let problem = inst.problem(&set);
    let plan = inst.plan(&problem, Planner::Scrooge, 1).unwrap();
    let svg = fps_app::report::paths_svg(&inst, &problem, &plan, "paths");
    // 5.3 MB before the tracks were simplified and the styles shared.
    assert!(svg.len() < 1_300_000, "{} bytes", svg.len());
    for part in [
        "FPU at the start of the move</text>",
        "fibre track: on target</text>",
        "planned target</text>",
        " mm</text>",
        "<title>FPU 1 (driver 0): ",
        "<title>fibre track of FPU ",
        "<title>target of FPU ",
        "<style>",
    ] {
        assert!(svg.contains(part), "{part} not in the picture");
    }
}

#[test]
fn sync_test_says_where_it_wrote() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("sync");
    let out = succeed(
        fps()
            .args(["sync-test", "--runs", "3", "--report"])
            .arg(&report),
    );
    assert!(
        out.contains(&format!(
            "wrote {}, {}",
            report.join("sync.json").display(),
            report.join("sync-histogram.svg").display()
        )),
        "{out}"
    );
}

#[test]
fn an_observation_stopped_by_a_collision_names_the_fpus_by_layout_id_too() {
    use fps_app::observe::{self, ObserveOptions};
    use fps_app::setup::Instrument;
    let layout = focal_plane::grid::moons_like().central(19);
    let inst = Instrument::of(layout.clone()).unwrap();
    let set = inst.targets(None, 6.0, 3).unwrap();
    let options = ObserveOptions {
        faults: gateway_sim::parse_script("on 2+500 contact 0 1").unwrap(),
        ..ObserveOptions::default()
    };
    let e = observe::virtual_runtime()
        .unwrap()
        .block_on(observe::observe(
            std::sync::Arc::new(inst),
            observe::Arrival::Targets(&set),
            &options,
        ))
        .unwrap_err()
        .to_string();
    let (a, b) = (layout.units[0].id, layout.units[1].id);
    assert!(e.contains("collision on FPU 0, 1"), "{e}");
    assert!(e.contains(&format!("(layout ids {a}, {b}")), "{e}");
}
