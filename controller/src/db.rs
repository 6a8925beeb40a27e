//! The status database (spec §8, seed §2.4): what the controller knows of every FPU,
//! keyed by serial number, in LMDB through `heed`, so it survives a crash or power cut.
//!
//! Positions are tracked as intervals: before a move the whole envelope of its path is
//! written (so after a crash mid-move the arm is known to lie within it), after the move
//! the measured counts collapse it. Every write is one durable transaction. On start the
//! records are recalled and compared with what the firmware reports; a counted position
//! outside the tracked interval (± 0.25°) means the FPU moved or lost power while the
//! controller was not looking: it is reported as a mismatch and nothing is overwritten.
//! One controller at a time: the database directory carries an exclusive lock.
//!
//! Every record carries a checksum ([`seal`]: a CRC-32 over its table, key and JSON), so a
//! damaged record is never read as a valid one: reading it is an error naming its table
//! and key. At start the controller checks every record ([`StatusDb::quarantine_damaged`]):
//! one whose checksum or format does not hold is moved, in one durable transaction, into
//! the `quarantine` table and named (in the journal). A quarantined FPU record leaves
//! that FPU without a record: the controller treats it as new, UNKNOWN until metrology
//! places it (`fps recover --metrology …`), as it does any FPU the database does not know. A quarantined health entry is lost from the log, a
//! quarantined calibration table leaves the FPU uncalibrated. Damage to the file's
//! structure refuses the whole database before LMDB maps it ([`crate::dbfile`] and
//! [`crate::dbwalk`]: meta pages, every page's header, nodes, key order and page
//! accounting), and so does a table name that is none of the five this module writes
//! (a table under a damaged name would otherwise be missed and an empty one made in its
//! place).
//!
//! Databases of before the checksums (records of bare JSON) are upgraded at their first
//! open: every record that decodes is sealed in one transaction; one that does not is
//! left as it is, and quarantined at the controller's start. (Damage an old record took before the upgrade cannot be told from data.)

use std::fs::File;
use std::path::Path;

use focal_plane::kinematics;
use heed::types::{Bytes, DecodeIgnore, Str};
use heed::{CommitOrAbort, Database, Env, EnvOpenOptions};
use serde::{Deserialize, Serialize};

/// Tolerance of the consistency check (degrees), as in the MOONS protection layer.
pub const TOLERANCE_DEG: f64 = 0.25;

/// Health-log entries kept per FPU by default: the newest 100 (an observation adds about
/// one, a datum, at ~270 bytes: at most ~30 KB per FPU, ~30 MB for the full grid, instead
/// of growing for ever); older ones are deleted as new ones are written.
/// [`StatusDb::keep_health`] changes it.
pub const HEALTH_KEEP: usize = 100;

/// A closed interval of angles (degrees).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl Interval {
    /// A single angle.
    pub fn at(v: f64) -> Interval {
        Interval { lo: v, hi: v }
    }

    /// The smallest interval holding both.
    pub fn union(self, o: Interval) -> Interval {
        Interval {
            lo: self.lo.min(o.lo),
            hi: self.hi.max(o.hi),
        }
    }

    /// Whether `v` lies within, give or take `tol`.
    pub fn contains(&self, v: f64, tol: f64) -> bool {
        v >= self.lo - tol && v <= self.hi + tol
    }
}

/// Lifetime counters of an FPU.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Counters {
    /// Waveforms executed.
    pub moves: u64,
    /// Alpha / beta steps driven.
    pub steps: [u64; 2],
    /// Datum searches.
    pub datums: u64,
    /// Collisions and limit breaches.
    pub collisions: u64,
    /// Commands that timed out.
    pub timeouts: u64,
}

/// One FPU's record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FpuRecord {
    /// Serial number (the key).
    pub serial: String,
    /// Where alpha is (degrees).
    pub alpha: Interval,
    /// Where beta is (degrees).
    pub beta: Interval,
    /// Allowed alpha range.
    pub alpha_limits: (f64, f64),
    /// Allowed beta range.
    pub beta_limits: (f64, f64),
    /// The last waveform configured, and whether it is armed reversed.
    pub waveform: Option<(Vec<[i32; 2]>, bool)>,
    /// Free-collision / free-limit commands since the last datum, per arm and direction.
    pub retries: [[u32; 2]; 2],
    /// Lifetime counters.
    pub counters: Counters,
    /// Counts to add to the firmware's step counters to get the true position: zero
    /// after a datum, set when metrology restores an FPU whose counters were reset.
    #[serde(default)]
    pub offset: [i32; 2],
    /// How far (steps, per arm) the true position may lie from counts + offset: zero
    /// after a datum, the metrology's uncertainty once a measurement placed the FPU.
    #[serde(default)]
    pub spread: [i32; 2],
    /// The firmware was referenced (datumed) when this record was written: if it is not
    /// any more, its counters restarted (a power cycle) and only a point record still
    /// holding them can be trusted.
    #[serde(default)]
    pub referenced: bool,
    /// The driver id this serial number last answered at (written whenever the tracked
    /// position is): another id at the next start means the gateways are given in
    /// another order. `None` in records of before it was kept.
    #[serde(default)]
    pub driver: Option<usize>,
    /// Where its motions since the last datum took it (true steps, `[[alpha lo, hi],
    /// [beta lo, hi]]`), kept so that a later session too can decide between poses the
    /// camera cannot tell apart (a stuck alpha at either end of a full turn). `None`
    /// after a datum, and in records of before it was kept.
    #[serde(default)]
    pub travelled: Option<[[i32; 2]; 2]>,
}

