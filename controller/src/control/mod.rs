//! The FPS controller: the grid driver, the status database and the instrument model
//! together, behind the FPS state machine (seed Table 2, Figure 8).
//!
//! Every operation is admitted by the state machine first; every motion must pass the
//! independent path verification from the positions the controller trusts (an
//! engineering override exists, is logged, and is off by default); the database is
//! written, durably, before each move (the envelope of the whole path), after it (the
//! measured counts) and when the controller stops. Positions are the firmware's counts
//! plus a per-FPU offset, zero after a datum and set when metrology restores an FPU whose
//! counters were reset (a power failure).
//!
//! Start and state:
//! * [`start`] — recall at start: consistency of the firmware with the database,
//!   interrupted uploads and moves, silent FPUs.
//! * [`order`] — FPUs answering elsewhere than before: gateways in another order.
//! * [`strays`] — waveforms outside a move discarded before its SYNC.
//! * [`watch`] — what a live view is handed after every journal line.
//!
//! Moving:
//! * [`moves`] — verified moves, reverse, calibration moves.
//! * [`audit`] — the ledger of every motion the gate let through.
//! * [`envelope`] — what a path's counters pass through, for the database.
//! * [`confirm`] — counts confirmed before they are written.
//! * [`correct`] — the final adjustment after a blind move, and the way home over it.
//!
//! Measuring:
//! * [`measure`] — metrology: sightings to angles, UNKNOWN FPUs restored.
//! * [`rebase`] — counters brought back over the FPU's travel.
//!
//! Recovering:
//! * [`recover`] — datum, initialisation, recovery after faults (seed §4.2).
//! * [`retrace`] — the last move played back after it was cut short.
//! * [`parting`] — FPUs the model sees nearly touching parted.
//! * [`joint_free`] — free commands, one arm or both at once.
//! * [`make_way`] — a freed neighbour making way for an FPU caught between two.
//! * [`limit_switch`] — FPUs on their alpha limit switch freed before a datum search.
//! * [`error`] — why an operation did not happen or did not finish.

mod audit;
mod confirm;
mod correct;
mod envelope;
mod error;
mod joint_free;
mod limit_switch;
mod make_way;
mod measure;
mod moves;
mod order;
mod parting;
mod rebase;
mod recover;
mod retrace;
mod start;
mod strays;
pub mod tables;
mod watch;

use std::sync::Arc;

use crate::db::StatusDb;
use crate::driver::GridDriver;
use crate::fps::{self, FpsStatus, FpuKnowledge, Operation};
use planner::instrument::Instrument;

pub use audit::AdmittedMotion;
pub use correct::{Adjustment, CorrectionLimits, CorrectionReport, corrected_steps};
pub use error::ControlError;
pub use measure::{METROLOGY_AGREEMENT_MM, MeasureReport};
pub use moves::MoveReport;
pub use order::GatewayOrder;
pub use recover::RecoverReport;
pub use start::StartReport;
pub use watch::{Snapshot, Tracked, Watch};

/// The controller of one grid.
pub struct Controller {
    /// The grid driver.
    pub driver: GridDriver,
    /// The status database.
    pub db: StatusDb,
    /// The instrument model (layout, planning geometry, verifier).
    pub instrument: Arc<Instrument>,
    /// What the controller knows of each FPU beyond its mirror.
    pub knowledge: Vec<FpuKnowledge>,
    /// Serial numbers, by driver id.
    pub serials: Vec<String>,
    /// Lets an unverified motion run. Off by default; every use is logged.
    pub engineering_override: bool,
    /// Aborts the FPUs still moving when one meets a contact (on by default). Off, a
    /// move runs on as the MOONS driver's wait lets it, and neighbours may run into the
    /// stopped FPU: the cascades recovery must undo after a controller crash mid-move.
    pub halt_on_contact: bool,
    /// What the controller did, in order (also logged with `tracing`).
    pub journal: Vec<String>,
    /// Every motion the verification gate let through, when kept (`None`, the default:
    /// not kept; a test harness sets `Some(vec![])` to audit what the FPUs executed).
    pub admitted: Option<Vec<AdmittedMotion>>,
    /// The last move loaded (what REVERSE plays backwards).
    last_move: Option<planner::Move>,
    /// The last forward move (target or calibration move), until it is reversed, a
    /// datum search runs or recovery has retraced it.
    retraceable: Option<retrace::Executed>,
    /// A KNOWN FPU seen further than this from where its counts put it has lost steps
    /// (mm; default [`METROLOGY_AGREEMENT_MM`]). A grid whose gearboxes are not
    /// calibrated lands blind moves up to ~0.2 mm off its counts, so a session on one
    /// widens it: lost steps below the bound then go unseen, and corrections take them.
    pub lost_steps_mm: f64,
    /// Parting moves (FPU, direction) that met a contact in this recovery: not tried
    /// again in its next rounds.
    blocked_partings: Vec<(usize, [i32; 2])>,
    /// Who is told of every journal line ([`Controller::set_watch`]).
    watch: Option<Box<dyn Watch>>,
}

