//! Hostile input through the `fps` binary, as a user (or an attacker) gives it (issue 34,
//! part 2): ranges past the grid, indices and times taken from files, numbers past their
//! type, closed or full outputs, capture logs of other interfaces, missing or mistyped
//! databases, byte-order marks. Every case ends quickly, with an error naming the key or
//! the option and the value, or (a byte-order mark) as if it were not there; never a
//! panic, a hang or a silent wrap.

use std::path::{Path, PathBuf};

mod common;

use common::{fps, refused, succeed, within};

/// Seconds a refusal may take (generous for a debug build on a busy machine).
const QUICK: u64 = 30;

const BOM: &str = "\u{feff}";

/// The 7-FPU scenario the cases edit.
const BASE: &str = "name = \"x\"\nfaults = []\n[grid]\nfpus = 7\n[motion]\ncalibrate = { alpha_deg = 10.0, beta_deg = 10.0 }\n[expect]\nmove = \"ok\"\n";

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn scenario_ranges_and_fault_numbers_past_the_grid_or_their_type_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    // (file, text added after `move = "ok"` or replacing `faults = []`, words).
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "huge-range.toml",
            "named = [\"0-18446744073709551615\"]",
            &["[expect] named", "18446744073709551615", "does not exist"],
        ),
        (
            "big-range.toml",
            "metrology_corrected = [\"0-4000000000\"]",
            &["[expect] metrology_corrected", "4000000000"],
        ),
        (
            "backwards.toml",
            "named = [\"5-2\"]",
            &["[expect] named", "5-2", "backwards"],
        ),
        (
            "past-u64.toml",
            "fixed_unmoved = [\"0-18446744073709551616\"]",
            &["[expect] fixed_unmoved", "not an FPU range"],
        ),
        (
            "step-loss.toml",
            "faults = [\"at 10 step-loss 1 alpha 4294967297\"]",
            &["faults", "4294967297", "too large"],
        ),
        (
            "step-loss-0.toml",
            "faults = [\"at 10 step-loss 1 alpha 4294967296\"]",
            &["faults", "4294967296", "too large"],
        ),
    ];
    for (name, change, words) in cases {
        let text = if change.starts_with("faults") {
            BASE.replace("faults = []", change)
        } else {
            BASE.replace("move = \"ok\"", &format!("move = \"ok\"\n{change}"))
        };
        let p = write(dir.path(), name, &text);
        let mut all = vec![*name];
        all.extend_from_slice(words);
        refused(fps().arg("scenario").arg(&p), QUICK, &all);
    }
    // The same period in a fault script for `fps sim`.
    let script = write(
        dir.path(),
        "wrap.faults",
        "at 10 step-loss 1 alpha 4294967297\n",
    );
    refused(
        fps()
            .args(["sim", "--port", "0", "--fpus", "7", "--faults"])
            .arg(&script),
        QUICK,
        &["wrap.faults", "line 1", "4294967297"],
    );
}

/// A recording of the 7-FPU scenario, as JSON.
fn recording(dir: &Path) -> serde_json::Value {
    let s = write(dir, "small.toml", BASE);
    let rec = dir.join("run.json");
    succeed(fps().arg("scenario").arg(&s).arg("--record").arg(&rec));
    serde_json::from_str(&std::fs::read_to_string(&rec).unwrap()).unwrap()
}