impl FpuRecord {
    /// At rest at `pos` (steps from the datum), known to ± `spread` steps.
    pub fn rest_at(&mut self, pos: [i32; 2], spread: [i32; 2]) {
        let around = |deg: fn(i32) -> f64, p: i32, s: i32| {
            Interval::at(deg(p - s)).union(Interval::at(deg(p + s)))
        };
        self.alpha = around(kinematics::alpha_deg, pos[0], spread[0]);
        self.beta = around(kinematics::beta_deg, pos[1], spread[1]);
        self.spread = spread;
    }

    /// Whether the record says the FPU is at rest (its intervals no wider than its
    /// spread), not somewhere along a path.
    pub fn at_rest(&self) -> bool {
        let width = |i: &Interval| i.hi - i.lo;
        let slack = 1e-9;
        width(&self.alpha)
            <= 2.0 * self.spread[0] as f64 / kinematics::ALPHA_STEPS_PER_DEGREE + slack
            && width(&self.beta)
                <= 2.0 * self.spread[1] as f64 / kinematics::BETA_STEPS_PER_DEGREE + slack
    }

    /// Counts the recorded waveform as executed once: one move, its steps.
    pub fn count_move(&mut self) {
        self.counters.moves += 1;
        if let Some((w, _)) = &self.waveform {
            for s in w {
                self.counters.steps[0] += s[0].unsigned_abs() as u64;
                self.counters.steps[1] += s[1].unsigned_abs() as u64;
            }
        }
    }

    /// A new record at known angles, with the MOONS default limits.
    pub fn new(serial: &str, alpha: f64, beta: f64) -> FpuRecord {
        FpuRecord {
            serial: serial.to_string(),
            alpha: Interval::at(alpha),
            beta: Interval::at(beta),
            alpha_limits: planner::model::ranges::DRIVER_ALPHA,
            beta_limits: planner::model::ranges::DRIVER_BETA,
            waveform: None,
            retries: [[0; 2]; 2],
            counters: Counters::default(),
            offset: [0, 0],
            spread: [0, 0],
            referenced: false,
            driver: None,
            travelled: None,
        }
    }
}

/// A health-log entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HealthEntry {
    /// When (seconds, the caller's clock).
    pub at_s: u64,
    /// What happened.
    pub event: String,
    /// Counters at that moment.
    pub counters: Counters,
}

/// What the recall at start found for one FPU.
#[derive(Debug, Clone, PartialEq)]
pub enum Consistency {
    /// The firmware's counts lie within the tracked interval.
    Known,
    /// They do not: the FPU is UNKNOWN until metrology restores it.
    Mismatch {
        /// Tracked alpha interval.
        alpha: Interval,
        /// Tracked beta interval.
        beta: Interval,
        /// What the firmware counts say.
        counted: (f64, f64),
    },
    /// No record for this serial number.
    NotInDatabase,
}

/// Database failures.
#[derive(Debug)]
pub enum DbError {
    /// Another controller holds the database.
    Locked(String),
    /// LMDB or the file system.
    Storage(String),
    /// The data file is damaged (see [`crate::dbfile`]): never mapped, nothing changed.
    Damaged {
        /// The file.
        file: String,
        /// What is wrong with it.
        why: String,
    },
    /// A serial number that cannot key a record: empty, too long for LMDB's keys, or
    /// holding the `/` that separates the health log's keys.
    BadSerial {
        /// The serial number as given.
        serial: String,
        /// What is wrong with it.
        why: &'static str,
    },
    /// A record does not decode: which table and key (for FPU records, the serial).
    BadRecord {
        /// `fpu`, `healthlog` or `calibration`.
        table: &'static str,
        /// The key (the FPU serial number, or `serial/time-n` in the health log).
        key: String,
        /// The decoder's complaint.
        why: String,
    },
}

impl std::fmt::Display for DbError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DbError::Locked(d) => write!(f, "status database {d} is in use by another controller"),
            DbError::Storage(e) => write!(f, "status database: {e}"),
            DbError::Damaged { file, why } => write!(
                f,
                "status database {file} is damaged, not opened: {why}; restore it from a backup, or move the database directory aside and start fresh (the FPUs are then new: measure them with metrology before moving)"
            ),
            DbError::BadSerial { serial, why } => write!(
                f,
                "status database: serial number {serial:?} cannot key a record: {why} (1 to {MAX_SERIAL_BYTES} bytes, no `/`); read it again from the FPU (`fps fpu … serial`)"
            ),
            DbError::BadRecord { table, key, why } => write!(
                f,
                "status database: the {table} record `{key}` is damaged ({why}); restore the database from a backup, or move it aside and start fresh after metrology"
            ),
        }
    }
}

impl std::error::Error for DbError {}

impl From<heed::Error> for DbError {
    fn from(e: heed::Error) -> Self {
        DbError::Storage(e.to_string())
    }
}

