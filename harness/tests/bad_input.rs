//! Bad input through the `fps` binary, as a user gives it (issue 13, part 1): every case
//! is refused quickly with a message naming what is wrong and where, exit status non-zero,
//! no panic and no hang.

use std::path::{Path, PathBuf};

mod common;

use common::{fps, refused, within};

fn moons(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data/moons")
        .join(rel)
}

/// The real 2016 layout with one keyword's value replaced, written into `dir`; returns the
/// file and the line (1-based) of the keyword.
fn layout_with(dir: &Path, key: &str, value: &str) -> (PathBuf, usize) {
    let real = std::fs::read_to_string(moons("layout/mpmcfgINSfps_2016_07_25.cfg")).unwrap();
    let mut line = 0;
    let text: Vec<String> = real
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if l.starts_with(&format!("{key} ")) {
                line = i + 1;
                format!("{key} {value};")
            } else {
                l.to_string()
            }
        })
        .collect();
    assert!(line > 0, "{key} not in the layout");
    let path = dir.join(format!("{}-{value}.cfg", key.replace('.', "_")));
    std::fs::write(&path, text.join("\n")).unwrap();
    (path, line)
}

/// Seconds a refusal may take (generous for a debug build on a busy machine; the point is
/// that nothing plans, moves or hangs first).
const QUICK: u64 = 30;

#[test]
fn degenerate_or_absurd_zone_sizes_are_refused_when_the_layout_is_read() {
    let dir = tempfile::tempdir().unwrap();
    for (key, value) in [
        ("INS.POS.WIDTH2", "0.000"),
        ("INS.POS.LENGTH2", "1e20"),
        ("INS.POS.SAFETY", "-10"),
        ("INS.POS.B1", "500"),
    ] {
        let (file, line) = layout_with(dir.path(), key, value);
        let at = format!("{}:{line}", file.display());
        let out = dir.path().join("paths.json");
        refused(
            fps()
                .arg("plan")
                .arg("--layout")
                .arg(&file)
                .arg("--out")
                .arg(&out),
            QUICK,
            &[&at, key],
        );
        refused(
            fps().args(["sim", "--port", "0", "--layout"]).arg(&file),
            QUICK,
            &[&at, key],
        );
        refused(
            fps()
                .args(["sync-test", "--runs", "1", "--layout"])
                .arg(&file),
            QUICK,
            &[&at, key],
        );
    }
}

#[test]
fn an_empty_or_oversized_grid_is_refused() {
    refused(
        fps().args(["sim", "--port", "0", "--fpus", "0"]),
        QUICK,
        &["--fpus", "0"],
    );
    refused(
        fps().args(["sim", "--port", "0", "--fpus", "100000"]),
        QUICK,
        &["--fpus", "100000", "1062"],
    );
    let dir = tempfile::tempdir().unwrap();
    // The controller's commands read --fpus the same way.
    for cmd in ["status", "recover"] {
        for n in ["0", "100000"] {
            refused(
                fps()
                    .args([cmd, "--gateways", "127.0.0.1:1", "--fpus", n, "--db"])
                    .arg(dir.path().join("db")),
                QUICK,
                &["--fpus", n],
            );
        }
    }
    refused(
        fps().args([
            "fpu",
            "--gateways",
            "127.0.0.1:1",
            "--fpus",
            "0",
            "--fpu",
            "0",
            "ping",
        ]),
        QUICK,
        &["--fpus", "0"],
    );
    let s = dir.path().join("empty.toml");
    std::fs::write(
        &s,
        "name = \"empty\"\n[grid]\nfpus = 0\n[motion]\ncalibrate = { alpha_deg = 10.0, beta_deg = 10.0 }\n[expect]\nmove = \"ok\"\n",
    )
    .unwrap();
    refused(
        fps().arg("scenario").arg(&s),
        QUICK,
        &["empty.toml", "fpus"],
    );
}

#[test]
fn unbounded_or_nan_numbers_are_refused_naming_the_option() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("paths.json");
    for d in ["1e12", "nan", "inf", "-1", "0"] {
        refused(
            fps().args(["plan", "--density", d, "--out"]).arg(&out),
            QUICK,
            &["--density", d],
        );
    }
    refused(
        fps()
            .args(["observe", "--density", "nan", "--report"])
            .arg(dir.path()),
        QUICK,
        &["--density", "nan"],
    );
    for a in ["1e9", "nan", "-inf"] {
        refused(
            fps()
                .args(["calibrate", "--gateways", "127.0.0.1:1", "--db", "unused"])
                .arg(format!("--alpha-deg={a}"))
                .args(["--beta-deg", "1"]),
            QUICK,
            &["--alpha-deg", a],
        );
    }
    refused(
        fps().args(["sync-test", "--runs", "0"]),
        QUICK,
        &["--runs", "0"],
    );
    refused(
        fps().args(["sync-test", "--threshold-ms", "nan"]),
        QUICK,
        &["--threshold-ms"],
    );
    assert!(!dir.path().join("paths.json").exists());
}