/// The recording's first client input (the one the cases edit).
fn first_client(v: &mut serde_json::Value) -> &mut serde_json::Value {
    v["recording"]["inputs"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .find(|i| i.get("client").is_some())
        .unwrap()
}

#[test]
fn replay_refuses_recordings_naming_what_the_grid_lacks_or_times_that_never_end() {
    let dir = tempfile::tempdir().unwrap();
    let good = recording(dir.path());
    let mut cases: Vec<(&str, serde_json::Value, &[&str])> = Vec::new();
    let mut v = good.clone();
    first_client(&mut v)["client"]["gateway"] = serde_json::json!(99);
    cases.push(("g99.json", v, &["gateway 99", "does not exist"]));
    let mut v = good.clone();
    first_client(&mut v)["client"]["at"] = serde_json::json!(1u64 << 63);
    cases.push((
        "at.json",
        v,
        &["9223372036854775808", "after the recording's `end`"],
    ));
    let mut v = good.clone();
    first_client(&mut v)["client"]["at"] = serde_json::json!(1u64 << 63);
    v["recording"]["end"] = serde_json::json!(1u64 << 63);
    cases.push(("end.json", v, &["`end`", "beyond a day"]));
    let mut v = good.clone();
    v["source"]["scenario"]["text"] = serde_json::json!(BASE.replace(
        "move = \"ok\"",
        "move = \"ok\"\nnamed = [\"0-18446744073709551615\"]"
    ));
    cases.push(("source.json", v, &["`source`", "named"]));
    for (name, v, words) in cases {
        let p = write(dir.path(), name, &v.to_string());
        let mut all = vec![name];
        all.extend_from_slice(words);
        let err = refused(fps().arg("replay").arg(&p), QUICK, &all);
        assert!(!err.contains("identical"), "{err}");
    }
    // A byte-order mark is not part of the JSON.
    let p = write(dir.path(), "bom.json", &format!("{BOM}{good}"));
    let out = succeed(fps().arg("replay").arg(&p));
    assert!(out.contains("identical"), "{out}");
}

#[test]
fn campaign_and_soak_seeds_past_u64_are_refused_not_wrapped() {
    let dir = tempfile::tempdir().unwrap();
    refused(
        fps()
            .args([
                "campaign",
                "--seed",
                "18446744073709551614",
                "--runs",
                "3",
                "--out",
            ])
            .arg(dir.path().join("c")),
        QUICK,
        &["--seed", "18446744073709551614", "--runs", "3"],
    );
    refused(
        fps().args([
            "soak",
            "--seed",
            "18446744073709551615",
            "--observations",
            "2",
            "--fpus",
            "7",
        ]),
        QUICK,
        &["--seed", "18446744073709551615", "--observations"],
    );
}

#[test]
fn output_closed_early_or_full_ends_with_one_line_and_no_panic() {
    let sim = common::Sim::start("7");
    let fpu = || {
        let mut c = fps();
        c.args([
            "fpu",
            "--gateways",
            &sim.address,
            "--fpus",
            "7",
            "--fpu",
            "0",
            "ping",
        ]);
        c
    };
    // `fps fpu … | head -0`: the reader is gone before the first line.
    {
        use std::process::Stdio;
        let mut child = fpu()
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{err}");
        assert!(
            common::ended_quietly_on_a_closed_pipe(out.status),
            "{:?}: {err}",
            out.status
        );
    }
    // A full output: one line naming it, exit status 1.
    if Path::new("/dev/full").exists() {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        // (Not `within`: it would capture standard output instead.)
        let out = fpu()
            .stdout(full)
            .stderr(std::process::Stdio::piped())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && !err.contains("panicked"), "{err}");
        assert!(
            err.contains("standard output") && err.contains("No space"),
            "{err}"
        );
    }
}

#[test]
fn trace_names_interfaces_it_cannot_place_and_refuses_junk_and_empty_files() {
    let dir = tempfile::tempdir().unwrap();
    let log = write(
        dir.path(),
        "other.log",
        "(1700000000.000001) can3 301#0107\n(1700000000.000002) vcan7 301#0107\n(1700000000.000003) gw1-can2 301#0107\n",
    );
    let out = succeed(fps().arg("trace").arg(&log));
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 3, "{out}");
    assert!(lines[0].contains("can3 (gateway and bus unknown)"), "{out}");
    assert!(
        lines[1].contains("vcan7 (gateway and bus unknown)"),
        "{out}"
    );
    assert!(
        !lines[0].contains("can0") && !lines[0].contains(" FPU "),
        "{out}"
    );
    assert!(
        lines[2].contains("gw1-can2") && lines[2].contains(" FPU "),
        "{out}"
    );
    // Converted, the interfaces keep their names (read back from the capture).
    let pcap = dir.path().join("other.pcapng");
    succeed(fps().arg("trace").arg(&log).arg("--to-pcapng").arg(&pcap));
    let back = succeed(fps().arg("trace").arg(&pcap));
    assert!(back.contains("can3 (gateway and bus unknown)"), "{back}");
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "gw99.log",
            "(1700000000.000001) gw99-can77 301#0107\n",
            &["gw99.log:1", "gw99-can77"],
        ),
        (
            "junk.log",
            "(1700000000.000001) gw0-can1 301#0107 junk more\n",
            &["junk.log:1", "junk more"],
        ),
        ("empty.log", "", &["empty.log", "empty"]),
        ("blank.log", "\n\n  \n", &["blank.log", "empty"]),
    ];
    for (name, text, words) in cases {
        let p = write(dir.path(), name, text);
        refused(fps().arg("trace").arg(&p), QUICK, words);
    }
    let bom = write(
        dir.path(),
        "bom.log",
        &format!("{BOM}(1700000000.000001) gw0-can1 301#0107\n"),
    );
    assert!(succeed(fps().arg("trace").arg(&bom)).contains("gw0-can1"));
}

