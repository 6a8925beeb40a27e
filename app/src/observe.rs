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
use std::sync::{Arc, Mutex};
use std::time::Instant;

use controller::control::{Controller, StartReport};
use controller::db::StatusDb;
use controller::driver::DriverConfig;
use controller::metrology::{Camera, TcpCamera};
use focal_plane::Point;
use focal_plane::layout::Layout;
use focal_plane::metrology::Sighting;
use focal_plane::targets::TargetSet;
use gateway_sim::{Fault, Grid, GridConfig, Trigger};
use planner::check::pathfile::Outcome;
use planner::problem::Why;
use planner::{Goal, Plan, Problem};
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
    /// Root mean square of the fibre-to-target distances the camera saw (µm).
    pub rms_um: f64,
    /// The same distances measured against the true fibre positions (in-process
    /// simulator only: it knows the truth).
    pub truth: Option<Accuracy>,
}

/// How far the true fibres are from their targets (µm).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Accuracy {
    /// Root mean square.
    pub rms_um: f64,
    /// 95th percentile.
    pub p95_um: f64,
    /// Largest.
    pub max_um: f64,
}

impl Accuracy {
    /// Of distances in µm (`None` if there are none).
    pub fn of(mut d: Vec<f64>) -> Option<Accuracy> {
        if d.is_empty() {
            return None;
        }
        d.sort_by(f64::total_cmp);
        let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
        let p95 = d[((d.len() as f64 * 0.95).ceil() as usize).clamp(1, d.len()) - 1];
        Some(Accuracy {
            rms_um: rms,
            p95_um: p95,
            max_um: d[d.len() - 1],
        })
    }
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

/// The in-process simulator, served on pipes.
struct Simulated {
    grid: Arc<Mutex<Grid>>,
    _stop: tokio::sync::oneshot::Sender<()>,
}

/// The metrology camera of a session: the in-process simulator's (noise `sigma_mm`), or
/// one on the network.
enum Eye {
    Simulated {
        grid: Arc<Mutex<Grid>>,
        sigma_mm: f64,
    },
    Tcp(TcpCamera),
}

impl Camera for Eye {
    async fn measure(
        &mut self,
    ) -> Result<Vec<Option<Sighting>>, controller::metrology::CameraError> {
        match self {
            Eye::Simulated { grid, sigma_mm } => {
                let mut grid = grid.lock().expect("grid lock");
                // The error model's camera when it has one, else plain noise of sigma.
                let seen = if grid.config.errors.camera.is_on() {
                    grid.exposure()
                } else {
                    grid.metrology_targets(*sigma_mm)
                };
                Ok(seen
                    .into_iter()
                    .map(|[fibre, target]| {
                        Some(Sighting {
                            fibre,
                            target: Some(target),
                        })
                    })
                    .collect())
            }
            Eye::Tcp(camera) => camera.measure().await,
        }
    }
}

/// An open observing session: the grid (the in-process simulator or external gateways),
/// its metrology camera if there is one, and the controller on its status database,
/// started and with every working FPU known. One session serves one observation (`fps
/// observe`) or a night of them on one grid and one database (`fps soak`): opening,
/// observing and closing are apart so that both run the very same phases.
pub struct Session {
    /// The controller.
    pub c: Controller,
    /// What start found.
    pub start: StartReport,
    /// The status database's directory.
    pub db_dir: PathBuf,
    /// Driver-clock time the start and the first metrology took (s).
    pub started_s: f64,
    sim: Option<Simulated>,
    eye: Option<Eye>,
    tap: crate::session::tap::Tap,
    // Dropped last: the database lives in it when no directory was given.
    _temporary: Option<tempfile::TempDir>,
}

/// What one observation of a session did.
#[derive(Debug, Clone)]
pub struct Cycle {
    /// Driver-clock time of its phases (`initialise` and `total` are the session's).
    pub phases: Phases,
    /// What the camera saw after the move (with a camera).
    pub metrology: Option<Metrology>,
    /// What it saw after each correction move, in order.
    pub corrected: Vec<Correction>,
    /// FPUs at step counts 0 / 0 after the reverse move.
    pub back_at_datum: usize,
    /// The controller's journal lines since the previous observation (taken out of the
    /// controller, so that a long session does not keep every line of the night).
    pub journal: Vec<String>,
    /// The planning problem.
    pub problem: Problem,
    /// The verified plan.
    pub plan: Plan,
}

/// One round of corrections, as it went.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Correction {
    /// FPUs corrected.
    pub corrected: usize,
    /// FPUs whose correction was refused as too large (layout ids, distance in µm).
    pub too_large: Vec<(u32, f64)>,
    /// Driver-clock time of the correction's upload and move (s).
    pub move_s: f64,
    /// What the camera saw after it.
    pub metrology: Metrology,
}