/// A scenario file with `base` changed by `edit`, written into `dir`.
fn scenario(dir: &Path, name: &str, edit: impl Fn(&str) -> String) -> PathBuf {
    let base = "name = \"x\"\nfaults = []\n[grid]\nfpus = 7\n[motion]\ncalibrate = { alpha_deg = 10.0, beta_deg = 10.0 }\n[expect]\nmove = \"ok\"\n";
    let p = dir.join(name);
    std::fs::write(&p, edit(base)).unwrap();
    p
}

#[test]
fn scenario_numbers_expectations_and_faults_are_checked_when_the_file_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, String, &[&str]); 8] = [
        (
            "huge.toml",
            "alpha_deg = 1e9".into(),
            &["alpha_deg", "1000000000"],
        ),
        ("nan.toml", "alpha_deg = nan".into(), &["alpha_deg", "NaN"]),
        ("beta.toml", "beta_deg = inf".into(), &["beta_deg", "inf"]),
        (
            "flying.toml",
            "move = \"flying\"".into(),
            &["move", "flying"],
        ),
        (
            "fault.toml",
            "faults = [\"at 100 contact 3 999\"]".into(),
            &["faults", "FPU 999", "does not exist"],
        ),
        ("broken.toml", "broken = [7]".into(), &["broken", "FPU 7"]),
        (
            "master.toml",
            "faults = [\"at 1 power-on grid\", \"at 100 broken-trigger 0\"]".into(),
            &["faults", "line 2", "SYNC master"],
        ),
        (
            "density.toml",
            "calibrate = { alpha_deg = 10.0, beta_deg = 10.0 }".into(),
            &["density", "1000000000000"],
        ),
    ];
    for (name, change, words) in cases {
        let p = scenario(dir.path(), name, |b| match name {
            "huge.toml" | "nan.toml" => b.replace("alpha_deg = 10.0", &change),
            "beta.toml" => b.replace("beta_deg = 10.0", &change),
            "flying.toml" => b.replace("move = \"ok\"", &change),
            "fault.toml" | "master.toml" => b.replace("faults = []", &change),
            "broken.toml" => b.replace("faults = []", &change),
            _ => b.replace(
                &change,
                "targets = { density = 1e12, seed = 1, planner = \"scrooge\" }",
            ),
        });
        let mut all = vec![name];
        all.extend_from_slice(words);
        refused(fps().arg("scenario").arg(&p), QUICK, &all);
    }
}

#[test]
fn an_observation_with_nothing_reachable_says_so_and_moves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("far.json");
    std::fs::write(
        &t,
        r#"{"format":"moons-fps-targets","version":1,"layout":"generated:moons-like","targets":[]}"#,
    )
    .unwrap();
    let report = dir.path().join("report");
    let err = refused(
        fps()
            .arg("observe")
            .arg("--targets")
            .arg(&t)
            .arg("--report")
            .arg(&report),
        QUICK,
        &["nothing to observe", "no FPU was moved"],
    );
    assert!(!err.contains("empty waveform"), "{err}");
    refused(
        fps()
            .arg("plan")
            .arg("--targets")
            .arg(&t)
            .arg("--out")
            .arg(dir.path().join("p.json")),
        QUICK,
        &["nothing to observe"],
    );
}

#[test]
fn gateway_ports_past_65535_are_refused_and_a_busy_port_is_named() {
    refused(
        fps().args(["sim", "--port", "65535"]),
        QUICK,
        &["65535", "65533"],
    );
    // (The default grid has three gateways.) Gateway 2's port busy: the error names it,
    // not gateway 0's.
    for _ in 0..20 {
        let busy = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let p = busy.local_addr().unwrap().port();
        if p < 1026 {
            continue;
        }
        let free = |q: u16| std::net::TcpListener::bind(("127.0.0.1", q)).is_ok();
        if !(free(p - 2) && free(p - 1)) {
            continue;
        }
        let base = (p - 2).to_string();
        let err = refused(
            fps().args(["sim", "--port", &base]),
            QUICK,
            &[&format!("127.0.0.1:{p}"), "gateway 2"],
        );
        assert!(!err.contains(&format!(":{base} ")), "{err}");
        return;
    }
    panic!("no free run of three ports found");
}

