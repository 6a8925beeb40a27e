//! A full observation through the FPS controller: start (recall from the status
//! database), metrology or adopted counts for FPUs it does not know, initialise (datum,
//! moving near the datum first where needed), conflict check, plan, verify, upload, SYNC
//! execute, metrology check, reverse, shutdown.
//!
//! The grid is the in-process simulator behind in-memory pipes — in virtual time when the
//! tokio clock is paused ([`virtual_runtime`]), in real time otherwise — or external
//! gateways over TCP (real hardware, or `fps sim`), where no metrology camera is at hand.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use controller::control::Controller;
use controller::db::StatusDb;
use controller::driver::DriverConfig;
use controller::plan::pathfile::Outcome;
use controller::plan::problem::Why;
use controller::plan::{Goal, Plan, Problem};
use focal_plane::Point;
use focal_plane::targets::TargetSet;
use gateway_sim::{Fault, Grid, GridConfig, Trigger};
use serde::Serialize;

use crate::setup::{Instrument, Planner};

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
    /// Take the counts of FPUs the database does not know as true (no metrology).
    pub adopt_counts: bool,
    /// Faults to schedule in the in-process simulator.
    pub faults: Vec<(Trigger, Fault)>,
    /// Draw progress bars on standard error.
    pub progress: bool,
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
    pub web: Option<Arc<crate::web::Web>>,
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
            adopt_counts: false,
            faults: Vec::new(),
            progress: false,
            record: None,
            health_keep: controller::db::HEALTH_KEEP,
            capture: Default::default(),
            capture_epoch_ns: 0,
            web: None,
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

/// What the metrology camera saw after the move.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Metrology {
    /// FPUs the plan put on target.
    pub measured: usize,
    /// Of those, within the on-target tolerance.
    pub on_target: usize,
    /// Mean fibre-to-target distance (µm).
    pub mean_um: f64,
    /// Largest fibre-to-target distance (µm).
    pub max_um: f64,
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
    pub start: crate::ids::StartIds,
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
    /// Metrology after the move (in-process simulator only).
    pub metrology: Option<Metrology>,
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
fn fail<'a>(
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
        let hint = crate::way_out::hint(&e).map_or(String::new(), |h| format!(" — {h}"));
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

/// The in-process simulator, served on pipes.
struct Simulated {
    grid: Arc<Mutex<Grid>>,
    _stop: tokio::sync::oneshot::Sender<()>,
}

