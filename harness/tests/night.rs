//! `fps night` as a user runs it: a small night on the central FPUs of the generated
//! grid with the MOONS error model — a field planned live, the same field kept without
//! reversing, a field planned ahead, a path file planned earlier by `fps plan`, a block
//! whose move loses power and is recovered — and bad night files refused by key.

use std::process::Command;

fn fps() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fps"))
}

/// Runs `fps night FILE --report DIR/REPORT`; its output and standard output.
fn run_night(
    dir: &std::path::Path,
    night: &std::path::Path,
    report: &str,
) -> (std::process::Output, String) {
    let out = fps()
        .arg("night")
        .arg(night)
        .arg("--report")
        .arg(dir.join(report))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    (out, stdout)
}

fn night_json(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("r/night.json")).unwrap()).unwrap()
}

#[test]
fn a_small_night_repeats_targets_without_reversing_recovers_a_failed_block_and_ends_home() {
    let dir = tempfile::tempdir().unwrap();
    let night = dir.path().join("night.toml");
    std::fs::write(
        &night,
        r#"
seed = 3
fpus = 61
corrections = 1

[[block]]
name = "live"
density = 8.0
field = 1
exposures = 2
drift_k = 0.5
scale_ppm = 20

[[block]]
name = "live again"
density = 8.0
field = 1
exposures = 2
drift_k = 0.5

[[block]]
name = "ahead"
density = 8.0
field = 2
plan = "ahead"

[[block]]
name = "power cut"
density = 8.0
field = 3
faults = """
on 2+500 power-off fpu 5
on 2+1500 power-on fpu 5
"""

[[block]]
name = "after"
density = 8.0
field = 4
"#,
    )
    .unwrap();
    let (out, stdout) = run_night(dir.path(), &night, "r");
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = night_json(dir.path());
    let blocks = r["blocks"].as_array().unwrap();
    assert_eq!(blocks.len(), 5, "{stdout}");
    // The repeat stays: no move of its own, its time only the adjustments'.
    assert_eq!(blocks[1]["stayed"], true, "{stdout}");
    assert_eq!(blocks[1]["segments"], 0);
    assert!(
        blocks[1]["virtual_s"].as_f64().unwrap() < blocks[0]["virtual_s"].as_f64().unwrap() / 4.0,
        "{stdout}"
    );
    assert_eq!(blocks[2]["kind"], "planned ahead");
    assert!(blocks[2]["failed"].is_null(), "{stdout}");
    // Every block with a move measured its blind error and corrected it.
    for b in [&blocks[0], &blocks[2], &blocks[4]] {
        let e = &b["exposures"][0];
        let blind = e["seen"]["truth"]["rms_um"].as_f64().unwrap();
        let after = e["corrected"]["truth"]["rms_um"].as_f64().unwrap();
        assert!(blind > 15.0 && after < blind / 2.0, "{stdout}");
    }
    // The drift between exposures is measured and taken out again.
    let second = &blocks[0]["exposures"][1];
    assert!(second["plate_k"].as_f64().unwrap() > 0.4);
    assert!(
        second["corrected"]["truth"]["rms_um"].as_f64().unwrap() < 15.0,
        "{stdout}"
    );
    assert!(
        blocks[3]["failed"].is_string(),
        "the power cut stops its block: {stdout}"
    );
    assert_eq!(blocks[3]["recovered"], true, "{stdout}");
    assert!(blocks[4]["failed"].is_null(), "the night goes on: {stdout}");
    assert_eq!(r["back_at_datum"], r["fpus"], "{stdout}");
    assert_eq!(r["contacts"], 0, "{stdout}");
    assert!(stdout.contains("night: 5 blocks (1 failed)"), "{stdout}");
}