#[test]
fn verify_checks_the_layout_and_segment_duration_a_path_file_claims() {
    let dir = tempfile::tempdir().unwrap();
    let paths = dir.path().join("paths.json");
    common::succeed(fps().args(["plan", "--density", "5", "--out"]).arg(&paths));
    common::succeed(fps().arg("verify").arg(&paths));
    let text = std::fs::read_to_string(&paths).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["segment_ms"] = serde_json::json!(10.0);
    let p10 = dir.path().join("p10.json");
    std::fs::write(&p10, v.to_string()).unwrap();
    refused(
        fps().arg("verify").arg(&p10),
        QUICK,
        &["p10.json", "segment_ms", "10"],
    );
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["layout"] = serde_json::json!("../shared/data/moons/layout/mpmcfgINSfps_2016_07_25.cfg");
    let other = dir.path().join("other.json");
    std::fs::write(&other, v.to_string()).unwrap();
    refused(
        fps().arg("verify").arg(&other),
        QUICK,
        &["other.json", "layout", "mpmcfgINSfps_2016_07_25.cfg"],
    );
}

#[test]
fn replay_refuses_a_recording_of_another_version() {
    let dir = tempfile::tempdir().unwrap();
    let s = scenario(dir.path(), "small.toml", |b| b.to_string());
    let rec = dir.path().join("run.json");
    common::succeed(fps().arg("scenario").arg(&s).arg("--record").arg(&rec));
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&rec).unwrap()).unwrap();
    v["version"] = serde_json::json!(7);
    std::fs::write(&rec, v.to_string()).unwrap();
    let err = refused(
        fps().arg("replay").arg(&rec),
        QUICK,
        &["run.json", "version", "7"],
    );
    assert!(!err.contains("identical"), "{err}");
}

#[test]
fn fps_fpu_refuses_unknown_words_before_sending_and_fails_without_a_reply() {
    let sim = common::Sim::start("7");
    let fpu = |args: &[&str]| {
        let mut c = fps();
        c.args(["fpu", "--gateways", &sim.address, "--fpus", "7"])
            .args(args);
        c
    };
    refused(
        &mut fpu(&["--fpu", "0", "datum", "sideways"]),
        QUICK,
        &["sideways"],
    );
    refused(
        &mut fpu(&["--fpu", "0", "segment", "10", "10", "frist"]),
        QUICK,
        &["frist"],
    );
    refused(
        &mut fpu(&["--fpu", "0", "ping", "extra", "stuff"]),
        QUICK,
        &["extra"],
    );
    refused(
        &mut fpu(&["--fpu", "0", "datum", "cw", "acw"]),
        QUICK,
        &["cw", "acw"],
    );
    // Nothing was sent: FPU 0 never searched for its datum.
    let out = common::succeed(&mut fpu(&["--fpu", "0", "ping"]));
    assert!(out.contains("PingFpu") && !out.contains("AtDatum"), "{out}");
    // No connection, and no reply (FPU 8 is not on the 7-FPU grid): non-zero.
    refused(
        fps().args([
            "fpu",
            "--gateways",
            "127.0.0.1:1",
            "--fpus",
            "7",
            "--fpu",
            "0",
            "ping",
        ]),
        QUICK,
        &["no connection"],
    );
    // The gateway already has a client, so it closes this one: no connection, non-zero.
    {
        let _first = std::net::TcpStream::connect(&sim.address).unwrap();
        std::thread::sleep(std::time::Duration::from_millis(200));
        refused(&mut fpu(&["--fpu", "0", "ping"]), QUICK, &["no connection"]);
    }
    std::thread::sleep(std::time::Duration::from_millis(200));
    refused(
        fps().args([
            "fpu",
            "--gateways",
            &sim.address,
            "--fpus",
            "9",
            "--fpu",
            "8",
            "ping",
        ]),
        QUICK,
        &["no reply"],
    );
}

#[test]
fn a_truncated_status_database_is_refused_by_observe_without_a_crash() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("db");
    {
        let d = controller::db::StatusDb::open(&db).unwrap();
        let records: Vec<_> = (0..50)
            .map(|i| controller::db::FpuRecord::new(&format!("S{i:05}"), -180.0, 0.0))
            .collect();
        d.put(&records).unwrap();
    }
    let data = db.join("data.mdb");
    let full = std::fs::read(&data).unwrap();
    for len in [0, 8192, full.len() - 4096] {
        std::fs::write(&data, &full[..len]).unwrap();
        let err = refused(
            fps()
                .arg("observe")
                .arg("--db")
                .arg(&db)
                .arg("--report")
                .arg(dir.path().join("r")),
            QUICK,
            &["data.mdb", "damaged", "backup"],
        );
        assert!(!err.contains("initialise"), "{err}");
        assert_eq!(std::fs::metadata(&data).unwrap().len(), len as u64);
    }
}