#[test]
fn a_missing_mistyped_or_plain_file_database_is_named_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let sim = common::Sim::start("7");
    // fps fpu's serial check needs the database a controller kept.
    let missing = dir.path().join("not-there");
    refused(
        fps()
            .args([
                "fpu",
                "--gateways",
                &sim.address,
                "--fpus",
                "7",
                "--fpu",
                "0",
                "--db",
            ])
            .arg(&missing)
            .arg("ping"),
        QUICK,
        &["--db", "not-there", "does not exist"],
    );
    assert!(!missing.exists(), "nothing made");
    let plain = write(dir.path(), "plain", "");
    let deep = dir.path().join("no/such/db");
    for cmd in ["status", "recover"] {
        refused(
            fps()
                .args([cmd, "--gateways", &sim.all(), "--fpus", "7", "--db"])
                .arg(&plain),
            QUICK,
            &["--db", "plain", "not a directory"],
        );
        refused(
            fps()
                .args([cmd, "--gateways", &sim.all(), "--fpus", "7", "--db"])
                .arg(&deep),
            QUICK,
            &["--db", "no/such", "does not exist"],
        );
    }
    refused(
        fps()
            .args(["observe", "--fpus", "7", "--density", "2", "--db"])
            .arg(&plain)
            .arg("--report")
            .arg(dir.path().join("r")),
        QUICK,
        &["--db", "plain", "not a directory"],
    );
    // A fresh database on first use still works, and says it is new.
    let fresh = dir.path().join("fresh");
    let out = within(
        fps()
            .args(["status", "--gateways", &sim.all(), "--fpus", "7", "--db"])
            .arg(&fresh),
        QUICK,
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("a new one is made"), "{err}");
    // Read-only (not for root, who may write anyway).
    #[cfg(unix)]
    if unsafe { libc::geteuid() } != 0 {
        use std::os::unix::fs::PermissionsExt;
        let ro = |mode| {
            for p in [fresh.join("data.mdb"), fresh.clone()] {
                std::fs::set_permissions(&p, std::fs::Permissions::from_mode(mode)).unwrap();
            }
        };
        ro(0o555);
        let e = refused(
            fps()
                .args(["status", "--gateways", &sim.all(), "--fpus", "7", "--db"])
                .arg(&fresh),
            QUICK,
            &["--db", "fresh"],
        );
        ro(0o755);
        assert!(e.contains("ermission"), "{e}");
    }
}

#[test]
fn output_files_are_checked_before_the_run_naming_the_option() {
    let dir = tempfile::tempdir().unwrap();
    let s = write(dir.path(), "ok.toml", BASE);
    let folder = dir.path().join("folder");
    std::fs::create_dir(&folder).unwrap();
    refused(
        fps()
            .args(["observe", "--fpus", "7", "--density", "2", "--capture"])
            .arg(&folder)
            .arg("--report")
            .arg(dir.path().join("r")),
        QUICK,
        &["--capture", "folder"],
    );
    let nowhere = dir.path().join("no-such-folder").join("x.log");
    let err = refused(
        fps().arg("scenario").arg(&s).arg("--candump").arg(&nowhere),
        QUICK,
        &["--candump", "no-such-folder", "does not exist"],
    );
    assert!(!err.contains("PASS") && !err.contains("ERROR"), "{err}");
    refused(
        fps()
            .args(["sync-test", "--runs", "1", "--capture"])
            .arg(&folder),
        QUICK,
        &["--capture", "folder"],
    );
}

