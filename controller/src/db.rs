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

use std::fs::File;
use std::path::Path;

use focal_plane::kinematics;
use heed::types::{Bytes, SerdeJson, Str};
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

type Fpus = Database<'static, Str, SerdeJson<FpuRecord>>;
type Health = Database<'static, Str, SerdeJson<HealthEntry>>;
type Calibrations = Database<'static, Str, SerdeJson<CalibrationRecord>>;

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

/// Decodes a stored record, naming its table and key when it does not decode (heed's own
/// error says only what the JSON parser expected).
fn decode<T: serde::de::DeserializeOwned>(
    table: &'static str,
    key: &str,
    bytes: &[u8],
) -> Result<T, DbError> {
    serde_json::from_slice(bytes).map_err(|e| DbError::BadRecord {
        table,
        key: key.to_string(),
        why: e.to_string(),
    })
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
    fpus: Fpus,
    health: Health,
    calibrations: Calibrations,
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
                .max_dbs(4)
                .open(dir)
                .map_err(|e| DbError::Storage(format!("{}: {e}", dir.display())))?
        };
        let wtxn = env.write_txn()?;
        // (Three named databases of the four the environment allows; a database written
        // before the calibration tables gets an empty `calibration` one here.)
        let (fpus, health, calibrations) = env
            .create_databases_and_commit(wtxn, |dbo, wtxn| -> Result<_, heed::Error> {
                let fpus = dbo.create_database::<Str, SerdeJson<FpuRecord>>(wtxn, Some("fpu"))?;
                let health =
                    dbo.create_database::<Str, SerdeJson<HealthEntry>>(wtxn, Some("healthlog"))?;
                let calibrations = dbo.create_database::<Str, SerdeJson<CalibrationRecord>>(
                    wtxn,
                    Some("calibration"),
                )?;
                Ok(CommitOrAbort::<_, ()>::Commit((fpus, health, calibrations)))
            })?
            .unwrap_commit();
        Ok(StatusDb {
            env,
            fpus,
            health,
            calibrations,
            health_keep: HEALTH_KEEP,
            _lock: lock,
        })
    }

    /// The record of a serial number.
    pub fn get(&self, serial: &str) -> Result<Option<FpuRecord>, DbError> {
        let rtxn = self.env.read_txn()?;
        self.record(&rtxn, serial)
    }

    /// A record read in `txn`, decoded with its serial named if it is damaged.
    fn record(&self, txn: &heed::RoTxn, serial: &str) -> Result<Option<FpuRecord>, DbError> {
        usable(serial)?;
        match self.fpus.remap_data_type::<Bytes>().get(txn, serial)? {
            Some(b) => decode("fpu", serial, b).map(Some),
            None => Ok(None),
        }
    }

    /// Writes records in one durable transaction.
    pub fn put(&self, records: &[FpuRecord]) -> Result<(), DbError> {
        let mut wtxn = self.env.write_txn()?;
        for r in records {
            usable(&r.serial)?;
            self.fpus.put(&mut wtxn, &r.serial, r)?;
        }
        wtxn.commit()?;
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
            self.fpus.put(&mut wtxn, serial, &r)?;
        }
        wtxn.commit()?;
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
            self.fpus.put(&mut wtxn, serial, &r)?;
        }
        wtxn.commit()?;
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
            self.fpus.put(&mut wtxn, serial, &r)?;
        }
        wtxn.commit()?;
        Ok(())
    }

    /// Every record, by serial number.
    pub fn all(&self) -> Result<Vec<FpuRecord>, DbError> {
        let rtxn = self.env.read_txn()?;
        let mut out = Vec::new();
        for item in self.fpus.remap_data_type::<Bytes>().iter(&rtxn)? {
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
        self.health.put(&mut wtxn, &key, entry)?;
        // Keys sort by time, so the oldest come first.
        let fpu = format!("{serial}/");
        let raw = self.health.remap_data_type::<Bytes>();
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
        wtxn.commit()?;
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
        for item in self
            .health
            .remap_data_type::<Bytes>()
            .prefix_iter(&rtxn, &prefix)?
        {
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
        self.calibrations.put(&mut wtxn, serial, &record)?;
        wtxn.commit()?;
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
        match self
            .calibrations
            .remap_data_type::<Bytes>()
            .get(txn, serial)?
        {
            Some(b) => decode_calibration(serial, b).map(Some),
            None => Ok(None),
        }
    }

    /// Every calibration table, by serial number.
    pub fn calibrations(&self) -> Result<Vec<CalibrationRecord>, DbError> {
        let rtxn = self.env.read_txn()?;
        let mut out = Vec::new();
        for item in self.calibrations.remap_data_type::<Bytes>().iter(&rtxn)? {
            let (serial, b) = item?;
            out.push(decode_calibration(serial, b)?);
        }
        Ok(out)
    }

    /// Writes raw bytes as the calibration record of `serial` (tests of damaged records).
    #[doc(hidden)]
    pub fn put_calibration_bytes(&self, serial: &str, bytes: &[u8]) -> Result<(), DbError> {
        usable(serial)?;
        let mut wtxn = self.env.write_txn()?;
        self.calibrations
            .remap_data_type::<Bytes>()
            .put(&mut wtxn, serial, bytes)?;
        wtxn.commit()?;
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