/// Longest serial number kept (bytes): LMDB keys are at most 511 bytes, and a health-log
/// key adds 21 to the serial number.
pub const MAX_SERIAL_BYTES: usize = 256;

/// Refuses a serial number LMDB would refuse (MDB_BAD_VALSIZE), or that would mix up
/// FPUs' health-log keys, before any transaction.
fn usable(serial: &str) -> Result<(), DbError> {
    let why = if serial.is_empty() {
        "it is empty"
    } else if serial.len() > MAX_SERIAL_BYTES {
        "it is too long"
    } else if serial.contains('/') {
        "it holds a `/`"
    } else {
        return Ok(());
    };
    Err(DbError::BadSerial {
        serial: serial.to_string(),
        why,
    })
}

/// Every table holds sealed records ([`seal`]), read through [`decode`].
type Table = Database<'static, Str, Bytes>;

/// What opens a sealed record: 4 bytes, then the CRC-32 (little-endian), then the JSON.
/// (Its first byte is 0: no one-bit flip makes it the `{` of a record of before.)
pub const SEAL_MAGIC: [u8; 4] = *b"\0crc";

/// The CRC-32 (ISO-HDLC, as zlib's) of a record in `table` under `key`.
fn checksum(table: &str, key: &str, json: &[u8]) -> u32 {
    const CRC: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);
    let mut d = CRC.digest();
    d.update(table.as_bytes());
    d.update(&[0]);
    d.update(key.as_bytes());
    d.update(&[0]);
    d.update(json);
    d.finalize()
}

/// A record as stored: [`SEAL_MAGIC`], the checksum of table, key and JSON, the JSON. A
/// record moved under another key or table fails its checksum as a damaged one does.
pub fn seal(table: &str, key: &str, json: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(8 + json.len());
    out.extend_from_slice(&SEAL_MAGIC);
    out.extend_from_slice(&checksum(table, key, json).to_le_bytes());
    out.extend_from_slice(json);
    out
}

/// The JSON of a sealed record, or why it is not one.
fn unseal<'a>(table: &str, key: &str, bytes: &'a [u8]) -> Result<&'a [u8], String> {
    if bytes.first() == Some(&b'{') {
        return Err("a record of before the checksums, not upgraded".into());
    }
    if bytes.len() < 8 || bytes[..4] != SEAL_MAGIC {
        return Err("not a sealed record (no checksum header)".into());
    }
    let stored = u32::from_le_bytes(bytes[4..8].try_into().expect("4 bytes"));
    let json = &bytes[8..];
    let actual = checksum(table, key, json);
    if stored != actual {
        return Err(format!(
            "checksum mismatch (stored {stored:08x}, computed {actual:08x})"
        ));
    }
    Ok(json)
}

/// The tables of the status database (the main table's keys).
const TABLES: [&str; 5] = ["fpu", "healthlog", "calibration", "quarantine", "stamp"];

/// The key of the one record of the `stamp` table.
const STAMP_KEY: &str = "last-commit";

/// The stamp's record: the transaction id, sealed.
fn stamp_of(id: u64) -> Vec<u8> {
    seal("stamp", STAMP_KEY, id.to_string().as_bytes())
}

/// Checks, before anything is written, that the tree read is the one the last commit
/// wrote: its stamp holds that commit's transaction id, which is the id a read
/// transaction sees. A meta page damaged into pointing at an older tree (a stale copy
/// still in the file), or into claiming another transaction, would otherwise read as an
/// older, valid database (and the next commit would make it the current one). A
/// database of before the stamp has none (and no sealed records); it gets one at open.
/// (`id` is the last commit's transaction id: a read transaction's own, one less than a
/// write transaction's.)
fn check_stamp<'t>(
    txn: &heed::RoTxn<'t>,
    id: u64,
    stamp: Database<'t, Str, Bytes>,
    fpus: Database<'t, Str, Bytes>,
) -> Result<(), String> {
    let e = |e: heed::Error| e.to_string();
    let stamped = stamp.get(txn, STAMP_KEY).map_err(e)?.map(<[u8]>::to_vec);
    let sealed_records = fpus
        .iter(txn)
        .map_err(e)?
        .next()
        .transpose()
        .map_err(e)?
        .is_some_and(|(_, b)| b.first() != Some(&b'{'));
    match stamped {
        Some(b) => {
            let json = unseal("stamp", STAMP_KEY, &b).map_err(|e| format!("its stamp: {e}"))?;
            let at: u64 = std::str::from_utf8(json)
                .ok()
                .and_then(|t| t.parse().ok())
                .ok_or("its stamp is not a transaction id")?;
            if at != id {
                return Err(format!(
                    "its meta page names transaction {id}, but the tree it points to was written by transaction {at}: a damaged meta page"
                ));
            }
            Ok(())
        }
        None if stamp.len(txn).map_err(e)? > 0 => Err(format!(
            "its stamp table holds no `{STAMP_KEY}` record but another: a damaged stamp key"
        )),
        None if sealed_records => Err(
            "its tree holds sealed records but no stamp: a damaged meta page points to another tree"
                .into(),
        ),
        None => Ok(()),
    }
}

/// A record quarantined at open: moved out of its table because it failed its check.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Quarantined {
    /// `fpu`, `healthlog` or `calibration`.
    pub table: &'static str,
    /// Its key (the FPU serial number, or `serial/time-n` in the health log).
    pub key: String,
    /// What was wrong.
    pub why: String,
}