#[test]
fn a_byte_order_mark_is_dropped_by_every_reader_of_user_files() {
    let dir = tempfile::tempdir().unwrap();
    let s = write(dir.path(), "bom.toml", &format!("{BOM}{BASE}"));
    let out = succeed(fps().arg("scenario").arg(&s));
    assert!(out.contains("PASS"), "{out}");
    let script = write(
        dir.path(),
        "bom.faults",
        &format!("{BOM}at 10 power-off fpu 3\n"),
    );
    let out = within(
        fps()
            .args(["sim", "--port", "0", "--fpus", "7", "--faults"])
            .arg(&script)
            .arg("--help"),
        QUICK,
    );
    assert!(out.status.success());
    // fps sim reads the script before it listens: a refusal would come at once.
    let mut child = fps()
        .args([
            "sim",
            "--port",
            "0",
            "--fpus",
            "7",
            "--log-level",
            "warn",
            "--faults",
        ])
        .arg(&script)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_secs(3));
    let still = child.try_wait().unwrap().is_none();
    let _ = child.kill();
    let out = child.wait_with_output().unwrap();
    assert!(
        still,
        "fps sim ended: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("1 faults scheduled"));
    // Path files, for fps verify and fps observe --paths.
    let paths = dir.path().join("paths.json");
    succeed(fps().args(["plan", "--density", "2", "--out"]).arg(&paths));
    let text = std::fs::read_to_string(&paths).unwrap();
    let bom_paths = write(dir.path(), "bom-paths.json", &format!("{BOM}{text}"));
    succeed(fps().arg("verify").arg(&bom_paths));
}

/// A port that sends what it sends whoever connects: `reply` once and close, or the
/// same junk for ever (`keep`).
fn stranger(reply: &'static [u8], keep: bool) -> String {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = l.local_addr().unwrap().to_string();
    std::thread::spawn(move || {
        for c in l.incoming() {
            let Ok(mut c) = c else { continue };
            std::thread::spawn(move || {
                use std::io::Write;
                loop {
                    if c.write_all(reply).is_err() || !keep {
                        break;
                    }
                    std::thread::sleep(std::time::Duration::from_millis(50));
                }
            });
        }
    });
    addr
}

/// Issue 34 §1: `fps status` against a port that is no gateway — a web server that
/// answers and closes, or a port that sends random-looking bytes and stays open — names
/// the address as not a gateway; the grid never reads safer than it is.
#[test]
fn a_port_that_is_not_a_gateway_is_named_as_such() {
    let dir = tempfile::tempdir().unwrap();
    let web = stranger(b"HTTP/1.0 400 Bad request\r\n\r\n", false);
    refused(
        fps()
            .args(["status", "--fpus", "7", "--gateways", &web, "--db"])
            .arg(dir.path().join("a")),
        QUICK,
        &[
            "gateway 0",
            "`HTTP/1.0 400 Bad request`",
            "does not speak the EtherCAN gateway protocol",
        ],
    );
    let junk = stranger(&[0x96, 0xdb, 0x8e, 0x04, 0x6e, 0xa1, 0xa5, 0x93], true);
    let out = within(
        fps()
            .args(["status", "--fpus", "7", "--gateways", &junk, "--db"])
            .arg(dir.path().join("b")),
        60,
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains(&format!("way out: gateway 0 ({junk}):"))
            && text.contains("beginning 96 db 8e 04 6e a1 a5 93")
            && text.contains("not a gateway"),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("0 of 7 FPUs can move"), "{text}");
    assert!(
        text.contains("FPS: NOT INITIALISED, UNKNOWN, UNSAFE"),
        "{text}"
    );
}