impl Session {
    /// Connects to the grid, opens the status database, starts the controller (recall)
    /// and measures what it does not know: with the in-process simulator's camera, or
    /// with the camera at `--metrology` on external gateways (every FPU measured first,
    /// as `fps recover` does), or adopted counts (`adopt_counts`); without any of them
    /// FPUs the database does not know stop the session.
    pub async fn open(
        inst: &Arc<Instrument>,
        options: &ObserveOptions,
    ) -> Result<Session, ObserveError> {
        let n = inst.layout.units.len();
        let config = DriverConfig::new(n);
        let mut tap = crate::session::tap::Tap::default();
        let (driver, sim) = match &options.gateways {
            Gateways::Simulated => {
                let mut grid = Grid::new(
                    inst.layout.clone(),
                    GridConfig {
                        seed: options.seed,
                        errors: options.errors.clone(),
                        ..GridConfig::default()
                    },
                )
                .map_err(|e| ObserveError::new(e.to_string()))?;
                // (Recording starts before the faults are scheduled: they are inputs.)
                if options.record.is_some() {
                    grid.frame_log = Some(Vec::new());
                }
                for (t, f) in &options.faults {
                    grid.schedule_fault(*t, f.clone());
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
                let (driver, stop) = crate::session::link::connect_paced(&grid, pace)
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
                let (driver, t) =
                    crate::session::tap::connect_tcp(addresses, config, &options.capture)
                        .await
                        .map_err(ObserveError::new)?;
                tap = t;
                (driver, None)
            }
        };
        let eye = match (&options.gateways, options.metrology, &sim) {
            (_, _, Some(s)) => Some(Eye::Simulated {
                grid: s.grid.clone(),
                sigma_mm: options.metrology_sigma_mm,
            }),
            (Gateways::Tcp(_), Some(address), _) => Some(Eye::Tcp(
                crate::session::ops::camera(address)
                    .await
                    .map_err(ObserveError::new)?,
            )),
            _ => None,
        };
        let mut temporary = None;
        let db_dir = match &options.db {
            Some(d) => d.clone(),
            None => {
                let t =
                    tempfile::tempdir().map_err(|e| ObserveError::new(format!("database: {e}")))?;
                let p = t.path().to_path_buf();
                temporary = Some(t);
                p
            }
        };
        let mut db = StatusDb::open(&db_dir).map_err(|e| ObserveError::new(e.to_string()))?;
        db.keep_health(options.health_keep);
        options.progress.follow(driver.progress());
        let (mut c, start) = Controller::start(driver, db, inst.clone())
            .await
            .map_err(fail("start", &inst.layout))?;
        if let Some(w) = &options.web {
            c.set_watch(w.controller_watch());
        }
        if let Some(mm) = options.lost_steps_mm {
            c.lost_steps_mm = mm;
        }
        if !start.silent.is_empty() {
            return Err(ObserveError::new(format!(
                "start: {} FPUs do not answer (first FPU {})",
                start.silent.len(),
                crate::report::ids::layout_id(&inst.layout, start.silent[0])
            )));
        }
        if !start.new.is_empty() && options.adopt_counts && sim.is_none() {
            c.adopt_counts(&start.new)
                .map_err(fail("start", &inst.layout))?;
        }
        let external_camera = matches!(eye, Some(Eye::Tcp(_)));
        let mut session = Session {
            c,
            start,
            db_dir,
            started_s: 0.0,
            sim,
            eye,
            tap,
            _temporary: temporary,
        };
        match &mut session.eye {
            // On external gateways every FPU is measured first, as `fps recover` does.
            Some(eye) if external_camera => {
                crate::session::ops::measured(&mut session.c, eye)
                    .await
                    .map_err(ObserveError::new)?;
            }
            // (A silent FPU with no known place holds its neighbours until measured.)
            _ if session.c.status().movers.known && session.c.unplaced().is_empty() => {}
            Some(eye) => {
                session
                    .c
                    .measure_with(eye)
                    .await
                    .map_err(fail("metrology", &inst.layout))?;
            }
            // (Without a camera the held neighbours stay held: the start's journal says so.)
            None if session.c.status().movers.known => {}
            None => {
                return Err(ObserveError::new(format!(
                    "start: {} FPUs new to the database and {} whose counts contradict it, and no metrology camera (--metrology HOST:PORT) on external gateways: {}",
                    session.start.new.len(),
                    session.start.mismatched.len(),
                    crate::session::way_out::MEASURE
                )));
            }
        }
        session.started_s = secs(session.c.driver.now_ms());
        Ok(session)
    }

    /// Contacts the simulated world saw so far (in-process simulator only).
    pub fn contacts(&self) -> Option<usize> {
        self.sim
            .as_ref()
            .map(|s| s.grid.lock().expect("grid lock").world.contacts.len())
    }

    /// One observation of `set`: initialise (near the datum where needed, then the
    /// datum), plan (planner seed `seed`) within the database's per-FPU limits, the
    /// verified move, the metrology check (with a camera), and the way home: the move
    /// reversed. The next observation's initialisation finds the datum again.
    pub async fn observe(
        &mut self,
        set: &TargetSet,
        options: &ObserveOptions,
        seed: u64,
    ) -> Result<Cycle, ObserveError> {
        let inst = self.c.instrument.clone();
        let layout = &inst.layout;
        let n = layout.units.len();
        let mut phases = Phases::default();
        let t = self.c.driver.now_ms();
        self.c
            .initialise()
            .await
            .map_err(fail("initialise", layout))?;
        phases.datum = secs(self.c.driver.now_ms() - t);

        // The controller's instrument: within the per-FPU limits of its status database.
        let c = &mut self.c;
        let problem = c.instrument.problem_at(set, &c.positions(), &c.fixed());
        if let Some(w) = &options.web {
            w.set_goals(&problem.goals);
        }
        let spinner = options.progress.spinner("planning and verification");
        let plan = c
            .instrument
            .plan(&problem, options.planner, seed)
            .map_err(|e| ObserveError::new(format!("planning: {e}")))?;
        spinner.finish();
        let moved = c
            .move_to(&plan.mv, "observation")
            .await
            .map_err(fail("observation move", layout))?;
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
                layout.units[f].id,
                crate::report::words::steps(c.positions()[f]),
                crate::report::words::steps(planned[f])
            )));
        }
        let mut metrology = None;
        let mut corrected = Vec::new();
        let mut executed = vec![plan.mv.clone()];
        if self.eye.is_some() {
            let seen = self.metrology_check(layout).await?;
            metrology = Some(self.on_target(&seen, &problem, &plan, options.on_target_mm));
            let mut targets: Vec<Option<Point>> = vec![None; n];
            for (f, point) in reached_targets(&problem, &plan) {
                targets[f] = Some(point);
            }
            let mut seen = seen;
            for _ in 0..options.corrections {
                let round = self
                    .c
                    .correct(&targets, &seen, options.correction_limits)
                    .await
                    .map_err(fail("correction", layout))?;
                seen = self.metrology_check(layout).await?;
                let mut r = Correction {
                    corrected: round.corrected().len(),
                    too_large: round
                        .too_large()
                        .iter()
                        .map(|&(f, d)| (layout.units[f].id, d * 1000.0))
                        .collect(),
                    move_s: 0.0,
                    metrology: self.on_target(&seen, &problem, &plan, options.on_target_mm),
                };
                if let Some((mv, ran)) = round.motion {
                    r.move_s = secs(ran.upload_ms + ran.motion_ms);
                    executed.push(mv);
                }
                corrected.push(r);
            }
        }
        let c = &mut self.c;
        let t = c.driver.now_ms();
        c.return_over(&executed)
            .await
            .map_err(fail("reverse", layout))?;
        phases.reverse = secs(c.driver.now_ms() - t);
        let back_at_datum = c.positions().iter().filter(|p| **p == [0, 0]).count();
        Ok(Cycle {
            phases,
            metrology,
            corrected,
            back_at_datum,
            journal: std::mem::take(&mut c.journal),
            problem,
            plan,
        })
    }

    /// A metrology exposure after a move: lost steps stop the observation; what the
    /// camera saw of every FPU is returned.
    async fn metrology_check(
        &mut self,
        layout: &Layout,
    ) -> Result<Vec<Option<Sighting>>, ObserveError> {
        let Some(eye) = &mut self.eye else {
            return Ok(Vec::new());
        };
        let (check, seen) = self
            .c
            .measure_exposed(eye)
            .await
            .map_err(fail("metrology check", layout))?;
        if let Some(&(f, off)) = check.corrected.first() {
            return Err(ObserveError::new(format!(
                "metrology: {} FPUs are not where their counts say (first FPU {}, off by {} alpha and {} beta steps)",
                check.corrected.len(),
                crate::report::ids::layout_id(layout, f),
                off[0],
                off[1]
            )));
        }
        Ok(seen)
    }

    /// How far the fibres the plan put on target are from their targets: as the camera
    /// saw them, and truly (the in-process simulator knows).
    fn on_target(
        &self,
        seen: &[Option<Sighting>],
        problem: &Problem,
        plan: &Plan,
        on_target_mm: f64,
    ) -> Metrology {
        let mut m = on_target(seen, problem, plan, on_target_mm);
        if let Some(sim) = &self.sim {
            let truth = sim.grid.lock().expect("grid lock").true_fibre_positions();
            m.truth = Accuracy::of(
                reached_targets(problem, plan)
                    .map(|(f, point)| truth[f].distance(point) * 1000.0)
                    .collect(),
            );
        }
        m
    }

    /// Shuts the controller down (positions stored) and writes the capture files out.
    /// The journal lines since the last observation are returned.
    pub async fn close(
        mut self,
        options: &ObserveOptions,
    ) -> Result<(Vec<String>, Option<crate::record::RunRecording>), ObserveError> {
        let layout = self.c.instrument.layout.clone();
        // (The shutdown's own line is logged; the journal is taken before it.)
        let journal = std::mem::take(&mut self.c.journal);
        self.c.shutdown().await.map_err(fail("shutdown", &layout))?;
        if let Some(s) = &self.sim {
            let sink = s.grid.lock().expect("grid lock").capture.take();
            if let Some(mut sink) = sink {
                sink.finish().map_err(|e| {
                    ObserveError::new(format!("capture {}: {e}", options.capture.describe()))
                })?;
            }
        }
        self.tap.finish().map_err(ObserveError::new)?;
        let recording = match (&options.record, &self.sim) {
            (Some(source), Some(s)) => Some(crate::record::RunRecording::capture(
                &s.grid.lock().expect("grid lock"),
                source.clone(),
            )),
            _ => None,
        };
        Ok((journal, recording))
    }
}

