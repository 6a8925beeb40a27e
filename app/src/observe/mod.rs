//! A full observation through the FPS controller: start (recall from the status
//! database), metrology or adopted counts for FPUs it does not know, initialise (datum,
//! moving near the datum first where needed), conflict check, plan, verify, upload, SYNC
//! execute, metrology check, reverse, shutdown.
//!
//! The grid is the in-process simulator behind in-memory pipes — in virtual time when the
//! tokio clock is paused ([`virtual_runtime`]), in real time otherwise — or external
//! gateways over TCP (real hardware, or `fps sim`), with the metrology camera on the
//! network if one is given. [`Session`] holds the grid and the controller from one
//! observation to the next (`fps soak` runs many on one).

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use focal_plane::targets::TargetSet;
use gateway_sim::{Fault, Trigger};
use planner::problem::Why;
use planner::{Plan, Problem};
use serde::Serialize;

use crate::setup::{Instrument, Planner};

mod accuracy;
mod cycle;
mod eye;
pub mod preplanned;
mod session;
mod tables;

pub use accuracy::{Accuracy, Metrology, seen_from, targets_reached, truly_from};
pub use cycle::{Adjusted, Arrival, Arrived, Correction, Cycle};
pub use session::Session;
pub use tables::TablesUsed;

/// Where the grid is.
#[derive(Debug, Clone, Default)]
pub enum Gateways {
    /// The in-process simulator (metrology available).
    #[default]
    Simulated,
    /// External gateways, one address per gateway in order.
    Tcp(Vec<SocketAddr>),
}

/// Options of an observation.
#[derive(Debug, Clone)]
pub struct ObserveOptions {
    /// Which planner.
    pub planner: Planner,
    /// Seed of the simulator and the planner.
    pub seed: u64,
    /// Metrology noise (mm, 1σ).
    pub metrology_sigma_mm: f64,
    /// A fibre within this of its target counts as on target (mm).
    pub on_target_mm: f64,
    /// The status database directory (default: a fresh temporary one).
    pub db: Option<PathBuf>,
    /// The grid.
    pub gateways: Gateways,
    /// The metrology camera on the network, for external gateways (`fps sim` serves one
    /// on the port after its gateways'): every FPU is measured before planning (UNKNOWN
    /// ones restored) and again after the move.
    pub metrology: Option<SocketAddr>,
    /// Take the counts of FPUs the database does not know as true (no metrology).
    pub adopt_counts: bool,
    /// Faults to schedule in the in-process simulator.
    pub faults: Vec<(Trigger, Fault)>,
    /// Where progress goes (datum searches, uploads, motions, planning).
    pub progress: Arc<dyn crate::progress::Progress>,
    /// Record the in-process simulator's inputs and frames, for `fps replay`, naming
    /// the run as this (its layout and seed must be the run's).
    pub record: Option<crate::record::Source>,
    /// Health-log entries kept per FPU in the status database.
    pub health_keep: usize,
    /// Capture files for every CAN frame of the in-process simulator (or, on external
    /// gateways, of the TCP streams to them).
    pub capture: gateway_sim::capture::CaptureArgs,
    /// Nanoseconds since the Unix epoch at simulation time 0 in captures: 0 in virtual
    /// time, the wall clock at the start in real time.
    pub capture_epoch_ns: u64,
    /// The live view watching the in-process simulator and the controller.
    pub web: Option<Arc<dyn crate::view::View>>,
    /// The in-process simulator's positioning error model (none: exact mechanics).
    pub errors: gateway_sim::ErrorModel,
    /// Correction moves after the blind move (seed Figure 12), each from a fresh
    /// measurement; 0: none (needs a camera).
    pub corrections: usize,
    /// What a correction may do.
    pub correction_limits: controller::control::CorrectionLimits,
    /// A KNOWN FPU seen further than this from its counts has lost steps (mm; `None`:
    /// the controller's default). Uncalibrated gearboxes need a wider bound.
    pub lost_steps_mm: Option<f64>,
    /// Metrology exposures averaged for each measurement after a move (at least 1): the
    /// camera's noise and seeing average down, the fibres' places do not.
    pub exposures: usize,
    /// The gearbox calibration tables the session uses (seed §5.2).
    pub tables: Tables,
}