/// Runs a full observation of `set` (inside a tokio runtime: [`virtual_runtime`] for
/// virtual time).
pub async fn observe(
    inst: Arc<Instrument>,
    set: &TargetSet,
    options: &ObserveOptions,
) -> Result<(Observation, Problem, Plan), ObserveError> {
    let wall = Instant::now();
    let n = inst.layout.units.len();
    nothing_to_move(&inst, set)?;
    let config = DriverConfig::new(n);
    let mut tap = crate::tap::Tap::default();
    let (driver, sim) = match &options.gateways {
        Gateways::Simulated => {
            let mut grid = Grid::new(
                inst.layout.clone(),
                GridConfig {
                    seed: options.seed,
                    ..GridConfig::default()
                },
            )
            .map_err(|e| ObserveError::new(e.to_string()))?;
            for (t, f) in &options.faults {
                grid.schedule_fault(*t, f.clone());
            }
            if options.record.is_some() {
                grid.frame_log = Some(Vec::new());
            }
            grid.capture = options
                .capture
                .open(grid.buses.len(), options.capture_epoch_ns)
                .map_err(ObserveError::new)?;
            let grid = Arc::new(Mutex::new(grid));
            if let Some(w) = &options.web {
                w.attach(&grid, &format!("observation: {}", inst.layout.source));
            }
            let pace = options.web.as_ref().and_then(|w| w.pace());
            let (driver, stop) = crate::link::connect_paced(&grid, pace)
                .await
                .map_err(|e| ObserveError::new(e.to_string()))?;
            (driver, Some(Simulated { grid, _stop: stop }))
        }
        Gateways::Tcp(_) if options.web.is_some() => {
            return Err(ObserveError::new(
                "--web shows the in-process simulator; on external gateways run the view on the simulator's side (`fps sim --web ADDR`)",
            ));
        }
        Gateways::Tcp(addresses) => {
            let (driver, t) = crate::tap::connect_tcp(addresses, config, &options.capture)
                .await
                .map_err(ObserveError::new)?;
            tap = t;
            (driver, None)
        }
    };
    let metrology = |sim: &Option<Simulated>| -> Option<Vec<[Point; 2]>> {
        sim.as_ref().map(|s| {
            s.grid
                .lock()
                .expect("grid lock")
                .metrology_targets(options.metrology_sigma_mm)
        })
    };
    let _temporary;
    let dir = match &options.db {
        Some(d) => d.clone(),
        None => {
            let t = tempfile::tempdir().map_err(|e| ObserveError::new(format!("database: {e}")))?;
            let p = t.path().to_path_buf();
            _temporary = t;
            p
        }
    };
    let mut db = StatusDb::open(&dir).map_err(|e| ObserveError::new(e.to_string()))?;
    db.keep_health(options.health_keep);
    if options.progress {
        crate::progress::show(driver.progress());
    }
    let mut phases = Phases::default();
    let secs = |ms: u64| ms as f64 / 1000.0;

    let (mut c, start) = Controller::start(driver, db, inst.clone())
        .await
        .map_err(fail("start", &inst.layout))?;
    if let Some(w) = &options.web {
        c.set_watch(w.controller_watch());
    }
    if !start.silent.is_empty() {
        return Err(ObserveError::new(format!(
            "start: {} FPUs do not answer (first FPU {})",
            start.silent.len(),
            crate::ids::layout_id(&inst.layout, start.silent[0])
        )));
    }
    if !start.new.is_empty() && options.adopt_counts && sim.is_none() {
        c.adopt_counts(&start.new)
            .map_err(fail("start", &inst.layout))?;
    }
    if !c.status().known {
        let seen = metrology(&sim).ok_or_else(|| {
            ObserveError::new(format!(
                "start: {} FPUs new to the database and {} whose counts contradict it, and no metrology camera on external gateways: {}",
                start.new.len(),
                start.mismatched.len(),
                crate::way_out::MEASURE
            ))
        })?;
        c.measure(&seen)
            .await
            .map_err(fail("metrology", &inst.layout))?;
    }
    phases.initialise = secs(c.driver.now_ms());
    let t = c.driver.now_ms();
    c.initialise()
        .await
        .map_err(fail("initialise", &inst.layout))?;
    phases.datum = secs(c.driver.now_ms() - t);

    // The controller's instrument: within the per-FPU limits of its status database.
    let problem = c.instrument.problem_at(set, &c.positions(), &c.fixed());
    if let Some(w) = &options.web {
        w.set_goals(&problem.goals);
    }
    let spinner = if options.progress {
        crate::progress::spinner("planning and verification")
    } else {
        indicatif::ProgressBar::hidden()
    };
    let plan = c
        .instrument
        .plan(&problem, options.planner, options.seed)
        .map_err(|e| ObserveError::new(format!("planning: {e}")))?;
    spinner.finish_and_clear();
    let moved = c
        .move_to(&plan.mv, "observation")
        .await
        .map_err(fail("observation move", &inst.layout))?;
    phases.upload = secs(moved.upload_ms);
    phases.execute = secs(moved.motion_ms);
    let net = plan.mv.net();
    let planned: Vec<[i32; 2]> = problem
        .start
        .iter()
        .zip(&net)
        .map(|(s, d)| [s[0] + d[0], s[1] + d[1]])
        .collect();
    if let Some(f) = (0..n).find(|&f| c.positions()[f] != planned[f]) {
        return Err(ObserveError::new(format!(
            "FPU {} is at {}; the plan ends at {}",
            inst.layout.units[f].id,
            crate::words::steps(c.positions()[f]),
            crate::words::steps(planned[f])
        )));
    }
    let seen = metrology(&sim);
    let m = seen.as_ref().map(|seen| {
        let mut m = Metrology::default();
        let mut sum = 0.0;
        for (i, at) in seen.iter().enumerate() {
            if let (Goal::Target { point, .. }, Outcome::Reached) =
                (problem.goals[i], plan.results[i].outcome)
            {
                let d = at[0].distance(point) * 1000.0;
                m.measured += 1;
                sum += d;
                m.max_um = m.max_um.max(d);
                m.on_target += usize::from(d <= options.on_target_mm * 1000.0);
            }
        }
        m.mean_um = if m.measured > 0 {
            sum / m.measured as f64
        } else {
            0.0
        };
        m
    });
    if let Some(seen) = &seen {
        let check = c
            .measure(seen)
            .await
            .map_err(fail("metrology check", &inst.layout))?;
        if !check.corrected.is_empty() {
            return Err(ObserveError::new(format!(
                "metrology: {} FPUs are not where their counts say (first FPU {}, off by {} alpha and {} beta steps)",
                check.corrected.len(),
                crate::ids::layout_id(&inst.layout, check.corrected[0].0),
                check.corrected[0].1[0],
                check.corrected[0].1[1]
            )));
        }
    }
    let back = c.reverse().await.map_err(fail("reverse", &inst.layout))?;
    phases.reverse = secs(back.upload_ms + back.motion_ms);
    phases.total = secs(c.driver.now_ms());
    let back_at_datum = c.positions().iter().filter(|p| **p == [0, 0]).count();
    let timeouts = c.driver.core.fpus.iter().map(|m| m.timeouts).sum();
    let journal = c.journal.clone();
    c.shutdown().await.map_err(fail("shutdown", &inst.layout))?;

    if let Some(s) = &sim {
        let sink = s.grid.lock().expect("grid lock").capture.take();
        if let Some(mut sink) = sink {
            sink.finish().map_err(|e| {
                ObserveError::new(format!("capture {}: {e}", options.capture.describe()))
            })?;
        }
    }
    tap.finish().map_err(ObserveError::new)?;

    let count = |w: Why| problem.rejected.iter().filter(|r| **r == Some(w)).count();
    let obs = Observation {
        layout: inst.layout.source.clone(),
        fpus: n,
        planner: options.planner,
        seed: options.seed,
        start: crate::ids::StartIds::of(&inst.layout, &start),
        targets: set.targets.len(),
        conflict_rejected: count(Why::TargetConflict),
        unreachable: count(Why::OutOfReach),
        planned: problem.assigned(),
        reached: plan.reached(),
        pairs: plan.pairs(&inst.layout, set),
        segments: plan.mv.segments(),
        planning_s: plan.planning.as_secs_f64(),
        verification_s: plan.verification.as_secs_f64(),
        virtual_s: phases,
        wall_s: wall.elapsed().as_secs_f64(),
        metrology: m,
        contacts: sim
            .as_ref()
            .map(|s| s.grid.lock().expect("grid lock").world.contacts.len()),
        back_at_datum,
        timeouts,
        journal,
        recording: match (&options.record, &sim) {
            (Some(source), Some(s)) => Some(crate::record::RunRecording::capture(
                &s.grid.lock().expect("grid lock"),
                source.clone(),
            )),
            _ => None,
        },
    };
    Ok((obs, problem, plan))
}
