//! Running a scenario ([`crate::scenario`] has the format): the controller against the
//! in-process simulator in virtual time, every operation timed for the invariants, the
//! controller restarted on the same database after a crash or a lost connection.

use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use controller::control::{AdmittedMotion, ControlError, Controller, MoveReport, StartReport};
use controller::db::{StatusDb, TOLERANCE_DEG};
use controller::driver::{DriverError, GridDriver};
use focal_plane::kinematics;
use fpu_firmware::Ticks;
use gateway_sim::capture::CaptureArgs;
use gateway_sim::{Grid, GridConfig, Trigger};
use planner::planners::recovery::Strategy;

use crate::record::{RunRecording, Source};
use crate::scenario::invariants::{self, Span, Violation};
use crate::scenario::{
    Outcome, Scenario, Step, after_move, class, faults, finally, judge, layout_of,
};
use crate::setup::{Instrument, Planner};

/// Runs a scenario (inside a paused tokio runtime: [`crate::observe::virtual_runtime`]);
/// `base` is the directory layouts are relative to. With `record`, the simulator logs
/// every frame for [`crate::replay`].
pub async fn run(
    s: &Scenario,
    text: &str,
    base: &Path,
    record: bool,
) -> Result<(Outcome, Option<RunRecording>), String> {
    run_with(s, text, base, record, &CaptureArgs::default(), None).await
}

/// [`run`], with every CAN frame of the run written to the capture files `capture` names
/// (timestamps: virtual time from the Unix epoch).
pub async fn run_with(
    s: &Scenario,
    text: &str,
    base: &Path,
    record: bool,
    capture: &CaptureArgs,
    web: Option<&dyn crate::view::View>,
) -> Result<(Outcome, Option<RunRecording>), String> {
    let layout = layout_of(s, base)?;
    let inst = Arc::new(Instrument::of(layout.clone())?);
    let config = GridConfig {
        seed: s.grid.seed,
        ..GridConfig::default()
    };
    let mut grid = Grid::new(layout, config).map_err(|e| e.to_string())?;
    if record {
        grid.frame_log = Some(Vec::new());
    }
    grid.motion_log = Some(Vec::new());
    grid.corrupted_to = Some(Vec::new());
    grid.capture = capture.open(grid.buses.len(), 0)?;
    let mut rig = Rig {
        grid: Arc::new(Mutex::new(grid)),
        stops: Vec::new(),
        web,
    };
    if let Some(w) = web {
        w.attach(&rig.grid, &format!("scenario: {}", s.name));
    }
    let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
    let halt = !s.motion.run_on_contact;
    let (c, first) = start(&mut rig, dir.path(), &inst, halt).await?;
    let mut run = Run {
        s,
        rig,
        inst,
        dir,
        c: Some(c),
        journal: Vec::new(),
        admitted: Vec::new(),
        spans: Vec::new(),
        violations: Vec::new(),
        before: Vec::new(),
        cut_off: false,
        silent_at_start: !first.silent.is_empty(),
        restart_error: None,
    };
    let mut out = Outcome {
        name: s.name.clone(),
        ..Outcome::default()
    };
    run.main(&mut out).await?;
    for (k, step) in s.then.iter().enumerate() {
        run.step(k, step, &mut out).await?;
    }
    if !s.finally.is_empty() {
        let mut g = run.rig.grid.lock().expect("grid");
        g.cancel_pending_faults();
        for f in finally(s)? {
            g.apply(f);
        }
    }
    // The last way home: after operations or faults that came after the first, and for a
    // controller that ended cut off from its grid (its way home did not get through).
    if !s.then.is_empty() || !s.finally.is_empty() || run.cut_off {
        // (A controller cut off is restarted, and measures then, on its way home.)
        if !run.cut_off {
            run.measure("before the last way home").await?;
        }
        let home = run.recover().await;
        out.recovery_error = home.err();
    }

    let at = run.finish(&mut out).await?;
    let before = run.before.clone();
    judge(s, &mut out, &before, &at)?;
    let grid = run.rig.grid.lock().expect("grid");
    let recording = record.then(|| {
        let source = Source::Scenario {
            text: text.to_string(),
            base: base.to_path_buf(),
        };
        RunRecording::capture(&grid, source)
    });
    drop(grid);
    let sink = run.rig.grid.lock().expect("grid").capture.take();
    if let Some(mut sink) = sink {
        sink.finish()
            .map_err(|e| format!("capture {}: {e}", capture.describe()))?;
    }
    Ok((out, recording))
}