#[test]
fn a_night_with_a_path_file_planned_earlier_runs_it_and_refuses_one_for_another_grid() {
    let dir = tempfile::tempdir().unwrap();
    let paths = dir.path().join("full-grid.json");
    let planned = fps()
        .args(["plan", "--density", "0.3", "--out"])
        .arg(&paths)
        .output()
        .unwrap();
    assert!(planned.status.success(), "{planned:?}");
    let night = dir.path().join("night.toml");
    std::fs::write(
        &night,
        "[[block]]\npaths = \"full-grid.json\"\n\n[[block]]\npaths = \"full-grid.json\"\n",
    )
    .unwrap();
    let (out, stdout) = run_night(dir.path(), &night, "r");
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = night_json(dir.path());
    assert_eq!(r["blocks"][0]["kind"], "path file");
    assert_eq!(r["blocks"][1]["stayed"], true, "{stdout}");
    // On a grid of 61 FPUs the same file is another grid's: refused, the night recovers.
    std::fs::write(&night, "fpus = 61\n[[block]]\npaths = \"full-grid.json\"\n").unwrap();
    let (out, stdout) = run_night(dir.path(), &night, "r2");
    assert!(stdout.contains("failed, recovered: path file"), "{stdout}");
    assert!(
        out.status.success(),
        "a recovered block ends the night home: {stdout}"
    );
}

/// A night that measures the gearbox tables at its start (`tables = "measure"`) plans
/// every block through them: its blind moves land several times closer than a night
/// that ignores them, and the report says so.
#[test]
fn a_night_with_measured_tables_lands_its_blind_moves_closer() {
    let dir = tempfile::tempdir().unwrap();
    let mut blind = Vec::new();
    for tables in ["ignore", "measure"] {
        let night = dir.path().join(format!("{tables}.toml"));
        std::fs::write(
            &night,
            format!(
                "seed = 5\nfpus = 61\ncorrections = 1\ntables = \"{tables}\"\n\n[[block]]\nname = \"one\"\ndensity = 8.0\nfield = 1\n"
            ),
        )
        .unwrap();
        let (out, stdout) = run_night(dir.path(), &night, tables);
        assert!(
            out.status.success(),
            "{stdout}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let r: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join(tables).join("night.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(r["tables"]["measured"], tables == "measure", "{stdout}");
        assert_eq!(
            r["tables"]["fpus"],
            if tables == "measure" { 61 } else { 0 },
            "{stdout}"
        );
        let e = &r["blocks"][0]["exposures"][0];
        blind.push(e["seen"]["truth"]["rms_um"].as_f64().unwrap());
        assert_eq!(r["contacts"], 0, "{stdout}");
    }
    assert!(
        blind[1] < blind[0] / 2.5,
        "blind rms with tables {} µm, without {} µm",
        blind[1],
        blind[0]
    );
}

#[test]
fn bad_night_files_are_refused_naming_the_block_and_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let cases: &[(&str, &[&str])] = &[
        ("", &["no `[[block]]`"]),
        ("[[block]]\n", &["block 1", "targets", "density", "paths"]),
        (
            "[[block]]\ndensity = 2.0\npaths = \"p.json\"\n",
            &["block 1", "only one"],
        ),
        ("[[block]]\ndensity = -1.0\n", &["block 1", "`density`"]),
        (
            "[[block]]\ndensity = 2.0\nexposures = 0\n",
            &["block 1", "`exposures`"],
        ),
        (
            "[[block]]\ndensity = 2.0\n[[block]]\ndensity = 2.0\ndrift_k = nan\n",
            &["block 2", "`drift_k`"],
        ),
        (
            "[[block]]\ndensity = 2.0\nplan = \"soon\"\n",
            &["block 1", "`plan`"],
        ),
        (
            "[[block]]\ndensity = 2.0\nfaults = \"at 0 explode fpu 1\"\n",
            &["block 1", "`faults`"],
        ),
        (
            "errors = \"rough\"\n[[block]]\ndensity = 2.0\n",
            &["`errors`", "rough"],
        ),
        (
            "tables = \"sometimes\"\n[[block]]\ndensity = 2.0\n",
            &["`tables`", "sometimes"],
        ),
        ("[[block]]\ndensity = 2.0\ncolour = 3\n", &["colour"]),
        (
            "[[block]]\ntargets = \"missing.json\"\n",
            &["block 1", "missing.json"],
        ),
    ];
    for (k, (text, words)) in cases.iter().enumerate() {
        let night = dir.path().join(format!("bad{k}.toml"));
        std::fs::write(&night, text).unwrap();
        let report = dir.path().join(format!("r{k}"));
        let out = fps()
            .arg("night")
            .arg(&night)
            .arg("--report")
            .arg(&report)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{text:?} was accepted");
        for w in *words {
            assert!(stderr.contains(w), "{text:?}: {stderr} lacks {w}");
        }
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    let missing = fps()
        .args(["night", "no-such-night.toml"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&missing.stderr).contains("no-such-night.toml"));
}