/// Issue 34 §3: records carry a checksum. A database whose FPU records are all damaged
/// (every copy of every record loses the `:` after "alpha") is not refused whole: each
/// damaged record is named by its FPU's serial number and quarantined, the FPU is new to
/// the database and UNKNOWN until metrology places it — here the in-process camera does,
/// and the observation goes on; the next run finds a sound database.
#[test]
fn a_damaged_record_is_named_by_its_fpu_serial_and_quarantined() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("db");
    let observe = |report: &str| {
        let mut c = fps();
        c.args(["observe", "--fpus", "37", "--density", "8", "--db"])
            .arg(&db)
            .arg("--report")
            .arg(dir.path().join(report));
        c
    };
    common::succeed(&mut observe("r1"));
    let data = db.join("data.mdb");
    let mut bytes = std::fs::read(&data).unwrap();
    let mut flipped = 0;
    for k in 0..bytes.len().saturating_sub(8) {
        if &bytes[k..k + 8] == b"\"alpha\":" {
            bytes[k + 7] = b';';
            flipped += 1;
        }
    }
    assert!(flipped > 0);
    std::fs::write(&data, &bytes).unwrap();
    let out = within(&mut observe("r2"), 120);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    for w in [
        "the fpu record `S",
        "is damaged (checksum mismatch",
        "quarantined",
        "UNKNOWN until metrology places it",
    ] {
        assert!(err.contains(w), "{w}: {err}");
    }
    assert_eq!(err.matches("is damaged").count(), 37, "{err}");
    let out = within(&mut observe("r3"), 120);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && !err.contains("damaged"), "{err}");
}

/// Issue 16, fix 2: `fps sim --faults` refuses a script whose contact names two FPUs that
/// are not neighbours, naming the file, the line and why, before it listens.
#[test]
fn sim_refuses_a_contact_fault_between_fpus_that_are_not_neighbours() {
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("apart.faults");
    std::fs::write(
        &script,
        "# far apart\nat 10 power-off fpu 3\nat 20 contact 0 1050\n",
    )
    .unwrap();
    refused(
        fps().args(["sim", "--port", "0", "--faults"]).arg(&script),
        QUICK,
        &["apart.faults", "line 3", "not neighbours"],
    );
}

#[test]
fn output_into_a_pipe_closed_early_ends_quietly() {
    use std::io::{BufRead, BufReader};
    use std::process::Stdio;
    // `fps campaign … | head -1`: the reader goes away after one line.
    let dir = tempfile::tempdir().unwrap();
    let mut child = fps()
        .args(["campaign", "--runs", "40", "--max-fpus", "7", "--jobs", "1"])
        .arg("--out")
        .arg(dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert!(first.starts_with("[1/40]"), "{first}");
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(
        common::ended_quietly_on_a_closed_pipe(out.status),
        "{:?}: {stderr}",
        out.status
    );
}

#[test]
fn observe_refuses_corrections_and_error_models_it_cannot_honour() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report");
    let observe = |args: &[&str]| {
        let mut c = fps();
        c.arg("observe").args(args).arg("--report").arg(&report);
        c
    };
    refused(
        &mut observe(&["--corrections", "11"]),
        QUICK,
        &["--corrections", "11"],
    );
    refused(
        &mut observe(&["--corrections=-1"]),
        QUICK,
        &["--corrections", "-1"],
    );
    refused(
        &mut observe(&["--errors", "rough"]),
        QUICK,
        &["--errors", "rough"],
    );
    refused(
        &mut observe(&["--errors", "moons", "--gateways", "127.0.0.1:9"]),
        QUICK,
        &["--errors", "in-process simulator"],
    );
    refused(
        &mut observe(&["--corrections", "1", "--gateways", "127.0.0.1:9"]),
        QUICK,
        &["--corrections", "--metrology"],
    );
    refused(
        &mut observe(&["--exposures", "0"]),
        QUICK,
        &["--exposures", "0"],
    );
    refused(
        &mut observe(&["--margin-um", "1001"]),
        QUICK,
        &["--margin-um", "1001"],
    );
    refused(
        &mut observe(&["--margin-um", "NaN"]),
        QUICK,
        &["--margin-um", "NaN"],
    );
    let missing = dir.path().join("no-such-paths.json");
    refused(
        &mut observe(&["--paths", missing.to_str().unwrap()]),
        QUICK,
        &["--paths", "no-such-paths.json"],
    );
    let junk = dir.path().join("junk.json");
    std::fs::write(&junk, "{\"format\": 7}").unwrap();
    refused(
        &mut observe(&["--paths", junk.to_str().unwrap()]),
        QUICK,
        &["--paths", "junk.json"],
    );
    refused(
        &mut observe(&["--paths", junk.to_str().unwrap(), "--density", "3"]),
        QUICK,
        &["--paths", "--density"],
    );
    assert!(!report.exists(), "nothing written");
}