fn secs(ms: u64) -> f64 {
    ms as f64 / 1000.0
}

/// The FPUs the plan put on target, with their targets.
fn reached_targets<'a>(
    problem: &'a Problem,
    plan: &'a Plan,
) -> impl Iterator<Item = (usize, Point)> + 'a {
    problem
        .goals
        .iter()
        .enumerate()
        .filter_map(|(i, g)| match (g, plan.results[i].outcome) {
            (Goal::Target { point, .. }, Outcome::Reached) => Some((i, *point)),
            _ => None,
        })
}

/// How far each fibre the plan put on target was seen from its target.
fn on_target(
    seen: &[Option<Sighting>],
    problem: &Problem,
    plan: &Plan,
    on_target_mm: f64,
) -> Metrology {
    let mut m = Metrology::default();
    let mut sum = 0.0;
    let mut squares = 0.0;
    for (i, point) in reached_targets(problem, plan) {
        m.measured += 1;
        // A fibre the camera did not see is not on target.
        let Some(at) = seen.get(i).copied().flatten() else {
            continue;
        };
        let d = at.fibre.distance(point) * 1000.0;
        sum += d;
        squares += d * d;
        m.max_um = m.max_um.max(d);
        m.on_target += usize::from(d <= on_target_mm * 1000.0);
    }
    (m.mean_um, m.rms_um) = if m.measured > 0 {
        let k = m.measured as f64;
        (sum / k, (squares / k).sqrt())
    } else {
        (0.0, 0.0)
    };
    m
}

/// Runs a full observation of `set` (inside a tokio runtime: [`virtual_runtime`] for
/// virtual time): a session opened, one observation, the session closed.
pub async fn observe(
    inst: Arc<Instrument>,
    set: &TargetSet,
    options: &ObserveOptions,
) -> Result<(Observation, Problem, Plan), ObserveError> {
    let wall = Instant::now();
    let n = inst.layout.units.len();
    nothing_to_move(&inst, set)?;
    let mut session = Session::open(&inst, options).await?;
    let cycle = session.observe(set, options, options.seed).await?;
    let mut phases = cycle.phases;
    phases.initialise = session.started_s;
    phases.total = secs(session.c.driver.now_ms());
    let timeouts = session.c.driver.core.fpus.iter().map(|m| m.timeouts).sum();
    let start = crate::report::ids::StartIds::of(&inst.layout, &session.start);
    let contacts = session.contacts();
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
        metrology: cycle.metrology,
        corrected: cycle.corrected,
        contacts,
        back_at_datum: cycle.back_at_datum,
        timeouts,
        journal,
        recording,
    };
    Ok((obs, problem, plan))
}
