//! Opening and closing an observing session, and what it offers between observations:
//! faults injected, the plate's temperature, the truth, recovery.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use controller::control::{Controller, StartReport};
use controller::db::StatusDb;
use controller::driver::DriverConfig;
use gateway_sim::{Fault, Grid, GridConfig, Trigger};

use super::eye::{Eye, Simulated};
use super::{Gateways, ObserveError, ObserveOptions, fail, secs};
use crate::setup::Instrument;
use focal_plane::Point;
use planner::Move;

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
    /// The gearbox calibration tables the session uses ([`ObserveOptions::tables`]).
    pub tables: super::TablesUsed,
    pub(super) sim: Option<Simulated>,
    pub(super) eye: Option<Eye>,
    /// Where the FPUs are when they are away from home: the moves that took them there.
    pub(super) away: Option<Away>,
    tap: crate::session::tap::Tap,
    // Dropped last: the database lives in it when no directory was given.
    _temporary: Option<tempfile::TempDir>,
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
            return Err(ObserveError::new(silent_at_start(
                &inst.layout,
                &start.silent,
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
            tables: super::TablesUsed::default(),
            sim,
            eye,
            away: None,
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
        session.tables = session.take_tables(&options.tables).await?;
        session.started_s = secs(session.c.driver.now_ms());
        Ok(session)
    }

    /// Contacts the simulated world saw so far (in-process simulator only).
    pub fn contacts(&self) -> Option<usize> {
        self.sim
            .as_ref()
            .map(|s| s.grid.lock().expect("grid lock").world.contacts.len())
    }

    /// Schedules `faults` on the in-process simulator, their times counted from now
    /// (`at T` is T ms from now); refused on external gateways, which have their own.
    pub fn schedule_faults(&mut self, faults: &[(Trigger, Fault)]) -> Result<(), ObserveError> {
        let Some(sim) = &self.sim else {
            return Err(ObserveError::new(
                "faults are injected into the in-process simulator; external gateways have their own (`fps sim --faults`)",
            ));
        };
        let mut grid = sim.grid.lock().expect("grid lock");
        let now = grid.now;
        for (t, f) in faults {
            let t = match *t {
                Trigger::At(at) => Trigger::At(now.saturating_add(at)),
                other => other,
            };
            grid.schedule_fault(t, f.clone());
        }
        Ok(())
    }

    /// Sets the simulated focal plate's temperature offset (K; the in-process simulator
    /// only, with the error model's thermal expansion): the true FPU centres scale with it.
    pub fn set_plate_temperature(&mut self, delta_k: f64) {
        if let Some(sim) = &self.sim {
            sim.grid
                .lock()
                .expect("grid lock")
                .set_plate_temperature(delta_k);
        }
    }

    /// The true fibre positions (the in-process simulator only).
    pub(super) fn truth(&self) -> Option<Vec<focal_plane::Point>> {
        self.sim
            .as_ref()
            .map(|s| s.grid.lock().expect("grid lock").true_fibre_positions())
    }

    /// Recovery after a failed observation, as `fps recover` does it: every FPU measured
    /// (with a camera), collisions and breaches freed, aborted FPUs enabled, a verified
    /// move to SAFE, the datum found. The FPUs are then home.
    pub async fn recover(&mut self) -> Result<(), ObserveError> {
        let layout = self.c.instrument.layout.clone();
        if let Some(eye) = &mut self.eye {
            self.c
                .measure_with(eye)
                .await
                .map_err(fail("recovery metrology", &layout))?;
        }
        self.c
            .recover(planner::planners::recovery::Strategy::Safe)
            .await
            .map_err(fail("recovery", &layout))?;
        self.c
            .initialise()
            .await
            .map_err(fail("initialise", &layout))?;
        self.away = None;
        Ok(())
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

/// Why a session cannot start with FPUs `silent`; when they are the layout's last ones
/// (the gateways serve a smaller grid), how many answered and the option to say so.
fn silent_at_start(layout: &focal_plane::layout::Layout, silent: &[usize]) -> String {
    let n = layout.units.len();
    let first = crate::report::ids::layout_id(layout, silent[0]);
    let mut message = format!(
        "start: {} FPUs do not answer (first FPU {first})",
        silent.len()
    );
    let answered = n - silent.len();
    if answered > 0 && silent.iter().copied().eq(answered..n) {
        message.push_str(&format!(
            "; the gateways answer for the first {answered} of the layout's {n} FPUs: if the grid has {answered}, give --fpus {answered}"
        ));
    }
    message
}

/// The FPUs away from home: the moves since they left it, and the targets the plan put
/// them on (by layout index).
#[derive(Debug, Clone)]
pub struct Away {
    pub(super) executed: Vec<Move>,
    pub(super) targets: Vec<Option<Point>>,
}