impl Controller {
    /// Number of FPUs.
    pub fn len(&self) -> usize {
        self.knowledge.len()
    }

    /// Whether the grid has no FPUs.
    pub fn is_empty(&self) -> bool {
        self.knowledge.is_empty()
    }

    /// True positions (counts + offsets, or where the database last saw an FPU silent at
    /// the start), in steps from the datum.
    pub fn positions(&self) -> Vec<[i32; 2]> {
        self.driver
            .core
            .fpus
            .iter()
            .zip(&self.knowledge)
            .map(|(m, k)| {
                // (Only an FPU silent at the start has a place of the database's.)
                k.last_seen
                    .unwrap_or([m.steps[0] + k.offset[0], m.steps[1] + k.offset[1]])
            })
            .collect()
    }

    /// The FPS flags.
    pub fn status(&self) -> FpsStatus {
        fps::status(&self.driver.core.fpus, &self.knowledge)
    }

    /// Whether `op` is allowed now.
    pub fn admit(&self, op: Operation) -> Result<(), ControlError> {
        fps::admit(op, self.status()).map_err(ControlError::Refused)
    }

    /// Fixed obstacles: locked in the layout, locked now, not answering, or held beside
    /// a silent FPU with no known place.
    pub fn fixed(&self) -> Vec<bool> {
        self.knowledge.iter().map(|k| k.fixed || k.held).collect()
    }

    /// FPUs silent at the start whose place is not known (the database last saw them
    /// inside a move's envelope, or not at all): their reach neighbours are held.
    pub fn unplaced(&self) -> Vec<usize> {
        (0..self.len())
            .filter(|&f| self.knowledge[f].silent_at_start && self.knowledge[f].last_seen.is_none())
            .collect()
    }

    /// Holds still every reach neighbour of an [`Controller::unplaced`] FPU (and lets go
    /// of the others): returns those held now.
    fn hold_beside_unplaced(&mut self) -> Vec<usize> {
        let mut held = vec![false; self.len()];
        for u in self.unplaced() {
            for &j in &self.instrument.geometry.reach[u] {
                held[j] = !self.knowledge[j].fixed;
            }
        }
        for (k, h) in self.knowledge.iter_mut().zip(&held) {
            k.held = *h;
        }
        (0..self.len()).filter(|&f| held[f]).collect()
    }

    /// FPU `f` (driver id) for the journal and the log: "FPU 213 (driver 212)", the
    /// layout id first because that is the number people and the layout file use.
    pub fn name(&self, f: usize) -> String {
        match self.instrument.layout.units.get(f) {
            Some(u) => format!("FPU {} (driver {f})", u.id),
            None => format!("driver FPU {f}"),
        }
    }

    /// The layout ids of driver ids `fpus` ([`layout_ids`]).
    pub fn layout_ids(&self, fpus: &[usize]) -> String {
        layout_ids(&self.instrument.layout, fpus)
    }

    fn note(&mut self, line: String) {
        tracing::info!("{line}");
        self.publish(line.clone());
        self.journal.push(line);
    }

    fn serial_refs(&self, fpus: &[usize]) -> Vec<&str> {
        fpus.iter().map(|&f| self.serials[f].as_str()).collect()
    }

    /// Locks an FPU (LOCK_UNIT): from now on a fixed obstacle every plan must avoid.
    pub async fn lock(&mut self, fpu: usize) -> Result<(), ControlError> {
        self.driver.lock(fpu).await?;
        self.knowledge[fpu].fixed = true;
        self.note(format!("{} locked: a fixed obstacle", self.name(fpu)));
        self.log_health(fpu, "locked")?;
        Ok(())
    }

