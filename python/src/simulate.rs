//! Simulation from Python: an observation through the FPS controller on the in-process
//! simulator in virtual time (or on external gateways in real time), scenario files run
//! and replayed, and the controller's status of a grid on gateways.

use std::net::SocketAddr;
use std::path::PathBuf;

use controller::db::HEALTH_KEEP;
use fps_app::observe::{Gateways, ObserveOptions};
use gateway_sim::GridConfig;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::errors::{self, ObservationError, ScenarioError};
use crate::guard::detached;
use crate::layout::Layout;
use crate::targets::Targets;

/// A Python object of a serialisable value (through JSON: dicts, lists, numbers).
fn to_python<'py, T: serde::Serialize>(py: Python<'py>, v: &T) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(v)
        .map_err(|e| ObservationError::new_err(format!("cannot convert the result: {e}")))?;
    py.import("json")?.call_method1("loads", (text,))
}

fn addresses(gateways: &[String]) -> PyResult<Vec<SocketAddr>> {
    gateways
        .iter()
        .map(|g| fps_app::address::parse_gateway(g).map_err(PyValueError::new_err))
        .collect()
}

/// Observes `targets` through the FPS controller: start, initialise, datum, conflict
/// check, plan, verify, upload, SYNC execute, metrology, reverse. On the in-process
/// simulator in virtual time by default (seeded; `faults` are lines of a fault script
/// such as "on 2+500 contact 0 1"), or on external `gateways` ("host:port", in gateway
/// order) in real time. Returns the summary `fps observe` prints as a dict; a driver
/// failure raises DriverError with the MOONS code and the FPUs.
#[pyfunction]
#[pyo3(signature = (targets, planner = "scrooge", seed = 1, faults = None, gateways = None, db = None, adopt_counts = false, metrology_sigma_mm = 0.012))]
#[allow(clippy::too_many_arguments)]
pub fn observe<'py>(
    py: Python<'py>,
    targets: &Targets,
    planner: &str,
    seed: u64,
    faults: Option<Vec<String>>,
    gateways: Option<Vec<String>>,
    db: Option<PathBuf>,
    adopt_counts: bool,
    metrology_sigma_mm: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let planner = planner.parse().map_err(PyValueError::new_err)?;
    if !(metrology_sigma_mm.is_finite() && metrology_sigma_mm >= 0.0) {
        return Err(PyValueError::new_err(format!(
            "metrology_sigma_mm {metrology_sigma_mm}: give a noise ≥ 0 (mm)"
        )));
    }
    let inst = targets.inst.clone();
    let external = gateways.as_deref().map(addresses).transpose()?;
    let faults = match faults {
        None => Vec::new(),
        Some(lines) => {
            if external.is_some() {
                return Err(PyValueError::new_err(
                    "faults: only the in-process simulator takes a fault script",
                ));
            }
            let config = GridConfig {
                seed,
                ..GridConfig::default()
            };
            let n = inst.layout.units.len();
            let grid = gateway_sim::ScriptGrid::of(
                &inst.layout,
                gateway_sim::grid::gateway_count(n, &config),
            );
            gateway_sim::parse_script_for(&lines.join("\n"), &grid)
                .map_err(|e| PyValueError::new_err(format!("faults: {e}")))?
        }
    };
    let real_time = external.is_some();
    let options = ObserveOptions {
        planner,
        seed,
        metrology_sigma_mm,
        db,
        gateways: external.map_or(Gateways::Simulated, Gateways::Tcp),
        adopt_counts,
        faults,
        health_keep: HEALTH_KEEP,
        ..ObserveOptions::default()
    };
    let set = targets.set.clone();
    let result = detached(py, "observation", move || {
        let runtime = if real_time {
            fps_app::observe::real_time_runtime()
        } else {
            fps_app::observe::virtual_runtime()
        }
        .map_err(|e| fps_app::observe::ObserveError::new(e.to_string()))?;
        runtime
            .block_on(fps_app::observe::observe(
                inst,
                fps_app::observe::Arrival::Targets(&set),
                &options,
            ))
            .map(|(obs, _, _)| obs)
    })?;
    match result {
        Ok(obs) => to_python(py, &obs),
        Err(e) => Err(errors::observation(py, &e)),
    }
}

