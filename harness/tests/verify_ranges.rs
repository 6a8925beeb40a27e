//! Issue 34 through the `fps` binary: `fps verify` checks every pose of every FPU against
//! the travel ranges in force, the start included, and refuses a path file whose FPU 14
//! starts (and stays) outside them, naming FPU 14, the pose, the arm, the value and the
//! limit; the path-file reader refuses hostile values, naming what and where.

use std::path::{Path, PathBuf};

mod common;

use common::{fps, refused, within};

/// Seconds a refusal may take (a debug build on a busy machine).
const QUICK: u64 = 60;

/// A path file `fps plan` writes into `dir`, its text.
fn planned(dir: &Path) -> (PathBuf, String) {
    let paths = dir.join("paths.json");
    common::succeed(fps().args(["plan", "--density", "5", "--out"]).arg(&paths));
    let text = std::fs::read_to_string(&paths).unwrap();
    (paths, text)
}

/// The planned file with FPU 14 standing still at `start` (no target), written as `name`.
fn fpu_14_at(dir: &Path, text: &str, name: &str, start: [i64; 2], first: [i64; 2]) -> PathBuf {
    let mut v: serde_json::Value = serde_json::from_str(text).unwrap();
    let fpus = v["fpus"].as_array_mut().unwrap();
    let f = fpus
        .iter_mut()
        .find(|f| f["fpu"] == 14)
        .expect("FPU 14 in the planned file");
    let segments = f["segments"].as_array().unwrap().len();
    let mut still = vec![serde_json::json!([0, 0]); segments];
    still[0] = serde_json::json!(first);
    f["segments"] = serde_json::json!(still);
    f["start_steps"] = serde_json::json!(start);
    f["target"] = serde_json::Value::Null;
    f["outcome"] = serde_json::json!("not_assigned");
    f["why"] = serde_json::json!("no target");
    let p = dir.join(name);
    std::fs::write(&p, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    p
}

#[test]
fn verify_refuses_fpu_14_starting_outside_the_driver_ranges() {
    let dir = tempfile::tempdir().unwrap();
    let (paths, text) = planned(dir.path());
    // The planned file as it is: every pose inside.
    let ok = common::succeed(fps().arg("verify").arg(&paths));
    assert!(
        ok.contains("within the driver's default safe ranges"),
        "{ok}"
    );
    // (start, the first segment, the file's name, words the refusal names). The generated
    // grid's alpha travel ends at −180°, inside the driver's −180.2°: that is the limit in
    // force.
    type Case<'a> = ([i64; 2], [i64; 2], &'a str, &'a [&'a str]);
    let cases: [Case; 6] = [
        (
            [i32::MIN.into(), i32::MIN.into()],
            [0, 0],
            "min.json",
            &[
                "at the start",
                "alpha",
                "(-2147483648 steps)",
                "below the lower limit -180.0°",
            ],
        ),
        (
            [99_999, 0],
            [0, 0],
            "alpha-high.json",
            &[
                "at the start",
                "alpha 698.0°",
                "(99999 steps)",
                "above the upper limit 159.0°",
            ],
        ),
        (
            [0, -99_999],
            [0, 0],
            "beta-low.json",
            &[
                "at the start",
                "beta -1186.0°",
                "(-99999 steps)",
                "below the lower limit -179.3°",
            ],
        ),
        (
            [-5000, 0],
            [0, 0],
            "alpha-low.json",
            &[
                "at the start",
                "alpha -223.9°",
                "(-5000 steps)",
                "below the lower limit -180.0°",
            ],
        ),
        // i32::MIN and one step further down: refused as wrapping, not wrapped.
        (
            [i32::MIN.into(), 0],
            [-1, 0],
            "wrap.json",
            &["after segment 0", "(-2147483649 steps)", "wrap"],
        ),
        // Beyond the range, one step back in: still outside at the end.
        (
            [-5000, 0],
            [1, 0],
            "not-back.json",
            &[
                "at the start",
                "(-5000 steps)",
                "-180.0°",
                "does not bring it back inside",
            ],
        ),
    ];
    for (start, first, name, words) in cases {
        let p = fpu_14_at(dir.path(), &text, name, start, first);
        let mut all = vec![name, "verification failed", "limit breach: FPU 14 "];
        all.extend_from_slice(words);
        let err = refused(fps().arg("verify").arg(&p), QUICK, &all);
        assert!(!err.contains("within the driver's"), "{err}");
        // The findings on standard output name the same.
        let out = within(fps().arg("verify").arg(&p), QUICK);
        let out = String::from_utf8_lossy(&out.stdout);
        let line = out
            .lines()
            .find(|l| l.starts_with("limit breach: FPU 14 "))
            .unwrap_or_else(|| panic!("{name}: no breach of FPU 14 in:\n{out}"));
        for w in words {
            assert!(line.contains(w), "{name}: `{w}` not in {line:?}");
        }
        assert!(!out.contains("verified, no contact"), "{out}");
    }
}