/// Which gearbox calibration tables a session turns targets into counts with.
#[derive(Debug, Clone, Default, PartialEq)]
pub enum Tables {
    /// The status database's newest, where it has them (a fresh database has none).
    #[default]
    Stored,
    /// Measured at the start of the session with the camera (from the datum), stored in
    /// the database, then used.
    Measure(controller::control::tables::TablePlan),
    /// None: nominal counts, whatever the database holds.
    Ignore,
}

impl Default for ObserveOptions {
    fn default() -> Self {
        ObserveOptions {
            planner: Planner::Scrooge,
            seed: 1,
            metrology_sigma_mm: 0.012,
            on_target_mm: 0.05,
            db: None,
            gateways: Gateways::Simulated,
            metrology: None,
            adopt_counts: false,
            faults: Vec::new(),
            progress: Arc::new(crate::progress::Silent),
            record: None,
            health_keep: controller::db::HEALTH_KEEP,
            capture: Default::default(),
            capture_epoch_ns: 0,
            web: None,
            errors: gateway_sim::ErrorModel::none(),
            corrections: 0,
            correction_limits: Default::default(),
            lost_steps_mm: None,
            exposures: 1,
            tables: Tables::Stored,
        }
    }
}

/// Driver-clock time of each phase (s): virtual in virtual time.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Phases {
    /// Start: ping, serial numbers, recall.
    pub initialise: f64,
    /// Datum search (and any move to the datum before it).
    pub datum: f64,
    /// Waveform upload.
    pub upload: f64,
    /// The move to the targets.
    pub execute: f64,
    /// Reverse and the move back.
    pub reverse: f64,
    /// All of them.
    pub total: f64,
}

/// The result of an observation.
#[derive(Debug, Clone, Serialize)]
pub struct Observation {
    /// Layout source.
    pub layout: String,
    /// FPUs in the grid.
    pub fpus: usize,
    /// Planner used.
    pub planner: Planner,
    /// Seed.
    pub seed: u64,
    /// What the controller found at start (every FPU by layout and driver id).
    pub start: crate::report::ids::StartIds,
    /// Targets in the set.
    pub targets: usize,
    /// Targets dropped by the conflict check.
    pub conflict_rejected: usize,
    /// Targets out of reach.
    pub unreachable: usize,
    /// FPUs planned for.
    pub planned: usize,
    /// FPUs the plan puts on target.
    pub reached: usize,
    /// XSWITCH pairs with both fibres on target, of all pairs (if any).
    pub pairs: Option<(usize, usize)>,
    /// Segments of the move.
    pub segments: usize,
    /// Planning wall time (s).
    pub planning_s: f64,
    /// Verification wall time (s).
    pub verification_s: f64,
    /// Driver-clock time of each phase.
    pub virtual_s: Phases,
    /// Wall time of the whole observation (s).
    pub wall_s: f64,
    /// Metrology after the move (with a camera: the in-process simulator's, or `--metrology`).
    pub metrology: Option<Metrology>,
    /// Each correction round and the metrology after it.
    pub corrected: Vec<Correction>,
    /// The calibration tables the session used.
    pub tables: TablesUsed,
    /// Contacts the simulated world saw (in-process simulator only; must be 0).
    pub contacts: Option<usize>,
    /// FPUs back at step counts 0 / 0 after the reverse move.
    pub back_at_datum: usize,
    /// Driver time-outs.
    pub timeouts: u32,
    /// The controller's journal.
    pub journal: Vec<String>,
    /// The run's recording, if asked for.
    #[serde(skip)]
    pub recording: Option<crate::record::RunRecording>,
}

/// Why an observation stopped.
#[derive(Debug, Clone)]
pub struct ObserveError {
    /// What went wrong, with the phase and the FPUs.
    pub message: String,
    /// The grid driver's error when the controller failed on one, so that callers (the
    /// Python package) can tell its MOONS result code and FPUs.
    pub driver: Option<controller::driver::DriverError>,
}

impl ObserveError {
    /// An error that is not the driver's.
    pub fn new(message: impl Into<String>) -> ObserveError {
        ObserveError {
            message: message.into(),
            driver: None,
        }
    }
}

impl std::fmt::Display for ObserveError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for ObserveError {}