/// Runs a scenario file (TOML: grid, move, fault timeline, expectations) through the FPS
/// controller in virtual time, as `fps scenario`; `record` writes the run's recording
/// there for `replay`. Returns the outcome as a dict with "passed".
#[pyfunction]
#[pyo3(signature = (path, record = None))]
pub fn run_scenario<'py>(
    py: Python<'py>,
    path: PathBuf,
    record: Option<PathBuf>,
) -> PyResult<Bound<'py, PyAny>> {
    let (s, text) = fps_app::scenario::check::load(&path).map_err(ScenarioError::new_err)?;
    let base = path
        .parent()
        .map_or_else(|| PathBuf::from("."), PathBuf::from);
    let wanted = record.is_some();
    let shown = path.display().to_string();
    let result = detached(py, "scenario", move || {
        let runtime = fps_app::observe::virtual_runtime().map_err(|e| e.to_string())?;
        runtime.block_on(fps_app::scenario::run::run(&s, &text, &base, wanted))
    })?;
    let (outcome, recording) =
        result.map_err(|e| ObservationError::new_err(format!("{shown}: {e}")))?;
    if let (Some(p), Some(r)) = (&record, &recording) {
        let text = serde_json::to_string(r)
            .map_err(|e| ObservationError::new_err(format!("{}: {e}", p.display())))?;
        std::fs::write(p, text).map_err(|e| {
            ObservationError::new_err(format!("{}: cannot write: {e}", p.display()))
        })?;
    }
    let d = to_python(py, &outcome)?;
    d.set_item("passed", outcome.passed())?;
    Ok(d)
}

/// Re-runs a recording written by `run_scenario(record=...)` (or `fps scenario
/// --record`) and compares every frame: returns the number of frames replayed
/// identically, raises ObservationError at the first divergence.
#[pyfunction]
pub fn replay(py: Python<'_>, path: PathBuf) -> PyResult<usize> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(&path)
        .map_err(|e| ScenarioError::new_err(format!("{shown}: cannot read: {e}")))?;
    let rec: fps_app::record::RunRecording = serde_json::from_str(&text)
        .map_err(|e| ScenarioError::new_err(format!("{shown}: not a recording: {e}")))?;
    let result = detached(py, "replay", move || fps_app::replay::replay(&rec))?;
    match result.map_err(|e| ScenarioError::new_err(format!("{shown}: {e}")))? {
        Ok(n) => Ok(n),
        Err(d) => Err(ObservationError::new_err(format!(
            "{shown}: first divergence at frame {}: recorded {}, replayed {}",
            d.frame,
            fps_app::report::words::maybe_frame(d.recorded.as_ref()),
            fps_app::report::words::maybe_frame(d.replayed.as_ref())
        ))),
    }
}

/// The controller's view of a grid on `gateways` (as `fps status --json`): what start
/// finds in the status database `db` and the firmware, the FPS flags, positions.
#[pyfunction]
#[pyo3(signature = (layout, gateways, db))]
pub fn status<'py>(
    py: Python<'py>,
    layout: &Layout,
    gateways: Vec<String>,
    db: PathBuf,
) -> PyResult<Bound<'py, PyAny>> {
    let addresses = addresses(&gateways)?;
    let inst = layout.inst.clone();
    let db = fps_app::session::ops::Db {
        dir: db,
        health_keep: HEALTH_KEEP,
    };
    let result = detached(py, "status", move || {
        let runtime = fps_app::observe::real_time_runtime().map_err(|e| e.to_string())?;
        runtime.block_on(fps_app::session::ops::status(&inst, &addresses, &db))
    })?;
    match result {
        Ok(s) => to_python(py, &s),
        Err(e) => Err(ObservationError::new_err(e)),
    }
}
