//! Issue 34, part 3: a bit-flip campaign over every byte of a small status database.
//!
//! A database of a few FPU records, health entries and calibration tables is written in
//! several transactions (so its file also holds stale copies in free pages). Then, for
//! every byte of `data.mdb` in turn, one bit of it is flipped (bit `k % 8` of byte `k`)
//! and the database is read as the controller reads it at start: opened, damaged records
//! quarantined, every record, health log and table read. Each flip ends one way:
//!
//! * refused: the open or a read is an error (the file, or a record, named);
//! * quarantined: records were moved to the quarantine table, named, every record that
//!   reads reads exactly as written, and every record missing is accounted for by a
//!   quarantined one of its table: under its own key, or under a damaged key (a key
//!   never written: each such accounts for one missing record of its table);
//! * harmless: everything reads exactly as written (the byte was in free space, a stale
//!   copy, or slack);
//! * silently wrong: something reads other than written, or is missing unaccounted
//!   for. Must be none.
//!
//! A flip that crashes the reader would end the process, so the sweep runs in a child
//! process (this test binary again) that prints one line per flip; a child that dies is
//! counted as a crash at the flip it was on, and a new child goes on after it; one that
//! prints nothing for 20 s is killed and counted as hung.
//!
//! `BITFLIP_STRIDE=n` samples every n-th byte (default 1: every byte). The figures are in
//! docs/hostile-input.md.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Command, Stdio};

use controller::db::{CalibrationRecord, Counters, FpuRecord, HealthEntry, StatusDb};
use planner::model::calibration::{ArmTable, FpuCalibration};

const SERIALS: [&str; 3] = ["S00001", "S00002", "S00003"];

fn table(v: f64) -> FpuCalibration {
    FpuCalibration {
        arms: [
            ArmTable {
                knots: vec![-180.0, 0.0, 159.0],
                values: vec![0.0, v, -v],
            },
            ArmTable {
                knots: vec![-179.0, 141.0],
                values: vec![v, 0.0],
            },
        ],
    }
}

/// What the controller reads from a database: every FPU record, every health log by
/// serial, every calibration table.
#[derive(Debug, Clone, PartialEq)]
struct View {
    fpus: BTreeMap<String, FpuRecord>,
    health: BTreeMap<String, Vec<HealthEntry>>,
    calibrations: BTreeMap<String, CalibrationRecord>,
}

/// Writes the small database in `dir`, in several transactions, and returns what it holds.
fn build(dir: &Path) -> View {
    let db = StatusDb::open(dir).unwrap();
    let mut records: Vec<FpuRecord> = SERIALS
        .iter()
        .map(|s| FpuRecord::new(s, -180.0, 0.0))
        .collect();
    db.put(&records).unwrap();
    for (k, r) in records.iter_mut().enumerate() {
        r.rest_at([1000 * k as i32 + 17, -250 * k as i32], [3, 4]);
        r.counters.moves = 7 + k as u64;
        r.driver = Some(k);
        r.referenced = true;
    }
    db.put(&records).unwrap();
    db.before_move(&[(
        SERIALS[1],
        controller::db::Interval {
            lo: -170.0,
            hi: -150.0,
        },
        controller::db::Interval { lo: 0.0, hi: 20.0 },
        &[[10, 20], [30, -40]],
    )])
    .unwrap();
    for t in 0..4 {
        for s in &SERIALS[..2] {
            db.log_health(
                s,
                &HealthEntry {
                    at_s: 100 + t,
                    event: format!("datum {t}"),
                    counters: Counters {
                        moves: t,
                        ..Counters::default()
                    },
                },
            )
            .unwrap();
        }
    }
    db.put_calibration(SERIALS[0], &table(0.1), [0.01, 0.02], [12, 9], 5.0)
        .unwrap();
    db.put_calibration(SERIALS[2], &table(0.2), [0.03, 0.04], [12, 9], 6.0)
        .unwrap();
    drop(db);
    let db = StatusDb::open(dir).unwrap();
    read_all(&db).unwrap()
}

fn read_all(db: &StatusDb) -> Result<View, String> {
    let e = |e: controller::db::DbError| e.to_string();
    let fpus: BTreeMap<String, FpuRecord> = db
        .all()
        .map_err(e)?
        .into_iter()
        .map(|r| (r.serial.clone(), r))
        .collect();
    let mut health = BTreeMap::new();
    for s in SERIALS
        .iter()
        .map(|s| s.to_string())
        .chain(fpus.keys().cloned())
    {
        let log = db.health_log(&s).map_err(e)?;
        if !log.is_empty() {
            health.insert(s, log);
        }
    }
    let calibrations = db
        .calibrations()
        .map_err(e)?
        .into_iter()
        .map(|r| (r.serial.clone(), r))
        .collect();
    Ok(View {
        fpus,
        health,
        calibrations,
    })
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Outcome {
    Refused,
    Quarantined,
    Harmless,
    SilentlyWrong,
    Crashed,
    Hung,
}

impl Outcome {
    fn word(self) -> &'static str {
        match self {
            Outcome::Refused => "refused",
            Outcome::Quarantined => "quarantined",
            Outcome::Harmless => "harmless",
            Outcome::SilentlyWrong => "silently-wrong",
            Outcome::Crashed => "crashed",
            Outcome::Hung => "hung",
        }
    }

    fn of(word: &str) -> Outcome {
        match word {
            "refused" => Outcome::Refused,
            "quarantined" => Outcome::Quarantined,
            "harmless" => Outcome::Harmless,
            "silently-wrong" => Outcome::SilentlyWrong,
            _ => Outcome::Crashed,
        }
    }
}

