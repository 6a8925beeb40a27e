//! Recall at start: the controller pings the grid, waits for motions it did not start
//! (a predecessor was killed mid-move) to finish, reads the serial numbers and compares
//! every FPU's counts with the database. What it finds is reported, never silently
//! overwritten: a count outside the tracked interval makes the FPU UNKNOWN.

use std::sync::Arc;

use focal_plane::kinematics;
use fpu_firmware::wire::FpuState;
use serde::Serialize;

use super::{ControlError, Controller};
use crate::db::{StatusDb, TOLERANCE_DEG};
use crate::driver::{DriverError, GridDriver};
use crate::fps::FpuKnowledge;
use planner::instrument::Instrument;
use planner::model::ranges::{DRIVER_ALPHA, DRIVER_BETA, Ranges};

/// The instrument within the per-FPU limits the database records, where it records any
/// that differ from the driver's defaults (an explicit choice of other ranges is kept).
fn with_recorded_ranges(
    instrument: Arc<Instrument>,
    db: &StatusDb,
    serials: &[String],
) -> Result<Arc<Instrument>, ControlError> {
    if instrument.ranges != Ranges::Driver {
        return Ok(instrument);
    }
    let default = [DRIVER_ALPHA, DRIVER_BETA];
    let mut per = vec![default; serials.len()];
    for (f, serial) in serials.iter().enumerate() {
        // A silent FPU has no serial number to look up.
        if serial.is_empty() {
            continue;
        }
        if let Some(r) = db.get(serial)? {
            per[f] = [r.alpha_limits, r.beta_limits];
        }
    }
    if per.iter().all(|r| *r == default) {
        return Ok(instrument);
    }
    let narrowed = instrument
        .within(Ranges::PerFpu(per))
        .map_err(ControlError::Ranges)?;
    Ok(Arc::new(narrowed))
}

/// How long start waits for motions already running (ms).
const WAIT_FOR_MOTION_MS: u64 = 90_000;

/// What the recall found.
#[derive(Debug, Clone, Default, Serialize)]
pub struct StartReport {
    /// FPUs in the grid.
    pub fpus: usize,
    /// FPUs that did not answer (no power, no connection): fixed and unknown.
    pub silent: Vec<usize>,
    /// FPUs the database does not know yet: unknown until metrology.
    pub new: Vec<usize>,
    /// FPUs whose counts lie outside the tracked interval (moved or power-cycled while
    /// the controller was down): unknown until metrology.
    pub mismatched: Vec<usize>,
    /// Of the mismatched FPUs, those whose counters restarted (reference lost: a power
    /// cycle) while the database held a move's envelope: their counts may even lie inside
    /// it, and still say nothing.
    #[serde(default)]
    pub restarted: Vec<usize>,
    /// FPUs that were still moving when the controller started (a motion started by a
    /// predecessor); start waited for them.
    pub were_moving: Vec<usize>,
    /// Of those, FPUs the driver still had moving when start gave up waiting (the end of
    /// their motion not heard: the driver pings no FPU it has moving), so their counts are
    /// of before it: they keep the envelope of their path until stopped and counted.
    #[serde(default)]
    pub still_moving: Vec<usize>,
    /// FPUs whose database record still held a whole path's envelope (the predecessor
    /// stopped before the move's end was written) and whose counts lie inside it.
    pub interrupted_moves: Vec<usize>,
    /// FPUs holding a waveform nobody will execute (an upload, or the move after it, was
    /// interrupted): discarded with ABORT_MOTION (→ RESTING).
    pub interrupted_uploads: Vec<usize>,
    /// Locked FPUs and FPUs the layout marks locked: fixed obstacles.
    pub fixed: Vec<usize>,
}

impl StartReport {
    /// Whether every working FPU is known.
    pub fn all_known(&self) -> bool {
        self.new.is_empty() && self.mismatched.is_empty() && self.silent.is_empty()
    }
}