#[test]
fn verify_refuses_hostile_path_files_naming_what_and_where() {
    let dir = tempfile::tempdir().unwrap();
    let (_, text) = planned(dir.path());
    let write = |name: &str, f: &dyn Fn(&mut serde_json::Value)| {
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        f(&mut v);
        let p = dir.path().join(name);
        std::fs::write(&p, serde_json::to_string_pretty(&v).unwrap()).unwrap();
        p
    };
    let index = {
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v["fpus"]
            .as_array()
            .unwrap()
            .iter()
            .position(|f| f["fpu"] == 14)
            .unwrap()
    };
    let cases: Vec<(PathBuf, Vec<&str>)> = vec![
        (
            write("steps.json", &|v| {
                v["fpus"][index]["segments"][1] = serde_json::json!([99_999, 0])
            }),
            vec!["steps.json", "FPU 14 segment 1", "alpha 99999", "16383"],
        ),
        (
            write("long.json", &|v| {
                for f in v["fpus"].as_array_mut().unwrap() {
                    f["segments"] = serde_json::json!(vec![[0, 0]; 5000]);
                }
            }),
            vec!["long.json", "5000 segments", "256"],
        ),
        (
            write("ragged.json", &|v| {
                v["fpus"][index]["segments"].as_array_mut().unwrap().pop();
            }),
            vec!["ragged.json", "FPU 14 has", "equally long"],
        ),
        (
            write("past-i32.json", &|v| {
                v["fpus"][index]["start_steps"] = serde_json::json!([2_147_483_648u64, 0])
            }),
            vec!["past-i32.json", "2147483648", "i32", "line"],
        ),
        (
            write("nan.json", &|v| {
                v["fpus"][index]["start_steps"] = serde_json::json!(["NaN", 0])
            }),
            vec!["nan.json", "NaN", "i32", "line"],
        ),
        (
            write("negative-ms.json", &|v| {
                v["segment_ms"] = serde_json::json!(-125.0)
            }),
            vec!["negative-ms.json", "segment_ms", "-125"],
        ),
    ];
    for (p, words) in cases {
        refused(fps().arg("verify").arg(&p), QUICK, &words);
    }
}

/// A path file planned on a small grid (`fps plan --fpus 37`) names its layout
/// "… (central 37)": `fps verify` takes that grid from the name (it once refused it as
/// "no generated grid this program knows"); `--fpus` without `--layout` is refused, and
/// with `--layout` it cuts that layout the same way.
#[test]
fn verify_takes_a_small_grid_from_the_path_files_name() {
    let dir = tempfile::tempdir().unwrap();
    let paths = dir.path().join("p37.json");
    let out = within(
        fps()
            .args(["plan", "--fpus", "37", "--density", "5", "--out"])
            .arg(&paths),
        120,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = within(fps().arg("verify").arg(&paths), 60);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("generated:moons-like (central 37)"), "{text}");
    assert!(
        text.contains("37 FPUs") && text.contains(": verified"),
        "{text}"
    );
    refused(
        fps().arg("verify").arg(&paths).args(["--fpus", "37"]),
        60,
        &["--fpus goes with --layout"],
    );
}
