//! `night()` and `Night`: a night file run as `fps night` runs it on the in-process
//! simulator in virtual time (one controller session and one status database for every
//! block), with its per-block table as a pandas DataFrame.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use fps_app::night::{self as nights, NightReport};
use fps_app::observe::{self, Gateways, ObserveOptions};
use pyo3::exceptions::{PyFileNotFoundError, PyImportError, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde_json::Value;

use crate::errors::{self, ObservationError};
use crate::guard::detached;

/// The columns of [`Night::blocks`], in order: the block report's serde fields
/// (`exposures` as their number) and the figures the printed table derives from them.
/// A field the report gains later is appended after these.
const COLUMNS: &[&str] = &[
    "name",
    "kind",
    "stayed",
    "planned",
    "reached",
    "segments",
    "exposures",
    "blind_rms_um",
    "drifted_rms_um",
    "corrected_rms_um",
    "corrected_max_um",
    "contacts",
    "plate_k",
    "virtual_s",
    "wall_s",
    "failed",
    "recovered",
];

/// A night run by [`night`]: its report, per block and for the night.
#[pyclass(module = "moons_fps", frozen)]
pub struct Night {
    report: NightReport,
    /// The line `fps night` prints above its table.
    header: String,
    /// Where night.json was written, if it was.
    written: Option<PathBuf>,
}

/// A Python object of a JSON value (dicts, lists, numbers, None).
fn to_python<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (v.to_string(),))
}

fn json<T: serde::Serialize>(v: &T) -> PyResult<Value> {
    serde_json::to_value(v)
        .map_err(|e| ObservationError::new_err(format!("cannot convert the night's report: {e}")))
}

#[pymethods]
impl Night {
    /// One row per block, in order, as a pandas DataFrame: name, kind (`targets`,
    /// `planned ahead`, `path file`), stayed (kept the targets of the block before),
    /// planned (FPUs given a target), reached (put on target by the plan), segments,
    /// exposures (their number), blind_rms_um (the blind move's true rms), drifted_rms_um
    /// (worst before adjusting, after the first exposure), corrected_rms_um and
    /// corrected_max_um (worst after correction), contacts, plate_k, virtual_s, wall_s,
    /// failed (why it stopped, or None) and recovered. Raises ImportError without pandas.
    fn blocks<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let pandas = py.import("pandas").map_err(|e| {
            if e.is_instance_of::<PyImportError>(py) {
                PyImportError::new_err(
                    "Night.blocks() returns a pandas DataFrame: install pandas (`pip install pandas`, or the package's `survey` extra)",
                )
            } else {
                e
            }
        })?;
        let mut columns: Vec<String> = COLUMNS.iter().map(|c| c.to_string()).collect();
        let mut rows = Vec::new();
        for b in &self.report.blocks {
            let Value::Object(mut row) = json(b)? else {
                return Err(ObservationError::new_err("a block report is not a record"));
            };
            let exposures = row
                .get("exposures")
                .and_then(Value::as_array)
                .map_or(0, Vec::len);
            row.insert("exposures".into(), exposures.into());
            for (key, v) in [
                ("blind_rms_um", b.blind_rms_um()),
                ("drifted_rms_um", b.drifted_rms_um()),
                ("corrected_rms_um", b.corrected_rms_um()),
                ("corrected_max_um", b.corrected_max_um()),
            ] {
                row.insert(key.into(), v.into());
            }
            for key in row.keys() {
                if !columns.contains(key) {
                    columns.push(key.clone());
                }
            }
            rows.push(row);
        }
        let data = serde_json::Map::from_iter(columns.iter().map(|c| {
            let values = rows
                .iter()
                .map(|r| r.get(c).cloned().unwrap_or(Value::Null))
                .collect();
            (c.clone(), Value::Array(values))
        }));
        let kwargs = PyDict::new(py);
        kwargs.set_item("columns", columns)?;
        pandas.call_method(
            "DataFrame",
            (to_python(py, &Value::Object(data))?,),
            Some(&kwargs),
        )
    }

    /// The night's totals as a dict: blocks and failed (counts), fpus, back_at_datum,
    /// contacts, preparation_s, home_s, virtual_s, wall_s, and tables (the gearbox
    /// calibration tables the night used).
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let mut v = json(&self.report)?;
        if let Value::Object(m) = &mut v {
            m.remove("blocks");
            m.insert("blocks".into(), self.report.blocks.len().into());
            let failed = self
                .report
                .blocks
                .iter()
                .filter(|b| b.failed.is_some())
                .count();
            m.insert("failed".into(), failed.into());
        }
        to_python(py, &v)
    }

    /// The whole report as a dict: what `fps night` writes to night.json (every block
    /// with its exposures' metrology).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, &json(&self.report)?)
    }

    /// Why `fps night` would exit with an error after this night (contacts, a block
    /// failed and not recovered, FPUs not home), or None.
    #[getter]
    fn failure(&self) -> Option<String> {
        self.report.verdict().err()
    }

    /// Where night.json was written (`report=`), or None.
    #[getter]
    fn report_path(&self) -> Option<String> {
        self.written.as_ref().map(|p| p.display().to_string())
    }

    /// The text `fps night` prints: the tables line, one line per block, the night's line.
    fn __str__(&self) -> String {
        let mut out = format!("{}\n{}", self.header, self.report.table());
        if let Some(p) = &self.written {
            out.push_str(&format!("  report: {}\n", p.display()));
        }
        out
    }

    fn __repr__(&self) -> String {
        let r = &self.report;
        format!(
            "Night({} blocks ({} failed), {} of {} FPUs home, contacts {}, virtual {:.1} s)",
            r.blocks.len(),
            r.blocks.iter().filter(|b| b.failed.is_some()).count(),
            r.back_at_datum,
            r.fpus,
            r.contacts.map_or("-".to_string(), |k| k.to_string()),
            r.virtual_s
        )
    }
}