/// A controller error in phase `phase`; a driver error's FPUs (driver ids) followed by
/// their layout ids.
pub(crate) fn fail<'a>(
    phase: &'a str,
    layout: &'a focal_plane::layout::Layout,
) -> impl Fn(controller::control::ControlError) -> ObserveError + 'a {
    move |e| {
        let (ids, driver) = match &e {
            controller::control::ControlError::Driver(d) => (
                controller::control::layout_ids(layout, &d.fpus()),
                Some(d.clone()),
            ),
            _ => (String::new(), None),
        };
        let hint = crate::session::way_out::hint(&e).map_or(String::new(), |h| format!(" — {h}"));
        ObserveError {
            message: format!("{phase}: {e}{ids}{hint}"),
            driver,
        }
    }
}

/// Refuses a target set no FPU can take, before anything is connected or moved: the
/// observation would otherwise datum the whole grid and then fail on empty waveforms.
pub fn nothing_to_move(inst: &Instrument, set: &TargetSet) -> Result<(), ObserveError> {
    let problem = inst.problem(set);
    if problem.assigned() > 0 {
        return Ok(());
    }
    let count = |w: Why| problem.rejected.iter().filter(|r| **r == Some(w)).count();
    Err(ObserveError::new(format!(
        "nothing to observe: none of the {} targets can be reached ({} out of reach, {} in conflict); no FPU was moved",
        set.targets.len(),
        count(Why::OutOfReach),
        count(Why::TargetConflict)
    )))
}

/// A current-thread runtime whose clock is paused: time jumps whenever every task waits,
/// so the in-process simulator runs in virtual time.
pub fn virtual_runtime() -> std::io::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .start_paused(true)
        .build()
}

/// A current-thread runtime on the wall clock.
pub fn real_time_runtime() -> std::io::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
}

/// The positioning margin (µm per zone) the planners keep when the simulator runs the
/// MOONS error model without calibration: blind moves land up to ~0.2 mm off (the largest
/// on the real fields: 0.19 mm), and two neighbours off towards each other must still keep
/// the layout's SAFETY. At 60 µm the real layout's field 9 met a contact; 100 µm costs two
/// targets more in conflict there.
pub const MOONS_MARGIN_UM: f64 = 100.0;

pub(crate) fn secs(ms: u64) -> f64 {
    ms as f64 / 1000.0
}

/// Runs a full observation of `set` (inside a tokio runtime: [`virtual_runtime`] for
/// virtual time): a session opened, one observation, the session closed.
pub async fn observe(
    inst: Arc<Instrument>,
    to: Arrival<'_>,
    options: &ObserveOptions,
) -> Result<(Observation, Problem, Plan), ObserveError> {
    let wall = Instant::now();
    let n = inst.layout.units.len();
    if let Arrival::Targets(set) = to {
        nothing_to_move(&inst, set)?;
    }
    let mut session = Session::open(&inst, options).await?;
    let cycle = session.observe(to, options, options.seed).await?;
    let mut phases = cycle.phases;
    phases.initialise = session.started_s;
    phases.total = secs(session.c.driver.now_ms());
    let timeouts = session.c.driver.core.fpus.iter().map(|m| m.timeouts).sum();
    let start = crate::report::ids::StartIds::of(&inst.layout, &session.start);
    let contacts = session.contacts();
    let tables = session.tables.clone();
    let mut journal = cycle.journal;
    let (rest, recording) = session.close(options).await?;
    journal.extend(rest);
    let (problem, plan) = (cycle.problem, cycle.plan);
    let count = |w: Why| problem.rejected.iter().filter(|r| **r == Some(w)).count();
    let obs = Observation {
        layout: inst.layout.source.clone(),
        fpus: n,
        planner: options.planner,
        seed: options.seed,
        start,
        targets: match to {
            Arrival::Targets(set) => set.targets.len(),
            Arrival::Planned(_) => problem.wanted.iter().flatten().count(),
        },
        conflict_rejected: count(Why::TargetConflict),
        unreachable: count(Why::OutOfReach),
        planned: problem.assigned(),
        reached: plan.reached(),
        pairs: match to {
            Arrival::Targets(set) => plan.pairs(&inst.layout, set),
            Arrival::Planned(_) => None,
        },
        segments: plan.mv.segments(),
        planning_s: plan.planning.as_secs_f64(),
        verification_s: plan.verification.as_secs_f64(),
        virtual_s: phases,
        wall_s: wall.elapsed().as_secs_f64(),
        metrology: cycle.metrology,
        corrected: cycle.corrected,
        tables,
        contacts,
        back_at_datum: cycle.back_at_datum,
        timeouts,
        journal,
        recording,
    };
    Ok((obs, problem, plan))
}