/// The simulated grid of a scenario run.
struct Rig<'a> {
    grid: Arc<Mutex<Grid>>,
    stops: Vec<tokio::sync::oneshot::Sender<()>>,
    web: Option<&'a dyn crate::view::View>,
}

impl Rig<'_> {
    async fn connect(&mut self) -> Result<GridDriver, String> {
        let pace = self.web.and_then(|w| w.pace());
        let (driver, stop) = crate::session::link::connect_paced(&self.grid, pace)
            .await
            .map_err(|e| e.to_string())?;
        self.stops.push(stop);
        Ok(driver)
    }

    fn now(&self) -> Ticks {
        self.grid.lock().expect("grid").now
    }
}

/// A controller on the rig, on the database in `dir`, keeping its admitted motions.
async fn start(
    rig: &mut Rig<'_>,
    dir: &Path,
    inst: &Arc<Instrument>,
    halt_on_contact: bool,
) -> Result<(Controller, StartReport), String> {
    let driver = rig.connect().await?;
    let db = StatusDb::open(dir).map_err(|e| e.to_string())?;
    let (mut c, report) = Controller::start(driver, db, inst.clone())
        .await
        .map_err(|e| format!("start: {e}"))?;
    c.admitted = Some(Vec::new());
    c.halt_on_contact = halt_on_contact;
    if let Some(w) = rig.web {
        c.set_watch(w.controller_watch());
    }
    Ok((c, report))
}

/// One operation of the controller.
enum Op {
    /// A verified plan made beforehand.
    Planned(planner::Move),
    /// A generated field, planned from where the FPUs are.
    Observe {
        density: f64,
        seed: u64,
        planner: Planner,
    },
    /// Every working FPU turned by the same steps.
    Calibrate([i32; 2]),
    Reverse,
    Recover,
    Datum,
}

impl Op {
    fn of(step: &Step) -> Result<Op, String> {
        let turn = || match (step.alpha_deg, step.beta_deg) {
            (Some(a), Some(b)) => Ok(kinematics::turn_steps(a, b)),
            _ => Err("calibrate needs alpha_deg and beta_deg".to_string()),
        };
        Ok(match step.op.as_str() {
            "observe" => Op::Observe {
                density: step.density.ok_or("observe needs a density")?,
                seed: step.seed.unwrap_or(1),
                planner: step.planner.as_deref().unwrap_or("scrooge").parse()?,
            },
            "calibrate" => Op::Calibrate(turn()?),
            "reverse" => Op::Reverse,
            "recover" => Op::Recover,
            "datum" => Op::Datum,
            other => return Err(format!("`{other}` is not an operation")),
        })
    }

    /// Runs it (a move says what it took); a planning failure is an error in words
    /// (nothing moved).
    async fn run(&self, c: &mut Controller, inst: &Instrument) -> Result<Done, Failure> {
        let report = match self {
            Op::Planned(mv) => Some(c.move_to(mv, "scenario move").await?),
            Op::Observe {
                density,
                seed,
                planner,
            } => {
                let set = inst.targets(None, *density, *seed).map_err(Failure::Plan)?;
                let problem = c.instrument.problem_at(&set, &c.positions(), &c.fixed());
                let plan = c
                    .instrument
                    .plan(&problem, *planner, *seed)
                    .map_err(|e| Failure::Plan(e.to_string()))?;
                Some(c.move_to(&plan.mv, "observation").await?)
            }
            Op::Calibrate(delta) => Some(c.calibrate(*delta).await?),
            Op::Reverse => Some(c.reverse().await?),
            Op::Recover => {
                let r = c.recover(Strategy::Safe).await?;
                return Ok(Done {
                    report: None,
                    contacts_met: r.contacts_met,
                });
            }
            Op::Datum => c.initialise().await.map(|_| None)?,
        };
        Ok(Done {
            report,
            contacts_met: Vec::new(),
        })
    }
}

