//! The scenario library passes its expectations; a recording replays without divergence
//! and a tampered one reports its first divergence; malformed scenarios are named.

use std::path::{Path, PathBuf};

mod common;

use common::fps;
use fps_app::observe::virtual_runtime;
use fps_app::record::RunRecording;
use fps_app::replay::replay;
use fps_app::scenario;

fn library() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

fn files() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(library())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

fn run(path: &Path, record: bool) -> (scenario::Outcome, Option<RunRecording>) {
    let (s, text) = fps_app::scenario::check::load(path).unwrap();
    virtual_runtime()
        .unwrap()
        .block_on(fps_app::scenario::run::run(&s, &text, &library(), record))
        .unwrap()
}

#[test]
fn every_library_scenario_passes() {
    let files = files();
    let names: Vec<String> = files
        .iter()
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    for needed in [
        "collision-mid-move",
        "pincer",
        "broken-fpu",
        "gateway-power-failure",
        "grid-power-failure",
        "crash-mid-upload",
        "crash-mid-move",
        "tcp-drop",
        "frame-loss",
        "step-loss",
        "broken-trigger",
    ] {
        assert!(names.iter().any(|n| n == needed), "library lacks {needed}");
    }
    for f in &files {
        let (o, _) = run(f, false);
        assert!(
            o.passed(),
            "{}: {:?}\n{:#?}",
            f.display(),
            o.failures,
            o.journal
        );
    }
}

#[test]
fn a_recording_replays_identically_and_a_tampered_one_diverges_where_it_was_changed() {
    let (o, rec) = run(&library().join("collision-mid-move.toml"), true);
    assert!(o.passed());
    let rec = rec.unwrap();
    assert!(rec.frames.len() > 500);
    assert_eq!(replay(&rec).unwrap(), Ok(rec.frames.len()));

    // One recorded frame changed: the replay reports exactly that frame.
    let mut tampered = rec.clone();
    let k = tampered.frames.len() / 2;
    tampered.frames[k].3[0] ^= 0x40;
    let d = replay(&tampered).unwrap().unwrap_err();
    assert_eq!(d.frame, k);
    assert_eq!(d.replayed.as_ref(), rec.frames.get(k));

    // One input byte changed (a different command sent): the run itself diverges.
    let mut tampered = rec.clone();
    let input = tampered
        .recording
        .inputs
        .iter_mut()
        .rev()
        .find_map(|i| match i {
            gateway_sim::Input::Client { bytes, .. } if bytes.len() > 8 => Some(bytes),
            _ => None,
        })
        .unwrap();
    let at = input
        .iter()
        .rposition(|&b| b == 0x03)
        .unwrap_or(input.len() - 1);
    input.truncate(at.saturating_sub(4));
    assert!(replay(&tampered).unwrap().is_err());

    // Through the command line: a file on disk, identical, then tampered.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.json");
    std::fs::write(&path, serde_json::to_string(&rec).unwrap()).unwrap();
    let ok = fps().arg("replay").arg(&path).output().unwrap();
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    assert!(String::from_utf8_lossy(&ok.stdout).contains("identical"));
    let mut bad = rec;
    bad.frames[3].2 ^= 1;
    std::fs::write(&path, serde_json::to_string(&bad).unwrap()).unwrap();
    let out = fps().arg("replay").arg(&path).output().unwrap();
    assert!(!out.status.success());
    let text = String::from_utf8_lossy(&out.stderr);
    assert!(text.contains("first divergence at frame 3"), "{text}");
    // Both frames decoded for people: when, which gateway and bus, which CAN id.
    assert!(
        text.contains("recorded: at ") && text.contains("replayed: at ") && text.contains(" bus "),
        "{text}"
    );
    assert!(!text.contains("Some(") && text.contains("CAN id"), "{text}");
}

#[test]
fn malformed_scenarios_are_named() {
    let base = "name = \"x\"\n[grid]\nfpus = 7\n[motion]\ncalibrate = { alpha_deg = 1.0, beta_deg = 1.0 }\n[expect]\nmove = \"ok\"\n";
    assert!(scenario::parse(base).is_ok());
    let unknown = base.replace("fpus = 7", "fpus = 7\ncolour = 3");
    let e = scenario::parse(&unknown).unwrap_err();
    assert!(e.contains("colour"), "{e}");
    let bad_fault = format!("faults = [\"at 10 contact 1\"]\n{base}");
    let e = scenario::parse(&bad_fault).unwrap_err();
    assert!(e.contains("faults") && e.contains("line 1"), "{e}");
    let both = base.replace("[motion]\n", "[motion]\ntargets = { density = 5.0 }\n");
    assert!(scenario::parse(&both).unwrap_err().contains("exactly one"));
    let range = base.replace("move = \"ok\"", "move = \"ok\"\nnamed = [\"4-x\"]");
    assert!(scenario::parse(&range).unwrap_err().contains("4-x"));
    // The command line names the file.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("broken.toml");
    std::fs::write(&p, unknown).unwrap();
    let out = fps().arg("scenario").arg(&p).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("broken.toml"));
}

mod never_panic {
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngSeed};

    proptest! {
        #![proptest_config(Config {
            cases: 300,
            rng_seed: RngSeed::Fixed(0x5CE0_0001),
            failure_persistence: None,
            ..Config::default()
        })]

        /// A library scenario with a line dropped or garbled parses, or names what is
        /// wrong; it never panics.
        #[test]
        fn damaged_scenarios_parse_or_name_the_problem(
            file in 0usize..11,
            line in 0usize..40,
            junk in "[ -~]{0,12}",
        ) {
            let files = super::files();
            let text = std::fs::read_to_string(&files[file % files.len()]).unwrap();
            let mut lines: Vec<&str> = text.lines().collect();
            let k = line % lines.len();
            lines[k] = &junk;
            if let Err(e) = fps_app::scenario::parse(&lines.join("\n")) {
                prop_assert!(!e.is_empty());
            }
        }

        /// `fps fpu` command lines: a request or an error, never a panic.
        #[test]
        fn fpu_command_lines_parse_or_fail_cleanly(words in proptest::collection::vec("[a-z0-9x-]{0,8}", 0..5)) {
            if let Err(e) = harness::fpu::parse(&words) {
                prop_assert!(!e.is_empty());
            }
        }
    }
}