impl std::fmt::Display for Quarantined {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let after = match self.table {
            "fpu" => {
                "the FPU is new to the database: UNKNOWN until metrology places it (`fps recover --metrology HOST:PORT`)"
            }
            "calibration" => "the FPU has no calibration table until it is calibrated again",
            _ => "the entry is gone from the health log",
        };
        write!(
            f,
            "status database: the {} record `{}` is damaged ({}): quarantined; {after}",
            self.table, self.key, self.why
        )
    }
}

/// The format of [`CalibrationRecord`]s: a reader meeting another refuses the record.
pub const CALIBRATION_FORMAT: &str = "moons-fps-gearbox-table/1";

/// One FPU's gearbox calibration table as stored (seed §5.2), in its own named database
/// (`calibration`) of the status database's environment, keyed by serial number.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationRecord {
    /// [`CALIBRATION_FORMAT`].
    pub format: String,
    /// The serial number (the key).
    pub serial: String,
    /// 1 for the first table of this serial, one more at each store.
    pub version: u64,
    /// When it was stored (seconds since the Unix epoch, the wall clock).
    pub stored_unix_s: u64,
    /// When it was measured on the caller's clock (seconds: the virtual or wall time the
    /// caller gives).
    pub measured_at_s: f64,
    /// The fit's rms residual per arm (deg): alpha, beta.
    pub residual_rms_deg: [f64; 2],
    /// Samples per arm the fit was made of.
    pub samples: [usize; 2],
    /// The tables (knots and values, deg).
    pub table: planner::model::calibration::FpuCalibration,
}

/// Decodes a stored record, checking its seal first, naming its table and key when it
/// does not hold or decode (heed's own error says only what the JSON parser expected).
fn decode<T: serde::de::DeserializeOwned>(
    table: &'static str,
    key: &str,
    bytes: &[u8],
) -> Result<T, DbError> {
    let bad = |why: String| DbError::BadRecord {
        table,
        key: key.to_string(),
        why,
    };
    let json = unseal(table, key, bytes).map_err(bad)?;
    serde_json::from_slice(json).map_err(|e| bad(e.to_string()))
}

/// A record sealed for `table` under `key`.
fn sealed<T: Serialize>(table: &str, key: &str, value: &T) -> Result<Vec<u8>, DbError> {
    let json = serde_json::to_vec(value).map_err(|e| DbError::Storage(e.to_string()))?;
    Ok(seal(table, key, &json))
}

/// Why the stored bytes of a record are not a valid one of `table`, if they are not.
fn flaw(table: &'static str, key: &str, bytes: &[u8]) -> Option<String> {
    let why = |e: DbError| match e {
        DbError::BadRecord { why, .. } => why,
        e => e.to_string(),
    };
    match table {
        "fpu" => decode::<FpuRecord>(table, key, bytes)
            .and_then(|r| {
                if r.serial == key {
                    Ok(())
                } else {
                    Err(DbError::BadRecord {
                        table,
                        key: key.into(),
                        why: format!("it holds serial {:?}", r.serial),
                    })
                }
            })
            .err()
            .map(why),
        "calibration" => decode_calibration(key, bytes).err().map(why),
        _ => decode::<HealthEntry>(table, key, bytes).err().map(why),
    }
}

/// A record of before the checksums, sealed if it decodes as one of `table`.
fn upgraded(table: &'static str, key: &str, bytes: &[u8]) -> Option<Vec<u8>> {
    if bytes.first() != Some(&b'{') {
        return None;
    }
    let ok = match table {
        "fpu" => serde_json::from_slice::<FpuRecord>(bytes).is_ok_and(|r| r.serial == key),
        "calibration" => serde_json::from_slice::<CalibrationRecord>(bytes).is_ok(),
        _ => serde_json::from_slice::<HealthEntry>(bytes).is_ok(),
    };
    ok.then(|| seal(table, key, bytes))
}

/// Pages of the two tables as LMDB counts them (branch, leaf and overflow pages): what
/// the data takes, apart from the pages the file keeps free for reuse.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct TablePages {
    /// Page size (bytes).
    pub page_size: u64,
    /// Pages of the FPU records.
    pub records: u64,
    /// Pages of the health log.
    pub health: u64,
}

/// The open database.
pub struct StatusDb {
    env: Env,
    fpus: Table,
    health: Table,
    calibrations: Table,
    quarantine: Table,
    stamp: Table,
    quarantined: Vec<Quarantined>,
    upgraded: usize,
    health_keep: usize,
    _lock: File,
}