/// What a completed operation says: a move what it took; a recovery the FPUs whose
/// contacts it stopped and freed on its way.
struct Done {
    report: Option<MoveReport>,
    contacts_met: Vec<usize>,
}

/// Why an operation did not complete.
enum Failure {
    Control(ControlError),
    Plan(String),
    /// The planned controller crash came first.
    Crash,
    /// No controller: its restart failed (the grid unreachable; why), nothing can run.
    NoController(String),
}

impl From<ControlError> for Failure {
    fn from(e: ControlError) -> Self {
        Failure::Control(e)
    }
}

impl Failure {
    fn class(&self) -> String {
        match self {
            Failure::Control(e) => class(e),
            Failure::Plan(_) => "planning".into(),
            Failure::Crash => "crash".into(),
            Failure::NoController(_) => "no-controller".into(),
        }
    }

    fn words(self) -> String {
        match self {
            Failure::Control(e) => e.to_string(),
            Failure::Plan(e) => format!("planning: {e}"),
            Failure::Crash => "the controller crashed".into(),
            Failure::NoController(why) => format!("no controller: its restart failed ({why})"),
        }
    }

    /// A contact the firmware detected and stopped (the controller's way forward from
    /// there is recovery again, as an operator runs `fps recover` again).
    fn is_contact(&self) -> bool {
        matches!(
            self,
            Failure::Control(ControlError::Driver(DriverError::Collision(_)))
        )
    }

    /// The FPS is not KNOWN (the way forward is metrology).
    fn is_not_known(&self) -> bool {
        matches!(self, Failure::Control(ControlError::Refused(r)) if r.needs == "KNOWN")
    }

    /// Whether the controller must be restarted on its database.
    fn needs_restart(&self) -> bool {
        matches!(
            self,
            Failure::Crash
                | Failure::NoController(_)
                | Failure::Control(ControlError::Driver(DriverError::NoConnection { .. }))
        )
    }
}

/// Starts of a controller after a crash or a lost connection before the run gives up:
/// more than the drops a campaign injects (each drop is one event: three drops while the
/// controller starts again cost three starts in a row, `three-drops-while-restarting`).
const STARTS: usize = 6;

/// A scenario run in progress.
struct Run<'a> {
    s: &'a Scenario,
    rig: Rig<'a>,
    inst: Arc<Instrument>,
    dir: tempfile::TempDir,
    /// The controller of the moment (`None` only between a crash and its restart).
    c: Option<Controller>,
    /// Journals and admitted motions of controllers gone.
    journal: Vec<String>,
    admitted: Vec<AdmittedMotion>,
    spans: Vec<Span>,
    violations: Vec<Violation>,
    /// Where the controller had the FPUs before the move.
    before: Vec<[i32; 2]>,
    /// The controller lost its grid (crash, connection) and has not been restarted.
    cut_off: bool,
    /// FPUs were silent when the controller of the moment started.
    silent_at_start: bool,
    /// Why the last restart failed.
    restart_error: Option<String>,
}