impl Controller {
    /// Takes over a connected grid with its database.
    pub async fn start(
        mut driver: GridDriver,
        mut db: StatusDb,
        instrument: Arc<Instrument>,
    ) -> Result<(Controller, StartReport), ControlError> {
        // Damaged records (their checksum or format does not hold) are quarantined first:
        // their FPUs are then new, UNKNOWN until metrology, as any the database lacks.
        let quarantined = db.quarantine_damaged()?;
        let n = driver.core.fpus.len();
        if instrument.layout.units.len() != n {
            return Err(ControlError::Serials(format!(
                "the layout has {} FPUs, the driver {n}",
                instrument.layout.units.len()
            )));
        }
        let mut report = StartReport {
            fpus: n,
            ..StartReport::default()
        };
        tolerate_lost_frames(driver.ping(&[]).await)?;
        // Motions a predecessor started run on; wait for them before trusting counts.
        let busy = |d: &GridDriver| {
            (0..n)
                .filter(|&f| {
                    matches!(
                        d.core.fpus[f].state,
                        FpuState::Moving | FpuState::DatumSearch
                    )
                })
                .collect::<Vec<_>>()
        };
        report.were_moving = busy(&driver);
        // Asked every 2 s: one whose end-of-motion message was lost answers at rest.
        let t0 = driver.now_ms();
        let mut polls = 0;
        while !busy(&driver).is_empty() && driver.now_ms() - t0 < WAIT_FOR_MOTION_MS {
            driver.run_for(250).await?;
            polls += 1;
            if polls % 8 == 0 {
                let still = busy(&driver);
                tolerate_lost_frames(driver.ping_busy(&still).await)?;
            }
        }
        tolerate_lost_frames(driver.ping(&[]).await)?;
        report.still_moving = busy(&driver);
        let silent: Vec<usize> = (0..n)
            .filter(|&f| driver.core.fpus[f].state == FpuState::Unknown)
            .collect();
        let answering: Vec<usize> = (0..n).filter(|f| !silent.contains(f)).collect();
        let _ = driver.firmware_versions(&answering).await;
        tolerate_lost_frames(driver.serial_numbers(&answering).await.map(|_| ()))?;
        let serial_texts = |d: &GridDriver| -> Vec<String> {
            d.core.fpus.iter().map(|m| m.serial_text()).collect()
        };
        // A reply lost on a noisy bus leaves an FPU unread; a damaged one can read as
        // another FPU's serial number or as one the database holds at another place:
        // those FPUs are asked again (what they said forgotten,
        // so that a reply lost on the noisy bus is not taken for the damaged one), up to
        // three times, before the grid is refused.
        let mut doubtful = doubtful_serials(&db, &serial_texts(&driver), &answering)?;
        for _ in 0..3 {
            if doubtful.is_empty() {
                break;
            }
            for &f in &doubtful {
                driver.core.fpus[f].serial = None;
            }
            tolerate_lost_frames(driver.serial_numbers(&doubtful).await.map(|_| ()))?;
            doubtful = doubtful_serials(&db, &serial_texts(&driver), &answering)?;
        }
        // Still without a serial number: it cannot be looked up, so it counts as silent.
        let silent: Vec<usize> = (0..n)
            .filter(|&f| silent.contains(&f) || driver.core.fpus[f].serial_text().is_empty())
            .collect();
        let answering: Vec<usize> = (0..n).filter(|f| !silent.contains(f)).collect();
        let serials = serial_texts(&driver);
        check_serials(&serials, &silent)?;
        check_places(&db, &serials, &answering)?;

        let mut knowledge = vec![FpuKnowledge::default(); n];
        for f in 0..n {
            let m = &driver.core.fpus[f];
            let k = &mut knowledge[f];
            k.fixed = instrument.layout.units[f].locked || m.state == FpuState::Locked;
            if k.fixed {
                report.fixed.push(f);
            }
            if silent.contains(&f) {
                k.fixed = true;
                k.unknown = true;
                k.silent_at_start = true;
                k.may_hold_waveform = true;
                report.silent.push(f);
                continue;
            }
            if matches!(
                m.state,
                FpuState::Loading | FpuState::ReadyForward | FpuState::ReadyReverse
            ) {
                report.interrupted_uploads.push(f);
            }
            let Some(r) = db.get(&serials[f])? else {
                k.unknown = true;
                report.new.push(f);
                continue;
            };
            k.travelled = r.travelled;
            let counted = [m.steps[0] + r.offset[0], m.steps[1] + r.offset[1]];
            let (a, b) = (
                kinematics::alpha_deg(counted[0]),
                kinematics::beta_deg(counted[1]),
            );
            let point = r.at_rest();
            // Counters that restarted since (reference lost) mean nothing inside an
            // envelope: the FPU may have stopped anywhere on its path.
            let restarted = r.referenced && !m.status.referenced() && !point;
            if !restarted && r.alpha.contains(a, TOLERANCE_DEG) && r.beta.contains(b, TOLERANCE_DEG)
            {
                k.offset = r.offset;
                k.spread = r.spread;
                // (One still moving keeps its envelope until it is stopped and counted.)
                if !point && !report.still_moving.contains(&f) {
                    report.interrupted_moves.push(f);
                }
            } else {
                k.unknown = true;
                report.mismatched.push(f);
                if restarted {
                    report.restarted.push(f);
                }
            }
        }
        let seen = last_seen(&db, &report.silent)?;
        for (&f, (place, record)) in &seen {
            knowledge[f].last_seen = *place;
            knowledge[f].last_record = Some(*record);
        }
        let instrument = with_recorded_ranges(instrument, &db, &serials)?;
        let mut c = Controller {
            driver,
            db,
            instrument,
            knowledge,
            serials,
            engineering_override: false,
            halt_on_contact: true,
            journal: Vec::new(),
            admitted: None,
            last_move: None,
            retraceable: None,
            lost_steps_mm: super::METROLOGY_AGREEMENT_MM,
            blocked_partings: Vec::new(),
            watch: None,
        };
        for q in &quarantined {
            c.journal.push(format!("start: {q}"));
        }
        for &f in &report.mismatched {
            let r = c.db.get(&c.serials[f])?.expect("checked above");
            let m = &c.driver.core.fpus[f];
            let counted = [m.steps[0] + r.offset[0], m.steps[1] + r.offset[1]];
            let counts = format!(
                "counts alpha {} beta {} steps (alpha {:.2}°, beta {:.2}°, {:?})",
                m.steps[0],
                m.steps[1],
                kinematics::alpha_deg(counted[0]),
                kinematics::beta_deg(counted[1]),
                m.state
            );
            let tracked = format!(
                "alpha {:.2}..{:.2}°, beta {:.2}..{:.2}°",
                r.alpha.lo, r.alpha.hi, r.beta.lo, r.beta.hi
            );
            let line = if report.restarted.contains(&f) {
                format!(
                    "start: {} ({}) {counts}: its counters restarted (power cycled, or the simulator restarted) while the database holds a move's envelope, {tracked}, so they say nothing of where it stopped: UNKNOWN until measured by metrology",
                    c.name(f),
                    c.serials[f]
                )
            } else {
                format!(
                    "start: {} ({}) {counts} lie outside the tracked {tracked}: UNKNOWN until measured by metrology",
                    c.name(f),
                    c.serials[f]
                )
            };
            tracing::warn!("{line}");
            c.journal.push(line);
            c.log_health(f, "mismatch at start: unknown until measured")?;
        }
        for &f in &report.still_moving {
            c.note(format!(
                "start: {} still moving after {} s (the end of its motion not heard): its counts are of before it; its path's envelope kept until it is stopped and counted",
                c.name(f),
                WAIT_FOR_MOTION_MS / 1000
            ));
        }
        for (&f, (place, _)) in &seen {
            c.note(match place {
                Some(p) => format!(
                    "start: {} silent: a fixed obstacle where the database last saw it at rest, alpha {:.2}° beta {:.2}°",
                    c.name(f),
                    kinematics::alpha_deg(p[0]),
                    kinematics::beta_deg(p[1])
                ),
                None => format!(
                    "start: {} silent: the database last saw it inside a move's envelope, so where it stopped is not known",
                    c.name(f)
                ),
            });
        }
        let held = c.hold_beside_unplaced();
        if !held.is_empty() {
            let unplaced = c.unplaced();
            c.note(format!(
                "start: {} silent FPUs have no known place{}: their {} reach neighbours{} are held still (nothing that could touch them moves) until metrology places them (`fps recover --metrology …`)",
                unplaced.len(),
                c.layout_ids(&unplaced),
                held.len(),
                c.layout_ids(&held)
            ));
        }
        // Waveforms loaded by a predecessor are of a plan nobody holds any more.
        for &f in &report.interrupted_uploads {
            c.driver
                .core
                .send(f, fpu_firmware::wire::Request::AbortMotion);
        }
        if !report.interrupted_uploads.is_empty() {
            tolerate_lost_frames(c.driver.settle().await)?;
            c.note(format!(
                "start: {} FPUs held waveforms of an interrupted upload: discarded",
                report.interrupted_uploads.len()
            ));
        }
        // A move the predecessor did not see to its end: it ran (the counts lie in its
        // envelope), so it counts, and the intervals collapse to where the FPUs are.
        let moved = report.interrupted_moves.clone();
        c.collapse(&moved, true)?;
        // It is the move a recovery may play backwards, as if this controller had run it.
        c.retraceable = c.interrupted_move(&moved)?;
        c.note(format!(
            "start: {n} FPUs, {} silent, {} new, {} mismatched, {} were moving, {} interrupted moves, {} interrupted uploads",
            report.silent.len(),
            report.new.len(),
            report.mismatched.len(),
            report.were_moving.len(),
            report.interrupted_moves.len(),
            report.interrupted_uploads.len()
        ));
        Ok((c, report))
    }