/// One record as read: its table's name and key, and what it holds.
#[derive(Debug, Clone, PartialEq)]
enum Record {
    Fpu(FpuRecord),
    Health(HealthEntry),
    Calibration(CalibrationRecord),
}

/// Every record of a view by table and key, as the database keys them (a health entry
/// `serial/time-n`, its running number counted within its log as read: an entry lost
/// before another of the same second renumbers that one, which is then judged wrong, on
/// the safe side; this database has one entry a second).
fn records(v: &View) -> BTreeMap<(&'static str, String), Record> {
    let mut out = BTreeMap::new();
    for (k, r) in &v.fpus {
        out.insert(("fpu", k.clone()), Record::Fpu(r.clone()));
    }
    for (serial, log) in &v.health {
        for (i, h) in log.iter().enumerate() {
            let n = log[..i].iter().filter(|e| e.at_s == h.at_s).count();
            let key = format!("{serial}/{:012}-{n:06}", h.at_s);
            out.insert(("healthlog", key), Record::Health(h.clone()));
        }
    }
    for (k, r) in &v.calibrations {
        out.insert(("calibration", k.clone()), Record::Calibration(r.clone()));
    }
    out
}

/// Whether what was read is the truth less what was quarantined: every record that
/// reads reads exactly as written, and every record that is missing is accounted for by
/// a quarantined entry of its table, named by its key or under a damaged key (a key that
/// was never written: each such entry accounts for one missing record of its table).
/// Otherwise, what is wrong.
fn judge(truth: &View, view: &View, quarantined: &[(String, String)]) -> Result<(), String> {
    let written = records(truth);
    let read = records(view);
    for (k, r) in &read {
        match written.get(k) {
            Some(w) if w == r => {}
            Some(w) => return Err(format!("{k:?} reads {r:?}, written {w:?}")),
            None => return Err(format!("{k:?} reads {r:?}, never written")),
        }
    }
    let named = |table: &str, key: &str| quarantined.iter().any(|(t, k)| t == table && k == key);
    let mut damaged_keys: BTreeMap<&str, usize> = BTreeMap::new();
    for (t, k) in quarantined {
        if !written.keys().any(|(wt, wk)| wt == t && wk == k) {
            *damaged_keys.entry(t.as_str()).or_default() += 1;
        }
    }
    for (table, key) in written.keys().filter(|k| !read.contains_key(*k)) {
        if named(table, key) {
            continue;
        }
        match damaged_keys.get_mut(table) {
            Some(n) if *n > 0 => *n -= 1,
            _ => {
                return Err(format!(
                    "{table} record {key:?} is missing, not quarantined"
                ));
            }
        }
    }
    Ok(())
}

/// One flip read as the controller reads it at start.
fn trial(dir: &Path, truth: &View) -> (Outcome, String) {
    let mut db = match StatusDb::open(dir) {
        Ok(db) => db,
        Err(e) => return (Outcome::Refused, e.to_string()),
    };
    let quarantined: Vec<(String, String)> = match db.quarantine_damaged() {
        Ok(q) => q
            .iter()
            .map(|q| (q.table.to_string(), q.key.clone()))
            .collect(),
        Err(e) => return (Outcome::Refused, e.to_string()),
    };
    let view = match read_all(&db) {
        Ok(v) => v,
        Err(e) => return (Outcome::Refused, e),
    };
    if let Err(why) = judge(truth, &view, &quarantined) {
        return (
            Outcome::SilentlyWrong,
            format!("{why}; quarantined {quarantined:?}"),
        );
    }
    if quarantined.is_empty() {
        (Outcome::Harmless, String::new())
    } else {
        (Outcome::Quarantined, format!("{quarantined:?}"))
    }
}

/// A directory for the flipped copies: in memory where there is a tmpfs (`/dev/shm`),
/// since every quarantine is a durable commit and thousands of `fsync`s on a busy disk
/// would take minutes (durability is not what is tested here).
fn scratch() -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix("bitflip")
        .tempdir_in("/dev/shm")
        .or_else(|_| tempfile::tempdir())
        .unwrap()
}