impl StatusDb {
    /// Opens (or creates) the database in `dir`, refusing if another controller has it.
    /// A directory that does not exist is made (its parent must exist: a mistyped path
    /// several folders deep is an error, not a new database there).
    pub fn open(dir: &Path) -> Result<StatusDb, DbError> {
        let at = |what: &str, e: std::io::Error| {
            DbError::Storage(format!("{}: {what}: {e}", dir.display()))
        };
        match std::fs::metadata(dir) {
            Ok(m) if !m.is_dir() => {
                return Err(DbError::Storage(format!(
                    "{}: not a directory (a status database is a directory holding data.mdb)",
                    dir.display()
                )));
            }
            Ok(_) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                let parent = dir
                    .parent()
                    .filter(|p| !p.as_os_str().is_empty())
                    .unwrap_or(Path::new("."));
                if !parent.is_dir() {
                    return Err(DbError::Storage(format!(
                        "{}: its folder {} does not exist",
                        dir.display(),
                        parent.display()
                    )));
                }
                std::fs::create_dir(dir).map_err(|e| at("cannot create the directory", e))?;
            }
            Err(e) => return Err(at("cannot read", e)),
        }
        let lock = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(dir.join("controller.lock"))
            .map_err(|e| {
                at(
                    "cannot open controller.lock for writing (a controller needs write access to its database)",
                    e,
                )
            })?;
        if lock.try_lock().is_err() {
            return Err(DbError::Locked(dir.display().to_string()));
        }
        let data = dir.join("data.mdb");
        crate::dbfile::check(&data).map_err(|why| DbError::Damaged {
            file: data.display().to_string(),
            why,
        })?;
        // SAFETY: the directory is ours alone (the lock above), the file was checked
        // against its meta pages just now, and the map is never truncated behind LMDB's
        // back.
        let env = unsafe {
            EnvOpenOptions::new()
                .map_size(1 << 30)
                .max_dbs(5)
                .open(dir)
                .map_err(|e| DbError::Storage(format!("{}: {e}", dir.display())))?
        };
        // A database of this version opens without a write: its five tables exist and the
        // stamp matches. Otherwise (new, or of an older version) they are made.
        let rtxn = env.read_txn()?;
        let existing = env
            .open_databases_and_commit(rtxn, |dbo, rtxn| -> Result<_, heed::Error> {
                // A table under another name (its name in the main table damaged) would
                // be missed, and an empty one made in its place: every name must be one
                // of ours.
                if let Some(main) = dbo.open_database::<Bytes, DecodeIgnore>(rtxn, None)? {
                    for item in main.iter(rtxn)? {
                        let (name, ()) = item?;
                        if !TABLES.iter().any(|t| t.as_bytes() == name) {
                            return Ok(CommitOrAbort::Abort(Some(format!(
                                "it holds a table named {:?}, which is none of the status database's ({}): a damaged table name",
                                String::from_utf8_lossy(name),
                                TABLES.join(", ")
                            ))));
                        }
                    }
                }
                let open = |name| dbo.open_database::<Str, Bytes>(rtxn, Some(name));
                let all = (
                    open("fpu")?,
                    open("healthlog")?,
                    open("calibration")?,
                    open("quarantine")?,
                    open("stamp")?,
                );
                let (Some(fpus), Some(health), Some(cal), Some(quarantine), Some(stamp)) = all
                else {
                    return Ok(CommitOrAbort::Abort(None));
                };
                if let Err(why) = check_stamp(rtxn, rtxn.id() as u64, stamp, fpus) {
                    return Ok(CommitOrAbort::Abort(Some(why)));
                }
                Ok(CommitOrAbort::Commit((
                    fpus, health, cal, quarantine, stamp,
                )))
            })
            .map_err(|e: heed::Error| DbError::Storage(format!("{}: {e}", dir.display())))?;
        let opened = match existing {
            CommitOrAbort::Commit(dbs) => CommitOrAbort::Commit(dbs),
            CommitOrAbort::Abort(Some(why)) => CommitOrAbort::Abort(why),
            CommitOrAbort::Abort(None) => Self::create_tables(&env, dir)?,
        };
        let (fpus, health, calibrations, quarantine, stamp) = match opened {
            CommitOrAbort::Commit(dbs) => dbs,
            CommitOrAbort::Abort(why) => {
                return Err(DbError::Damaged {
                    file: data.display().to_string(),
                    why,
                });
            }
        };
        let mut db = StatusDb {
            env,
            fpus,
            health,
            calibrations,
            quarantine,
            stamp,
            quarantined: Vec::new(),
            upgraded: 0,
            health_keep: HEALTH_KEEP,
            _lock: lock,
        };
        db.check_every_record(false)?;
        Ok(db)
    }

    /// Makes the tables a new database or one of an older version lacks, in one stamped
    /// commit (after the stamp check).
    #[allow(clippy::type_complexity)]
    fn create_tables(
        env: &Env,
        dir: &Path,
    ) -> Result<CommitOrAbort<(Table, Table, Table, Table, Table), String>, DbError> {
        let wtxn = env.write_txn()?;
        // (The five named databases the environment allows; a database written before the
        // calibration tables or the checksums gets empty `calibration`, `quarantine` and
        // `stamp` ones here.)
        env.create_databases_and_commit(wtxn, |dbo, wtxn| -> Result<_, heed::Error> {
            let fpus = dbo.create_database::<Str, Bytes>(wtxn, Some("fpu"))?;
            let health = dbo.create_database::<Str, Bytes>(wtxn, Some("healthlog"))?;
            let calibrations = dbo.create_database::<Str, Bytes>(wtxn, Some("calibration"))?;
            let quarantine = dbo.create_database::<Str, Bytes>(wtxn, Some("quarantine"))?;
            let stamp = dbo.create_database::<Str, Bytes>(wtxn, Some("stamp"))?;
            // Before anything is written: the tree must be the last commit's.
            let last = (wtxn.id() as u64).saturating_sub(1);
            if let Err(why) = check_stamp(wtxn, last, stamp, fpus) {
                return Ok(CommitOrAbort::Abort(why));
            }
            stamp.put(wtxn, STAMP_KEY, &stamp_of(wtxn.id() as u64))?;
            Ok(CommitOrAbort::<_, String>::Commit((
                fpus,
                health,
                calibrations,
                quarantine,
                stamp,
            )))
        })
        .map_err(|e: heed::Error| DbError::Storage(format!("{}: {e}", dir.display())))
    }

    /// Commits a write transaction stamped with its own id ([`STAMP_KEY`]).
    fn commit(&self, mut wtxn: heed::RwTxn) -> Result<(), DbError> {
        let id = wtxn.id() as u64;
        self.stamp.put(&mut wtxn, STAMP_KEY, &stamp_of(id))?;
        wtxn.commit()?;
        Ok(())
    }

    /// Moves every record whose seal or format does not hold into the `quarantine` table
    /// (key `table/key`, the bytes as found), in one durable transaction, and names each
    /// (a `tracing` warning and the list returned; [`StatusDb::quarantined`] keeps them).
    /// The controller calls it at start: a quarantined FPU record leaves its FPU new,
    /// UNKNOWN until metrology. Without it, reading a damaged record is an error naming
    /// it. LMDB's own errors (a damaged tree) are errors here too.
    pub fn quarantine_damaged(&mut self) -> Result<Vec<Quarantined>, DbError> {
        let before = self.quarantined.len();
        self.check_every_record(true)?;
        Ok(self.quarantined[before..].to_vec())
    }

    /// Checks every record's seal and format, in one durable transaction: records of
    /// before the checksums are sealed; damaged ones, with `quarantine`, moved to the
    /// `quarantine` table and named.
    fn check_every_record(&mut self, quarantine: bool) -> Result<(), DbError> {
        let mut wtxn = self.env.write_txn()?;
        let mut upgrade = Vec::new();
        let mut bad = Vec::new();
        for (name, table) in [
            ("fpu", self.fpus),
            ("healthlog", self.health),
            ("calibration", self.calibrations),
        ] {
            // (Keys as bytes: a damaged key need not be UTF-8 text.)
            for item in table.remap_key_type::<Bytes>().iter(&wtxn)? {
                let (raw, bytes) = item?;
                let Ok(key) = std::str::from_utf8(raw) else {
                    if quarantine {
                        let why = "its key is not UTF-8 text".to_string();
                        bad.push((table, name, raw.to_vec(), bytes.to_vec(), why));
                    }
                    continue;
                };
                if let Some(sealed) = upgraded(name, key, bytes) {
                    upgrade.push((table, key.to_string(), sealed));
                } else if quarantine && let Some(why) = flaw(name, key, bytes) {
                    bad.push((table, name, raw.to_vec(), bytes.to_vec(), why));
                }
            }
        }
        if upgrade.is_empty() && bad.is_empty() {
            wtxn.abort();
            return Ok(());
        }
        for (table, key, bytes) in &upgrade {
            table.put(&mut wtxn, key, bytes)?;
        }
        for (table, name, raw, bytes, why) in bad {
            let key = String::from_utf8_lossy(&raw).into_owned();
            let q = format!("{name}/{key}");
            if q.len() <= 511 {
                self.quarantine.put(&mut wtxn, &q, &bytes)?;
            }
            // (A key LMDB cannot find where it looks for it means the table's order is
            // damaged: nothing is written then.)
            if !table.remap_key_type::<Bytes>().delete(&mut wtxn, &raw)? {
                return Err(DbError::Storage(format!(
                    "the {name} record `{key}` is damaged, and LMDB cannot find it by its key to quarantine it: the table's order is damaged; restore the database from a backup, or move it aside and start fresh after metrology"
                )));
            }
            let found = Quarantined {
                table: name,
                key,
                why,
            };
            tracing::warn!("{found}");
            self.quarantined.push(found);
        }
        self.commit(wtxn)?;
        self.upgraded = upgrade.len();
        if self.upgraded > 0 {
            tracing::info!(
                "status database: {} records of before the checksums sealed",
                self.upgraded
            );
        }
        Ok(())
    }

    /// The records [`StatusDb::quarantine_damaged`] moved out of their tables since the
    /// open (each names its table, key and the way out).
    pub fn quarantined(&self) -> &[Quarantined] {
        &self.quarantined
    }

    /// Records of before the checksums that the open sealed.
    pub fn upgraded(&self) -> usize {
        self.upgraded
    }

    /// Every record ever quarantined (`table/key`), with its bytes as they were found.
    pub fn quarantine(&self) -> Result<Vec<(String, Vec<u8>)>, DbError> {
        let rtxn = self.env.read_txn()?;
        let mut out = Vec::new();
        for item in self.quarantine.iter(&rtxn)? {
            let (k, b) = item?;
            out.push((k.to_string(), b.to_vec()));
        }
        Ok(out)
    }

    /// The record of a serial number.
    pub fn get(&self, serial: &str) -> Result<Option<FpuRecord>, DbError> {
        let rtxn = self.env.read_txn()?;
        self.record(&rtxn, serial)
    }

    /// A record read in `txn`, decoded with its serial named if it is damaged.
    fn record(&self, txn: &heed::RoTxn, serial: &str) -> Result<Option<FpuRecord>, DbError> {
        usable(serial)?;
        match self.fpus.get(txn, serial)? {
            Some(b) => decode("fpu", serial, b).map(Some),
            None => Ok(None),
        }
    }

    /// Writes records in one durable transaction.
    pub fn put(&self, records: &[FpuRecord]) -> Result<(), DbError> {
        let mut wtxn = self.env.write_txn()?;
        for r in records {
            usable(&r.serial)?;
            self.fpus
                .put(&mut wtxn, &r.serial, &sealed("fpu", &r.serial, r)?)?;
        }
        self.commit(wtxn)?;
        Ok(())
    }

    /// Before a move: each FPU's tracked interval grows to the envelope of its path and its
    /// waveform is remembered — written before the move starts.
    pub fn before_move(
        &self,
        moves: &[(&str, Interval, Interval, &[[i32; 2]])],
    ) -> Result<(), DbError> {
        let mut wtxn = self.env.write_txn()?;
        for &(serial, alpha, beta, waveform) in moves {
            let mut r = self
                .record(&wtxn, serial)?
                .unwrap_or_else(|| FpuRecord::new(serial, alpha.lo, beta.lo));
            r.alpha = r.alpha.union(alpha);
            r.beta = r.beta.union(beta);
            r.waveform = Some((waveform.to_vec(), false));
            self.fpus
                .put(&mut wtxn, serial, &sealed("fpu", serial, &r)?)?;
        }
        self.commit(wtxn)?;
        Ok(())
    }

    /// After a move (or a ping): the measured angles collapse the intervals.
    pub fn measured(&self, positions: &[(&str, f64, f64)], moved: bool) -> Result<(), DbError> {
        let mut wtxn = self.env.write_txn()?;
        for &(serial, alpha, beta) in positions {
            let mut r = self
                .record(&wtxn, serial)?
                .unwrap_or_else(|| FpuRecord::new(serial, alpha, beta));
            if moved {
                r.count_move();
            }
            r.alpha = Interval::at(alpha);
            r.beta = Interval::at(beta);
            self.fpus
                .put(&mut wtxn, serial, &sealed("fpu", serial, &r)?)?;
        }
        self.commit(wtxn)?;
        Ok(())
    }

    /// Changes records in one durable transaction: `change` sees each serial's record (a
    /// fresh one at `fresh` angles if there is none).
    pub fn update(
        &self,
        serials: &[&str],
        fresh: (f64, f64),
        mut change: impl FnMut(usize, &mut FpuRecord),
    ) -> Result<(), DbError> {
        let mut wtxn = self.env.write_txn()?;
        for (k, &serial) in serials.iter().enumerate() {
            let mut r = self
                .record(&wtxn, serial)?
                .unwrap_or_else(|| FpuRecord::new(serial, fresh.0, fresh.1));
            change(k, &mut r);
            self.fpus
                .put(&mut wtxn, serial, &sealed("fpu", serial, &r)?)?;
        }
        self.commit(wtxn)?;
        Ok(())
    }

    /// Every record, by serial number.
    pub fn all(&self) -> Result<Vec<FpuRecord>, DbError> {
        let rtxn = self.env.read_txn()?;
        let mut out = Vec::new();
        for item in self.fpus.iter(&rtxn)? {
            let (serial, b) = item?;
            out.push(decode("fpu", serial, b)?);
        }
        Ok(out)
    }

    /// Compares what the firmware counts with what the database tracks.
    pub fn check(
        &self,
        serial: &str,
        counted_alpha: f64,
        counted_beta: f64,
    ) -> Result<Consistency, DbError> {
        Ok(match self.get(serial)? {
            None => Consistency::NotInDatabase,
            Some(r)
                if r.alpha.contains(counted_alpha, TOLERANCE_DEG)
                    && r.beta.contains(counted_beta, TOLERANCE_DEG) =>
            {
                Consistency::Known
            }
            Some(r) => Consistency::Mismatch {
                alpha: r.alpha,
                beta: r.beta,
                counted: (counted_alpha, counted_beta),
            },
        })
    }

    /// Sets the health-log retention: at most `n` entries per FPU (at least 1), the
    /// oldest deleted first when an entry is written.
    pub fn keep_health(&mut self, n: usize) {
        self.health_keep = n.max(1);
    }

    /// Appends to an FPU's health log, deleting its oldest entries beyond the retention
    /// ([`StatusDb::keep_health`]) in the same transaction.
    pub fn log_health(&self, serial: &str, entry: &HealthEntry) -> Result<(), DbError> {
        usable(serial)?;
        let mut wtxn = self.env.write_txn()?;
        // Entries of the same second keep their order by a running number.
        let prefix = format!("{serial}/{:012}-", entry.at_s);
        let same_second = self.health.prefix_iter(&wtxn, &prefix)?.count();
        let key = format!("{prefix}{same_second:06}");
        self.health
            .put(&mut wtxn, &key, &sealed("healthlog", &key, entry)?)?;
        // Keys sort by time, so the oldest come first.
        let fpu = format!("{serial}/");
        let raw = self.health;
        let total = raw.prefix_iter(&wtxn, &fpu)?.count();
        if total > self.health_keep {
            let old: Vec<String> = raw
                .prefix_iter(&wtxn, &fpu)?
                .take(total - self.health_keep)
                .map(|item| item.map(|(k, _)| k.to_string()))
                .collect::<Result<_, _>>()?;
            for k in old {
                raw.delete(&mut wtxn, &k)?;
            }
        }
        self.commit(wtxn)?;
        Ok(())
    }

    /// The pages each table holds now.
    pub fn pages(&self) -> Result<TablePages, DbError> {
        let rtxn = self.env.read_txn()?;
        let count =
            |s: heed::DatabaseStat| (s.branch_pages + s.leaf_pages + s.overflow_pages) as u64;
        let records = self.fpus.stat(&rtxn)?;
        let health = self.health.stat(&rtxn)?;
        Ok(TablePages {
            page_size: u64::from(records.page_size),
            records: count(records),
            health: count(health),
        })
    }

    /// An FPU's health log, oldest first.
    pub fn health_log(&self, serial: &str) -> Result<Vec<HealthEntry>, DbError> {
        usable(serial)?;
        let rtxn = self.env.read_txn()?;
        let prefix = format!("{serial}/");
        let mut out = Vec::new();
        for item in self.health.prefix_iter(&rtxn, &prefix)? {
            let (key, b) = item?;
            out.push(decode("healthlog", key, b)?);
        }
        Ok(out)
    }

    /// Stores a calibration table for `serial` in one durable transaction, as the next
    /// version of its tables (1 for the first): dated now on the wall clock and at
    /// `measured_at_s` on the caller's; returns the record stored.
    pub fn put_calibration(
        &self,
        serial: &str,
        table: &planner::model::calibration::FpuCalibration,
        residual_rms_deg: [f64; 2],
        samples: [usize; 2],
        measured_at_s: f64,
    ) -> Result<CalibrationRecord, DbError> {
        usable(serial)?;
        let mut wtxn = self.env.write_txn()?;
        let version = self.calibration_in(&wtxn, serial)?.map_or(0, |r| r.version) + 1;
        let stored_unix_s = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        let record = CalibrationRecord {
            format: CALIBRATION_FORMAT.into(),
            serial: serial.into(),
            version,
            stored_unix_s,
            measured_at_s,
            residual_rms_deg,
            samples,
            table: table.clone(),
        };
        self.calibrations
            .put(&mut wtxn, serial, &sealed("calibration", serial, &record)?)?;
        self.commit(wtxn)?;
        Ok(record)
    }

    /// The newest calibration table of a serial number, if it has one.
    pub fn get_calibration(&self, serial: &str) -> Result<Option<CalibrationRecord>, DbError> {
        let rtxn = self.env.read_txn()?;
        self.calibration_in(&rtxn, serial)
    }

    /// A calibration record read in `txn`: one that does not decode, or is of another
    /// format, is an error naming its serial number.
    fn calibration_in(
        &self,
        txn: &heed::RoTxn,
        serial: &str,
    ) -> Result<Option<CalibrationRecord>, DbError> {
        usable(serial)?;
        match self.calibrations.get(txn, serial)? {
            Some(b) => decode_calibration(serial, b).map(Some),
            None => Ok(None),
        }
    }

    /// Every calibration table, by serial number.
    pub fn calibrations(&self) -> Result<Vec<CalibrationRecord>, DbError> {
        let rtxn = self.env.read_txn()?;
        let mut out = Vec::new();
        for item in self.calibrations.iter(&rtxn)? {
            let (serial, b) = item?;
            out.push(decode_calibration(serial, b)?);
        }
        Ok(out)
    }

    /// Writes JSON bytes, sealed, as the calibration record of `serial` (tests of records
    /// whose checksum holds but whose content does not).
    #[doc(hidden)]
    pub fn put_calibration_bytes(&self, serial: &str, bytes: &[u8]) -> Result<(), DbError> {
        usable(serial)?;
        let mut wtxn = self.env.write_txn()?;
        self.calibrations
            .put(&mut wtxn, serial, &seal("calibration", serial, bytes))?;
        self.commit(wtxn)?;
        Ok(())
    }
}

/// Decodes a calibration record, refusing another format and tables whose knots and
/// values do not pair up (what the interpolation would index out of bounds on).
fn decode_calibration(serial: &str, bytes: &[u8]) -> Result<CalibrationRecord, DbError> {
    let r: CalibrationRecord = decode("calibration", serial, bytes)?;
    let bad = |why: String| DbError::BadRecord {
        table: "calibration",
        key: serial.to_string(),
        why,
    };
    if r.format != CALIBRATION_FORMAT {
        return Err(bad(format!(
            "format `{}`, this controller reads `{CALIBRATION_FORMAT}`",
            r.format
        )));
    }
    for (arm, t) in ["alpha", "beta"].iter().zip(&r.table.arms) {
        if t.knots.len() != t.values.len()
            || t.knots.len() < 2
            || !t.knots.windows(2).all(|w| w[0] < w[1])
            || t.values.iter().any(|v| !v.is_finite())
        {
            return Err(bad(format!(
                "its {arm} table has {} knots and {} values, not at least 2 increasing knots with finite values",
                t.knots.len(),
                t.values.len()
            )));
        }
    }
    Ok(r)
}