    /// Collapses the intervals of `fpus` to their positions (counting a move if `moved`).
    /// Only FPUs whose counts this session has read are written at rest: one silent since
    /// the start (its position is a place the database or the camera gave), one whose last
    /// command went unanswered, or one the driver has moving keeps its record — a move's
    /// envelope stays one until counts read after the move collapse it. (Every caller
    /// passes counted FPUs only; this is the rule's last guard.)
    pub(super) fn collapse(&mut self, fpus: &[usize], moved: bool) -> Result<(), ControlError> {
        let uncounted: Vec<usize> = fpus
            .iter()
            .copied()
            .filter(|&f| self.knowledge[f].silent_at_start || !self.answers(f) || self.moving(f))
            .collect();
        if !uncounted.is_empty() {
            tracing::warn!(
                "records of FPUs {uncounted:?} (driver ids) not collapsed: their counts were not read"
            );
        }
        let fpus: Vec<usize> = fpus
            .iter()
            .copied()
            .filter(|f| !uncounted.contains(f))
            .collect();
        let fpus = fpus.as_slice();
        let at = self.positions();
        let serials = self.serial_refs(fpus);
        let knowledge = &self.knowledge;
        let mirrors = &self.driver.core.fpus;
        self.db.update(&serials, (0.0, 0.0), |k, r| {
            let f = fpus[k];
            r.referenced = mirrors[f].status.referenced();
            r.driver = Some(f);
            if moved {
                r.count_move();
            }
            r.rest_at(at[f], knowledge[f].spread);
            r.offset = knowledge[f].offset;
        })?;
        Ok(())
    }

