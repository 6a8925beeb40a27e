//! `calibration_tables()`: the gearbox calibration tables a status database holds (seed
//! §5.2), read through the controller's own `StatusDb`, as numpy arrays.

use std::path::{Path, PathBuf};

use controller::db::{CalibrationRecord, StatusDb};
use numpy::PyArray1;
use pyo3::exceptions::{PyFileNotFoundError, PyNotADirectoryError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::vec1;
use crate::errors::FpsError;
use crate::guard::detached;

/// One FPU's gearbox calibration table as the status database stores it: the error
/// (true − nominal, deg) of each arm at its knots (nominal deg), with the fit it came of.
#[pyclass(module = "moons_fps", frozen)]
pub struct CalibrationTable {
    record: CalibrationRecord,
}

#[pymethods]
impl CalibrationTable {
    /// The FPU's serial number (the record's key).
    #[getter]
    fn serial(&self) -> &str {
        &self.record.serial
    }

    /// 1 for the first table of this serial number, one more at each store.
    #[getter]
    fn version(&self) -> u64 {
        self.record.version
    }

    /// The record's format name (`moons-fps-gearbox-table/1`).
    #[getter]
    fn format(&self) -> &str {
        &self.record.format
    }

    /// When it was measured (s) on the clock of the session that measured it: virtual
    /// time for the in-process simulator, wall time on real gateways.
    #[getter]
    fn measured_at_s(&self) -> f64 {
        self.record.measured_at_s
    }

    /// When it was stored (seconds since the Unix epoch, the wall clock).
    #[getter]
    fn stored_unix_s(&self) -> u64 {
        self.record.stored_unix_s
    }

    /// When it was stored, as an aware `datetime` (UTC).
    #[getter]
    fn stored_at<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let dt = py.import("datetime")?;
        let utc = dt.getattr("timezone")?.getattr("utc")?;
        dt.getattr("datetime")?
            .call_method1("fromtimestamp", (self.record.stored_unix_s, utc))
    }

    /// The fit's rms residual per arm (deg): alpha, beta.
    #[getter]
    fn residual_rms_deg(&self) -> (f64, f64) {
        let [a, b] = self.record.residual_rms_deg;
        (a, b)
    }

    /// Samples per arm the fit was made of: alpha, beta.
    #[getter]
    fn samples(&self) -> (usize, usize) {
        let [a, b] = self.record.samples;
        (a, b)
    }

    /// Alpha's knots: nominal arm angles (deg), strictly increasing.
    #[getter]
    fn alpha_knots_deg<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec1(py, self.record.table.arms[0].knots.clone())
    }

    /// Alpha's error at each knot (deg, true − nominal).
    #[getter]
    fn alpha_error_deg<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec1(py, self.record.table.arms[0].values.clone())
    }

    /// Beta's knots: nominal arm angles (deg), strictly increasing.
    #[getter]
    fn beta_knots_deg<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec1(py, self.record.table.arms[1].knots.clone())
    }

    /// Beta's error at each knot (deg, true − nominal).
    #[getter]
    fn beta_error_deg<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec1(py, self.record.table.arms[1].values.clone())
    }

    fn __repr__(&self) -> String {
        let r = &self.record;
        let [a, b] = &r.table.arms;
        format!(
            "CalibrationTable(serial={:?}, version {}, alpha {} knots {:.1}..{:.1}°, beta {} knots {:.1}..{:.1}°, residual rms alpha {:.4}° beta {:.4}° of {}+{} samples, measured at {:.1} s, stored at unix {} s)",
            r.serial,
            r.version,
            a.knots.len(),
            a.knots.first().copied().unwrap_or(f64::NAN),
            a.knots.last().copied().unwrap_or(f64::NAN),
            b.knots.len(),
            b.knots.first().copied().unwrap_or(f64::NAN),
            b.knots.last().copied().unwrap_or(f64::NAN),
            r.residual_rms_deg[0],
            r.residual_rms_deg[1],
            r.samples[0],
            r.samples[1],
            r.measured_at_s,
            r.stored_unix_s
        )
    }
}

/// Refuses a path that holds no status database before `StatusDb::open`, which makes a
/// new one where there is none.
fn existing(dir: &Path) -> PyResult<()> {
    let shown = dir.display();
    match std::fs::metadata(dir) {
        Ok(m) if !m.is_dir() => Err(PyNotADirectoryError::new_err(format!(
            "status database {shown}: not a directory (a status database is a directory holding data.mdb)"
        ))),
        Ok(_) if !dir.join("data.mdb").is_file() => Err(PyFileNotFoundError::new_err(format!(
            "status database {shown}: no status database there (no data.mdb)"
        ))),
        Ok(_) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            Err(PyFileNotFoundError::new_err(format!(
                "status database {shown}: does not exist (give the directory of an existing status database)"
            )))
        }
        Err(e) => Err(PyFileNotFoundError::new_err(format!(
            "status database {shown}: {e}"
        ))),
    }
}

/// The gearbox calibration tables of the status database in directory `db`, by serial
/// number (in key order): the newest table of each FPU that has one. A path holding no
/// database raises FileNotFoundError (nothing is created); a database in use by a
/// controller, damaged, or holding a damaged table raises FpsError naming it. Only read
/// (a database of an older version is upgraded, as any controller opening it would).
#[pyfunction]
pub fn calibration_tables<'py>(py: Python<'py>, db: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    existing(&db)?;
    let records = detached(py, "calibration tables", move || {
        StatusDb::open(&db).and_then(|d| d.calibrations())
    })?
    .map_err(|e| FpsError::new_err(e.to_string()))?;
    let out = PyDict::new(py);
    for record in records {
        let serial = record.serial.clone();
        out.set_item(serial, Bound::new(py, CalibrationTable { record })?)?;
    }
    Ok(out)
}