/// The instrument of a night as `fps night` sets it up: its layout (or the generated
/// grid), its `fpus` central ones, and the margin of its error model.
fn instrument(
    plan: &nights::Night,
    path: &Path,
    margin_mm: f64,
) -> Result<fps_app::setup::Instrument, String> {
    let at = |e: String| format!("{}: {e}", path.display());
    let mut inst = fps_app::setup::Instrument::load(plan.layout.as_deref())?;
    if let Some(n) = plan.fpus {
        let layout = inst
            .layout
            .patch(n)
            .map_err(|e| at(format!("`fpus`: {e}")))?;
        inst = fps_app::setup::Instrument::of(layout)?;
    }
    inst.with_margin(margin_mm)
}

/// Runs the night file `night_file` (TOML: the night's settings and its `[[block]]`s) as
/// `fps night` does, on the in-process simulator in virtual time; the GIL is released
/// meanwhile. `report` is a folder to write night.json into (checked before the night
/// starts); `db` the status database directory (default: a fresh temporary one, removed
/// afterwards; one that does not exist yet is made, with a warning). A bad night file
/// raises ValueError naming the block and the key; a night that cannot start or go home
/// raises ObservationError (DriverError with the MOONS code). A block that fails is
/// recovered and reported, not raised (see `Night.failure`).
#[pyfunction]
#[pyo3(signature = (night_file, report = None, db = None))]
pub fn night(
    py: Python<'_>,
    night_file: PathBuf,
    report: Option<PathBuf>,
    db: Option<PathBuf>,
) -> PyResult<Night> {
    if !night_file.is_file() {
        return Err(PyFileNotFoundError::new_err(format!(
            "{}: no such night file",
            night_file.display()
        )));
    }
    let plan = nights::read(&night_file).map_err(PyValueError::new_err)?;
    if let Some(dir) = &report {
        fps_app::report::outputs::check_dir(dir, "report").map_err(PyOSError::new_err)?;
    }
    if let Some(dir) = &db
        && let Some(note) = fps_app::report::outputs::check_db(dir, "status database", true)
            .map_err(PyOSError::new_err)?
    {
        let warnings = py.import("warnings")?;
        warnings.call_method1("warn", (note,))?;
    }
    let model = match plan.errors.as_str() {
        "moons" => gateway_sim::ErrorModel::moons(),
        _ => gateway_sim::ErrorModel::none(),
    };
    let margin_um = if model.mechanics_on() {
        observe::MOONS_MARGIN_UM
    } else {
        0.0
    };
    let inst = Arc::new(
        instrument(&plan, &night_file, margin_um / 1000.0).map_err(PyValueError::new_err)?,
    );
    let options = ObserveOptions {
        seed: plan.seed,
        db,
        gateways: Gateways::Simulated,
        lost_steps_mm: model.mechanics_on().then_some(0.3),
        errors: model,
        corrections: plan.corrections,
        exposures: plan.exposures_averaged,
        tables: plan.tables.clone(),
        ..ObserveOptions::default()
    };
    let result = {
        let inst = inst.clone();
        let plan = plan.clone();
        detached(py, "night", move || {
            let runtime = observe::virtual_runtime()
                .map_err(|e| observe::ObserveError::new(e.to_string()))?;
            runtime.block_on(nights::run(&inst, &plan, &options))
        })?
    };
    let report_of = result.map_err(|e| errors::observation(py, &e))?;
    let header = format!(
        "night of {} blocks ({}), {} FPUs",
        plan.blocks.len(),
        night_file.display(),
        report_of.fpus
    );
    let written = match report {
        Some(dir) => {
            let path = dir.join("night.json");
            let text = serde_json::to_string_pretty(&report_of)
                .map_err(|e| ObservationError::new_err(e.to_string()))?;
            std::fs::write(&path, text)
                .map_err(|e| PyOSError::new_err(format!("{}: {e}", path.display())))?;
            Some(path)
        }
        None => None,
    };
    Ok(Night {
        report: report_of,
        header,
        written,
    })
}