    /// Locks again every fixed FPU that answers but is no longer locked (a power cycle
    /// unlocks an FPU: it would take part in a SYNC execute, and in the planners' eyes it
    /// is an obstacle that never moves); not one silent when the session started, which
    /// was never locked. First, a mover the last reply showed LOCKED (this controller
    /// locks only fixed FPUs: a damaged reply) is asked again, so that no upload or
    /// datum search refuses or skips it on a damaged reply's word; one that is truly
    /// locked becomes a fixed obstacle.
    async fn relock_fixed(&mut self) -> Result<(), ControlError> {
        use fpu_firmware::wire::FpuState;
        let doubtful: Vec<usize> = (0..self.len())
            .filter(|&f| {
                !self.knowledge[f].fixed && self.driver.core.fpus[f].state == FpuState::Locked
            })
            .collect();
        if !doubtful.is_empty() {
            match self.driver.ping(&doubtful).await {
                Ok(()) | Err(crate::driver::DriverError::Timeout(_)) => {}
                Err(e) => return Err(e.into()),
            }
            // Locked still, by none of this controller's commands (a damaged frame, an
            // engineer's `fps fpu … lock`): it is respected, as at the start, and every
            // plan goes round it.
            for &f in &doubtful {
                if self.driver.core.fpus[f].state == FpuState::Locked && self.answers(f) {
                    self.knowledge[f].fixed = true;
                    self.note(format!(
                        "{} was found LOCKED, not by this controller: a fixed obstacle (`fps fpu --gateways … --fpu {f} unlock`, then `fps recover --metrology …`, brings it back)",
                        self.name(f)
                    ));
                    self.log_health(f, "found locked: a fixed obstacle")?;
                }
            }
        }
        for f in 0..self.len() {
            let state = self.driver.core.fpus[f].state;
            if !self.knowledge[f].fixed
                || self.knowledge[f].silent_at_start
                || !self.answers(f)
                || matches!(
                    state,
                    FpuState::Locked | FpuState::Moving | FpuState::DatumSearch
                )
            {
                continue;
            }
            // A reboot restarted its counters where it stands: a fixed FPU has not moved,
            // so the database's position gives the offset back.
            let rebooted =
                state == FpuState::Uninitialized && !self.driver.core.fpus[f].status.referenced();
            if rebooted && let Some(r) = self.db.get(&self.serials[f])? {
                let held = [
                    focal_plane::kinematics::alpha_steps((r.alpha.lo + r.alpha.hi) / 2.0),
                    focal_plane::kinematics::beta_steps((r.beta.lo + r.beta.hi) / 2.0),
                ];
                let counts = self.driver.core.fpus[f].steps;
                self.knowledge[f].offset = [held[0] - counts[0], held[1] - counts[1]];
            }
            match self.driver.lock(f).await {
                Ok(()) => {
                    self.note(format!(
                        "{} is fixed but was found {state:?} (power cycled?): locked again{}",
                        self.name(f),
                        if rebooted {
                            ", where the database holds it"
                        } else {
                            ""
                        }
                    ));
                    self.log_health(f, "found unlocked: locked again")?;
                }
                Err(e) => self.note(format!("{}: locking it again failed: {e}", self.name(f))),
            }
        }
        Ok(())
    }

    /// Pings every FPU and writes the measured positions of the known ones: what the
    /// controller does when it stops.
    pub async fn shutdown(mut self) -> Result<(), ControlError> {
        let _ = self.driver.ping(&[]).await;
        self.relock_fixed().await?;
        let known = self.known_answering();
        let known = self.confirmed(&known).await?;
        self.collapse(&known, false)?;
        self.note("shutdown: positions stored".into());
        Ok(())
    }

    /// Known FPUs that answered their last command and are at rest (the driver pings no
    /// FPU it has moving: a lost end-of-motion message leaves its counts of before).
    fn known_answering(&self) -> Vec<usize> {
        (0..self.len())
            .filter(|&f| !self.knowledge[f].unknown && self.answers(f) && !self.moving(f))
            .collect()
    }

    /// Whether the driver has the FPU moving (a waveform or a datum search).
    fn moving(&self, f: usize) -> bool {
        matches!(
            self.driver.core.fpus[f].state,
            fpu_firmware::wire::FpuState::Moving | fpu_firmware::wire::FpuState::DatumSearch
        )
    }

    /// Whether the FPU's last command was answered (it is powered and connected).
    fn answers(&self, f: usize) -> bool {
        let m = &self.driver.core.fpus[f];
        m.state != fpu_firmware::wire::FpuState::Unknown && m.pending.is_empty()
    }
}

/// The layout ids of driver ids `fpus`, to follow a driver error (which counts in driver
/// ids) where a person reads it: " (layout ids 463, 497, 531)"; empty for none.
pub fn layout_ids(layout: &focal_plane::layout::Layout, fpus: &[usize]) -> String {
    const SHOWN: usize = 8;
    if fpus.is_empty() {
        return String::new();
    }
    let ids: Vec<String> = fpus
        .iter()
        .take(SHOWN)
        .map(|&f| layout.units.get(f).map_or("?".into(), |u| u.id.to_string()))
        .collect();
    let more = if fpus.len() > SHOWN { ", …" } else { "" };
    let word = if fpus.len() == 1 { "id" } else { "ids" };
    format!(" (layout {word} {}{more})", ids.join(", "))
}