    /// Takes the firmware's counts as the truth for FPUs the database does not know yet
    /// (a simulator or a freshly assembled grid, all at their power-on datum) — never for
    /// FPUs whose counts contradict the database, which only metrology can restore.
    pub fn adopt_counts(&mut self, new: &[usize]) -> Result<(), ControlError> {
        let known: Vec<&str> = new.iter().map(|&f| self.serials[f].as_str()).collect();
        for (&f, serial) in new.iter().zip(&known) {
            if self.db.get(serial)?.is_some() {
                return Err(ControlError::Serials(format!(
                    "FPU {f} ({serial}) is in the database: only metrology may restore it"
                )));
            }
        }
        for &f in new {
            self.knowledge[f].unknown = false;
            self.knowledge[f].offset = [0, 0];
            self.knowledge[f].spread = [0, 0];
        }
        self.collapse(new, false)?;
        self.note(format!(
            "start: the counts of {} new FPUs adopted",
            new.len()
        ));
        Ok(())
    }

    /// Appends to an FPU's health log.
    pub(super) fn log_health(&self, f: usize, event: &str) -> Result<(), ControlError> {
        let counters = self
            .db
            .get(&self.serials[f])?
            .map(|r| r.counters)
            .unwrap_or_default();
        let entry = crate::db::HealthEntry {
            at_s: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs()),
            event: event.to_string(),
            counters,
        };
        self.db.log_health(&self.serials[f], &entry)?;
        Ok(())
    }
}

