//! `fps campaign` as a user runs it: a small campaign, twice from the same seed, gives
//! the same runs; bad options are refused before anything runs.

mod common;

use common::{fps, refused};

/// The runs of a campaign's JSON, without the wall-clock figures.
fn runs_of(json: &std::path::Path) -> Vec<serde_json::Value> {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
    v["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let mut r = r.clone();
            r.as_object_mut().unwrap().remove("wall_s");
            r
        })
        .collect()
}

#[test]
fn a_campaign_is_reproducible_from_its_seed_and_prints_its_summary() {
    let dir = tempfile::tempdir().unwrap();
    let mut seen = Vec::new();
    for k in 0..2 {
        let json = dir.path().join(format!("c{k}.json"));
        let out = fps()
            .args([
                "campaign",
                "--runs",
                "3",
                "--seed",
                "40",
                "--max-fpus",
                "19",
            ])
            .args(["--max-faults", "2", "--max-steps", "1", "--jobs", "2"])
            .args(["--shrink-budget", "0", "--json"])
            .arg(&json)
            .arg("--out")
            .arg(dir.path().join("failures"))
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout).into_owned();
        for part in [
            "3 runs in",
            "faults injected:",
            "move results:",
            "invariant failures (runs):",
        ] {
            assert!(text.contains(part), "no `{part}` in\n{text}");
        }
        let runs = runs_of(&json);
        assert_eq!(runs.len(), 3);
        let seeds: Vec<u64> = runs.iter().map(|r| r["seed"].as_u64().unwrap()).collect();
        assert_eq!(seeds, [40, 41, 42], "run k has seed SEED + k");
        for r in &runs {
            assert!(r["fpus"].as_u64().unwrap() <= 19, "{r}");
            assert!(r["faults"].as_array().unwrap().len() <= 3, "{r}");
        }
        // Failing runs (if any) fail the command; passing ones pass it.
        let failed = runs
            .iter()
            .any(|r| !r["violations"].as_array().unwrap().is_empty());
        assert_eq!(out.status.success(), !failed, "{text}");
        seen.push(runs);
    }
    assert_eq!(seen[0], seen[1], "the same seed gives the same runs");
}

#[test]
fn bad_campaign_options_are_refused_before_anything_runs() {
    for (args, says) in [
        (vec!["--runs", "0"], "outside 1..=100000"),
        (vec!["--runs", "nan"], "not a count"),
        (vec!["--jobs", "0"], "outside 1..=64"),
        (vec!["--max-fpus", "3"], "outside 7..=1062"),
        (vec!["--min-fpus", "2000"], "outside 7..=1062"),
        (
            vec!["--min-fpus", "400", "--max-fpus", "37"],
            "--min-fpus 400 is more than --max-fpus 37",
        ),
        (vec!["--max-faults", "99"], "outside 0..=20"),
        (vec!["--max-steps", "two"], "not a whole number"),
    ] {
        refused(fps().arg("campaign").args(&args), 30, &[says]);
    }
}