impl Run<'_> {
    /// Why there is no controller, in words.
    fn restart_failure(&self) -> String {
        self.restart_error
            .clone()
            .unwrap_or_else(|| "no error kept".into())
    }

    fn c(&mut self) -> &mut Controller {
        self.c.as_mut().expect("a controller between restarts")
    }

    /// Runs `op`, timed as a span; with `crash_after`, the controller dies that long in.
    async fn op(
        &mut self,
        label: &str,
        op: &Op,
        crash_after: Option<u64>,
    ) -> Result<Option<MoveReport>, Failure> {
        let from = self.rig.now();
        let inst = self.inst.clone();
        let Some(c) = self.c.as_mut() else {
            return Err(Failure::NoController(self.restart_failure()));
        };
        let result = match crash_after {
            Some(ms) => {
                match tokio::time::timeout(Duration::from_millis(ms), op.run(c, &inst)).await {
                    Ok(r) => r,
                    Err(_) => Err(Failure::Crash),
                }
            }
            None => op.run(c, &inst).await,
        };
        self.spans.push(Span {
            label: label.to_string(),
            from,
            to: self.rig.now(),
            ok: result.is_ok(),
            handled: result
                .as_ref()
                .map(|d| d.contacts_met.clone())
                .unwrap_or_default(),
        });
        self.cut_off |= result.as_ref().is_err_and(Failure::needs_restart);
        result.map(|d| d.report)
    }

    /// The controller dies (if it has not) and a new one starts on the same database;
    /// FPUs locked before stay fixed obstacles.
    async fn restart(&mut self) -> Result<StartReport, String> {
        if let Some(mut old) = self.c.take() {
            self.journal.append(&mut old.journal);
            self.admitted
                .extend(old.admitted.take().unwrap_or_default());
        }
        // The connection may drop again while the new controller starts (a gateway that
        // closes its client's connection): the operator starts it again, up to
        // [`STARTS`] times in all.
        let mut tries = 0;
        let (mut c, report) = loop {
            tries += 1;
            let halt = !self.s.motion.run_on_contact;
            match start(&mut self.rig, self.dir.path(), &self.inst, halt).await {
                Ok(started) => break started,
                Err(e) if tries < STARTS && e.contains("no connection") => {
                    self.journal
                        .push(format!("restart {tries} failed ({e}): starting again"));
                }
                Err(e) => {
                    self.restart_error = Some(e.clone());
                    return Err(e);
                }
            }
        };
        for &f in &self.s.broken {
            c.knowledge[f].fixed = true;
        }
        self.c = Some(c);
        self.cut_off = false;
        self.silent_at_start = !report.silent.is_empty();
        Ok(report)
    }

    /// A metrology exposure; the database must then hold every known FPU's true place.
    /// A connection that dropped after the operation before ended is found here: the
    /// controller is started again, as an operator would, and measures then.
    async fn measure(&mut self, when: &str) -> Result<Vec<usize>, String> {
        let mut restarted = false;
        let m = loop {
            let seen = self.rig.grid.lock().expect("grid").metrology_targets(0.012);
            let why = self.restart_failure();
            let Some(c) = self.c.as_mut() else {
                return Err(format!(
                    "metrology {when}: no controller: its restart failed ({why})"
                ));
            };
            match c.measure(&seen).await {
                Ok(m) => break m,
                Err(ControlError::Driver(DriverError::NoConnection { .. })) if !restarted => {
                    restarted = true;
                    self.restart()
                        .await
                        .map_err(|e| format!("metrology {when}: re{e}"))?;
                }
                Err(e) => return Err(format!("metrology {when}: {e}")),
            }
        };
        let grid = self.rig.grid.clone();
        let g = grid.lock().expect("grid");
        let c = self.c.as_ref().expect("a controller");
        self.violations.extend(invariants::tracking(c, &g, when));
        Ok(m.corrected.iter().map(|c| c.0).collect())
    }

    /// Recovery (free commands, a verified SAFE move) and initialisation (near the datum,
    /// datum found): the way forward after anything.
    /// A controller cut off from its grid (crashed, connection lost) is restarted on its
    /// database and measures first, as an operator would; so again if the connection
    /// goes while recovering (three tries).
    async fn recover(&mut self) -> Result<(), String> {
        let mut tries = 0;
        loop {
            tries += 1;
            self.unlock_strays().await;
            if self.cut_off {
                self.restart().await.map_err(|e| format!("re{e}"))?;
                self.measure("after the restart").await?;
            }
            let result = match self.op("recovery", &Op::Recover, None).await {
                Ok(_) => self.op("initialisation", &Op::Datum, None).await,
                Err(e) => Err(e),
            };
            match result {
                Ok(_) => return Ok(()),
                Err(_) if self.cut_off && tries < 3 => {}
                Err(e) if e.is_contact() && tries < 3 => {
                    self.journal.push(format!(
                        "recovery try {tries}: {}: recovering again",
                        e.words()
                    ));
                }
                // UNKNOWN FPUs (moving when the camera looked, stopped by the recovery
                // since): measured, as `fps recover` does before it recovers.
                Err(e) if e.is_not_known() && tries < 3 => {
                    self.journal
                        .push(format!("recovery try {tries}: {}: measuring", e.words()));
                    self.measure("before recovering again").await?;
                }
                // FPUs silent when this session started are fixed obstacles to it even
                // once they answer: a new session (`fps recover` again) takes them in.
                Err(_) if self.silent_at_start && tries < 3 => self.cut_off = true,
                Err(e) => return Err(e.words()),
            }
        }
    }

    /// FPUs locked by none of the scenario's locks (a damaged frame that became
    /// LOCK_UNIT): the operator follows the journal's way back — `fps fpu … unlock`, then
    /// a new controller measures them and recovers.
    async fn unlock_strays(&mut self) {
        let Some(c) = self.c.as_mut() else {
            return;
        };
        let strays: Vec<usize> = (0..c.len())
            .filter(|f| {
                !self.s.broken.contains(f)
                    && c.driver.core.fpus[*f].state == fpu_firmware::wire::FpuState::Locked
            })
            .collect();
        if strays.is_empty() {
            return;
        }
        for &f in &strays {
            let _ = c.driver.unlock(f).await;
        }
        self.journal.push(format!(
            "operator: FPUs {strays:?} (driver ids) locked by a damaged frame unlocked (`fps fpu … unlock`); a new controller measures and recovers"
        ));
        self.cut_off = true;
    }

    /// The scenario's own move, from the datum, and its way home.
    async fn main(&mut self, out: &mut Outcome) -> Result<(), String> {
        let s = self.s;
        let seen = self.rig.grid.lock().expect("grid").metrology_targets(0.012);
        self.c()
            .measure(&seen)
            .await
            .map_err(|e| format!("metrology: {e}"))?;
        self.op("initialisation", &Op::Datum, None)
            .await
            .map_err(|e| format!("initialise: {}", e.words()))?;
        for &f in &s.broken {
            self.c().lock(f).await.map_err(|e| format!("lock: {e}"))?;
        }
        self.before = self.c().positions();

        let motion = match (&s.motion.targets, &s.motion.calibrate) {
            (Some(t), _) => {
                let planner: Planner = t.planner.parse()?;
                let set = self.inst.targets(None, t.density, t.seed)?;
                let c = self.c.as_ref().expect("a controller");
                let problem = c.instrument.problem_at(&set, &c.positions(), &c.fixed());
                if let Some(w) = self.rig.web {
                    w.set_goals(&problem.goals);
                }
                let plan = c.instrument.plan(&problem, planner, t.seed);
                Op::Planned(plan.map_err(|e| format!("planning: {e}"))?.mv)
            }
            (_, Some(k)) => Op::Calibrate(kinematics::turn_steps(k.alpha_deg, k.beta_deg)),
            _ => unreachable!("checked by parse"),
        };
        {
            let mut g = self.rig.grid.lock().expect("grid");
            let now = g.now;
            for (t, f) in faults(s)? {
                let t = match t {
                    Trigger::At(at) => Trigger::At(now + at),
                    other => other,
                };
                g.schedule_fault(t, f);
            }
        }
        let result = self
            .op("scenario move", &motion, s.crash.map(|c| c.after_ms))
            .await;
        let restart = result.as_ref().is_err_and(Failure::needs_restart);
        match result {
            Ok(report) => {
                out.result = "ok".into();
                out.upload_repeats = report.map_or((0, 0), |r| r.upload_repeats);
            }
            Err(e) => {
                out.result = e.class();
                if let Failure::Control(e) = &e {
                    out.error = Some(e.to_string());
                    if let ControlError::Driver(d) = e {
                        out.named = d.fpus();
                        // (The driver counts in driver ids; a person reads layout ids.)
                        let ids = controller::control::layout_ids(&self.inst.layout, &out.named);
                        out.error = Some(format!("{e}{ids}"));
                    }
                }
            }
        }
        let c = self.c.as_ref().expect("a controller");
        out.unknown = c.knowledge.iter().filter(|k| k.unknown && !k.fixed).count();
        out.after_move = c.positions();
        {
            let mut g = self.rig.grid.lock().expect("grid");
            for f in after_move(s)? {
                g.apply(f);
            }
        }
        if restart {
            out.restart = Some(self.restart().await.map_err(|e| format!("re{e}"))?);
        }
        out.metrology_corrected = self.measure("after the move").await?;
        // After a move that ran to its end the way home is the move reversed (verified
        // already); otherwise collided FPUs are freed and everyone goes to SAFE. Initialise
        // then returns near the datum and finds it. (A reverse the verification refuses —
        // metrology moved an FPU's true start — falls back to recovery as well.)
        let reversed = out.result == "ok"
            && self.c().status().movers.can_reverse
            && self.op("reverse", &Op::Reverse, None).await.is_ok();
        let home = if reversed {
            self.op("initialisation", &Op::Datum, None)
                .await
                .map(|_| ())
                .map_err(Failure::words)
        } else {
            self.recover().await
        };
        out.recovery_error = home.err();
        Ok(())
    }

    /// One operation after the move: run, restarted after a crash, measured; if it
    /// failed, the way forward follows.
    async fn step(&mut self, k: usize, step: &Step, out: &mut Outcome) -> Result<(), String> {
        let op = Op::of(step).map_err(|e| format!("then[{k}]: {e}"))?;
        let label = format!("then[{k}] {}", step.op);
        let result = self.op(&label, &op, step.crash_after_ms).await;
        let class = match &result {
            Ok(_) => "ok".to_string(),
            Err(e) => e.class(),
        };
        out.steps.push((step.op.clone(), class));
        if result.as_ref().is_err_and(Failure::needs_restart) {
            self.restart()
                .await
                .map_err(|e| format!("{label}: re{e}"))?;
        }
        self.measure(&format!("after {label}")).await?;
        if result.is_err() {
            let _ = self.recover().await;
        }
        Ok(())
    }

    /// The end: where everything is, the database against the grid, the invariants.
    /// Returns where the controller has the FPUs at the end.
    async fn finish(&mut self, out: &mut Outcome) -> Result<Vec<[i32; 2]>, String> {
        let Some(c) = self.c.as_mut() else {
            return Err(format!(
                "no controller at the end: its restart failed ({})",
                out.recovery_error.as_deref().unwrap_or("no error kept")
            ));
        };
        // Recovered: every FPU the controller may move is known, safe and datumed; silent
        // and fixed FPUs stay obstacles (the grid's own flags then still say UNKNOWN).
        let st = c.status().movers;
        out.recovered = out.recovery_error.is_none() && st.known && st.safe && st.initialised;
        let at = c.positions();
        out.not_safe = (0..c.len())
            .filter(|&f| !kinematics::is_safe(planner::check::verify::angles_of(at[f])))
            .map(|f| (f, at[f]))
            .collect();
        for (f, p) in at.iter().enumerate() {
            if c.knowledge[f].fixed {
                continue;
            }
            let ok =
                c.db.get(&c.serials[f])
                    .map_err(|e| e.to_string())?
                    .is_some_and(|r| {
                        r.alpha.contains(kinematics::alpha_deg(p[0]), TOLERANCE_DEG)
                            && r.beta.contains(kinematics::beta_deg(p[1]), TOLERANCE_DEG)
                            && r.offset == c.knowledge[f].offset
                    });
            if !ok {
                out.database_mismatches.push(f);
            }
        }
        out.virtual_s = c.driver.now_ms() as f64 / 1000.0;
        let mut c = self.c.take().expect("a controller");
        self.journal.append(&mut c.journal);
        self.admitted.extend(c.admitted.take().unwrap_or_default());
        out.journal = std::mem::take(&mut self.journal);
        c.shutdown().await.map_err(|e| format!("shutdown: {e}"))?;

        let g = self.rig.grid.lock().expect("grid");
        out.contacts = g.world.contacts.len();
        self.violations
            .extend(invariants::contacts(&g, &self.spans));
        self.violations
            .extend(invariants::motions(&g, &self.admitted));
        self.violations.extend(invariants::at_rest(&g));
        out.violations = std::mem::take(&mut self.violations);
        Ok(at)
    }
}