/// Silent FPUs are found by their missing replies, and a CAN buffer overflow an FPU
/// warns of lost a frame the start asks again for (every reply came, or it would be a
/// time-out); only other failures stop the start.
fn tolerate_lost_frames(r: Result<(), DriverError>) -> Result<(), ControlError> {
    match r {
        Ok(()) | Err(DriverError::Timeout(_) | DriverError::CanOverflow(_)) => Ok(()),
        Err(e) => Err(e.into()),
    }
}

/// Refuses a grid whose FPUs answer at other driver ids than the database last saw them
/// at ([`super::GatewayOrder`]).
fn check_places(
    db: &StatusDb,
    serials: &[String],
    answering: &[usize],
) -> Result<(), ControlError> {
    let mut moved = Vec::new();
    for &f in answering {
        if let Some(was) = db.get(&serials[f])?.and_then(|r| r.driver)
            && was != f
        {
            moved.push((f, was, serials[f].clone()));
        }
    }
    if moved.is_empty() {
        Ok(())
    } else {
        Err(ControlError::GatewayOrder(super::GatewayOrder { moved }))
    }
}

/// Per silent FPU: its position if the record was at rest (`None` inside a move's
/// envelope), and the record's interval (true steps).
type LastSeen = std::collections::BTreeMap<usize, (Option<[i32; 2]>, [[i32; 2]; 2])>;

/// Where the database last saw each of the `silent` FPUs, by the driver id it last
/// answered at (one record only may claim it). FPUs no record claims are left out.
fn last_seen(db: &StatusDb, silent: &[usize]) -> Result<LastSeen, ControlError> {
    let mut seen = std::collections::BTreeMap::new();
    if silent.is_empty() {
        return Ok(seen);
    }
    let records = db.all()?;
    for &f in silent {
        let mut claims = records.iter().filter(|r| r.driver == Some(f));
        if let (Some(r), None) = (claims.next(), claims.next()) {
            let mid = |i: &crate::db::Interval| (i.lo + i.hi) / 2.0;
            let place = [
                kinematics::alpha_steps(mid(&r.alpha)),
                kinematics::beta_steps(mid(&r.beta)),
            ];
            let interval = [
                [
                    kinematics::alpha_steps(r.alpha.lo),
                    kinematics::alpha_steps(r.alpha.hi),
                ],
                [
                    kinematics::beta_steps(r.beta.lo),
                    kinematics::beta_steps(r.beta.hi),
                ],
            ];
            seen.insert(f, (r.at_rest().then_some(place), interval));
        }
    }
    Ok(seen)
}

/// Answering FPUs whose serial number another answering FPU shares, or which the
/// database last saw at another driver id.
fn doubtful_serials(
    db: &StatusDb,
    serials: &[String],
    answering: &[usize],
) -> Result<Vec<usize>, ControlError> {
    let mut count = std::collections::HashMap::new();
    for &f in answering {
        *count.entry(serials[f].as_str()).or_insert(0usize) += 1;
    }
    let mut doubtful = Vec::new();
    for &f in answering {
        // (Not read: nothing to look up.)
        if serials[f].is_empty() {
            doubtful.push(f);
            continue;
        }
        let elsewhere = db
            .get(&serials[f])?
            .and_then(|r| r.driver)
            .is_some_and(|was| was != f);
        if count[serials[f].as_str()] > 1 || elsewhere {
            doubtful.push(f);
        }
    }
    Ok(doubtful)
}

fn check_serials(serials: &[String], silent: &[usize]) -> Result<(), ControlError> {
    let mut seen = std::collections::HashMap::new();
    for (f, s) in serials.iter().enumerate() {
        if silent.contains(&f) {
            continue;
        }
        if s.is_empty() {
            return Err(ControlError::Serials(format!(
                "FPU {f} has no serial number"
            )));
        }
        if let Some(other) = seen.insert(s.as_str(), f) {
            return Err(ControlError::Serials(format!(
                "FPUs {other} and {f} both have serial number {s}"
            )));
        }
    }
    Ok(())
}