/// The child's part: flips from `start` on, one line each (`byte outcome detail`).
fn sweep(original: &[u8], truth: &View, start: usize, stride: usize) {
    let dir = scratch();
    let data = dir.path().join("data.mdb");
    let mut k = start;
    while k < original.len() {
        let mut bytes = original.to_vec();
        bytes[k] ^= 1 << (k % 8);
        std::fs::write(&data, &bytes).unwrap();
        // (A fresh directory per flip would cost more; the lock file can stay.)
        let (o, detail) = trial(dir.path(), truth);
        println!("FLIP {k} {} {}", o.word(), detail.replace('\n', " "));
        k += stride;
    }
    println!("FLIP done");
}

#[test]
fn every_flipped_byte_of_a_small_database_is_refused_quarantined_or_harmless() {
    let work = std::env::var("BITFLIP_WORK").ok();
    let stride: usize = std::env::var("BITFLIP_STRIDE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1)
        .max(1);
    if let Some(work) = work {
        // The child: the database the parent built, the flips from BITFLIP_START.
        let work = Path::new(&work);
        let original = std::fs::read(work.join("db").join("data.mdb")).unwrap();
        let truth = {
            let db = StatusDb::open(&work.join("db")).unwrap();
            read_all(&db).unwrap()
        };
        let original_again = std::fs::read(work.join("db").join("data.mdb")).unwrap();
        assert_eq!(original, original_again, "reading changed the file");
        let start = std::env::var("BITFLIP_START").unwrap().parse().unwrap();
        sweep(&original, &truth, start, stride);
        return;
    }
    let work = tempfile::tempdir().unwrap();
    let truth = build(&work.path().join("db"));
    assert_eq!(truth.fpus.len(), 3);
    let len = std::fs::metadata(work.path().join("db").join("data.mdb"))
        .unwrap()
        .len() as usize;
    let started = std::time::Instant::now();
    let mut outcomes: BTreeMap<usize, (Outcome, String)> = BTreeMap::new();
    let mut start = 0;
    while start < len {
        let mut child = Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "every_flipped_byte_of_a_small_database_is_refused_quarantined_or_harmless",
                "--nocapture",
                "--test-threads",
                "1",
            ])
            .env("BITFLIP_WORK", work.path())
            .env("BITFLIP_START", start.to_string())
            .env("BITFLIP_STRIDE", stride.to_string())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let out = BufReader::new(child.stdout.take().unwrap());
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            // (Lines as bytes: a detail may name a damaged key that is not UTF-8.)
            for line in out.split(b'\n').map_while(Result::ok) {
                if tx
                    .send(String::from_utf8_lossy(&line).into_owned())
                    .is_err()
                {
                    break;
                }
            }
        });
        let mut done = false;
        let mut hung = false;
        let mut last = None;
        loop {
            // A flip that makes the reader loop for ever is a failure too.
            let line = match rx.recv_timeout(std::time::Duration::from_secs(20)) {
                Ok(line) => line,
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                    let _ = child.kill();
                    hung = true;
                    break;
                }
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
            };
            // (The first follows the test harness's `test … ... ` on the same line.)
            let Some(rest) = line.find("FLIP ").map(|at| &line[at + 5..]) else {
                continue;
            };
            if rest == "done" {
                done = true;
                break;
            }
            let mut w = rest.splitn(3, ' ');
            let k: usize = w.next().unwrap().parse().unwrap();
            let o = Outcome::of(w.next().unwrap_or(""));
            outcomes.insert(k, (o, w.next().unwrap_or("").to_string()));
            last = Some(k);
        }
        let _ = child.wait();
        if done {
            break;
        }
        // The child died (or hung) on the flip after its last line.
        let crashed = last.map_or(start, |k| k + stride);
        if crashed >= len {
            break;
        }
        let o = if hung {
            Outcome::Hung
        } else {
            Outcome::Crashed
        };
        outcomes.insert(crashed, (o, "the reader died or hung".into()));
        start = crashed + stride;
    }
    let mut counts: BTreeMap<Outcome, usize> = BTreeMap::new();
    for (o, _) in outcomes.values() {
        *counts.entry(*o).or_default() += 1;
    }
    let line: Vec<String> = counts
        .iter()
        .map(|(o, n)| format!("{} {n}", o.word()))
        .collect();
    // (Straight to the process's stderr, past the test harness's capture: the figures
    // are shown when the test passes too.)
    let _ = writeln!(
        std::io::stderr(),
        "bit-flip campaign: {len} bytes, {} flips (every {stride}. byte) in {:.1} s: {}",
        outcomes.len(),
        started.elapsed().as_secs_f64(),
        line.join(", ")
    );
    let wrong: Vec<String> = outcomes
        .iter()
        .filter(|(_, (o, _))| {
            matches!(o, Outcome::SilentlyWrong | Outcome::Crashed | Outcome::Hung)
        })
        .take(80)
        .map(|(k, (o, d))| {
            let d: String = d.chars().take(200).collect();
            format!(
                "byte {k} (page {}, offset {}): {} {d}",
                k / 4096,
                k % 4096,
                o.word()
            )
        })
        .collect();
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    assert_eq!(outcomes.len(), len.div_ceil(stride), "every flip judged");
}
