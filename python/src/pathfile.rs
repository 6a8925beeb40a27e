//! `PathFile`: the versioned JSON record of a planned move, read, written and verified
//! independently (as `fps verify` does).

use std::path::PathBuf;

use numpy::PyArray1;
use planner::check::pathfile::PathFile as File;
use planner::instrument::Instrument;
use pyo3::prelude::*;

use crate::arrays::{pairs, shaped, vec1};
use crate::errors::{LayoutError, PathFileError};
use crate::guard::detached;
use crate::layout::{Layout, ranges_of};
use crate::verification::Verification;

/// A path file: every FPU's start, target, outcome and waveform.
#[pyclass(module = "moons_fps", frozen)]
pub struct PathFile {
    pub file: File,
}

#[pymethods]
impl PathFile {
    /// Reads a path file; PathFileError names the file and what is wrong.
    #[staticmethod]
    fn read(path: PathBuf) -> PyResult<PathFile> {
        let text = std::fs::read_to_string(&path)
            .map_err(|e| PathFileError::new_err(format!("{}: cannot read: {e}", path.display())))?;
        let file = File::from_json(&text)
            .map_err(|e| PathFileError::new_err(format!("{}: {e}", path.display())))?;
        Ok(PathFile { file })
    }

    /// Parses a path file's text (`name` is used in error messages).
    #[staticmethod]
    #[pyo3(signature = (text, name = "<string>"))]
    fn from_json(text: &str, name: &str) -> PyResult<PathFile> {
        let file =
            File::from_json(text).map_err(|e| PathFileError::new_err(format!("{name}: {e}")))?;
        Ok(PathFile { file })
    }

    /// The JSON text.
    fn to_json(&self) -> String {
        self.file.to_json()
    }

    /// Writes the file to `path`.
    fn write(&self, path: PathBuf) -> PyResult<()> {
        std::fs::write(&path, self.file.to_json())
            .map_err(|e| PathFileError::new_err(format!("{}: cannot write: {e}", path.display())))
    }

    /// The layout the file was planned for (its source).
    #[getter]
    fn layout(&self) -> String {
        self.file.layout.clone()
    }

    /// Segment duration (ms).
    #[getter]
    fn segment_ms(&self) -> f64 {
        self.file.segment_ms
    }

    /// Segments of the move.
    #[getter]
    fn segments(&self) -> usize {
        self.file.fpus.first().map_or(0, |f| f.segments.len())
    }

    fn __len__(&self) -> usize {
        self.file.fpus.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "PathFile({} FPUs, {} segments, for {:?})",
            self.file.fpus.len(),
            self.segments(),
            self.file.layout
        )
    }

    /// Unit ids, in file order.
    #[getter]
    fn ids<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        vec1(py, self.file.fpus.iter().map(|f| f.fpu).collect())
    }

    /// Outcome of each FPU.
    #[getter]
    fn outcomes(&self) -> Vec<&'static str> {
        self.file.fpus.iter().map(|f| f.outcome.word()).collect()
    }

    /// Why each FPU does not end on its target (None when it does).
    #[getter]
    fn why(&self) -> Vec<Option<String>> {
        self.file.fpus.iter().map(|f| f.why.clone()).collect()
    }

    /// Targets (mm), shape (n, 2); NaN without one.
    #[getter]
    fn target_positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let t: Vec<[f64; 2]> = self
            .file
            .fpus
            .iter()
            .map(|f| f.target.map_or([f64::NAN, f64::NAN], |t| [t.x_mm, t.y_mm]))
            .collect();
        pairs(py, &t)
    }

    /// Step counts at the start, shape (n, 2).
    #[getter]
    fn start_steps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let s: Vec<[i32; 2]> = self.file.fpus.iter().map(|f| f.start_steps).collect();
        pairs(py, &s)
    }

    /// Signed alpha/beta steps of every segment, shape (n, segments, 2).
    #[getter]
    fn waveforms<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let s = self.segments();
        if let Some(f) = self.file.fpus.iter().find(|f| f.segments.len() != s) {
            return Err(PathFileError::new_err(format!(
                "FPU {}: {} segments, the first FPU has {s}",
                f.fpu,
                f.segments.len()
            )));
        }
        let flat: Vec<i32> = self
            .file
            .fpus
            .iter()
            .flat_map(|f| f.segments.iter().flatten().copied())
            .collect();
        shaped(py, flat, [self.file.fpus.len(), s, 2])
    }

    /// Verifies the file independently (as `fps verify`): against `layout` (default: the
    /// layout the file names, the generated grid or a layout file at that path) within
    /// `ranges` ("driver" or "mechanical"; with a Layout, its own ranges).
    #[pyo3(signature = (layout = None, ranges = None))]
    fn verify(
        &self,
        py: Python<'_>,
        layout: Option<&Layout>,
        ranges: Option<&str>,
    ) -> PyResult<Verification> {
        let inst = match (layout, ranges) {
            (Some(l), None) => l.inst.clone(),
            (Some(l), Some(r)) => {
                std::sync::Arc::new(l.inst.within(ranges_of(r)?).map_err(LayoutError::new_err)?)
            }
            (None, r) => {
                let (layout, _said) = fps_app::report::pathclaims::named_layout(&self.file)
                    .map_err(PathFileError::new_err)?;
                let ranges = ranges_of(r.unwrap_or("driver"))?;
                std::sync::Arc::new(
                    Instrument::with_ranges(layout, ranges).map_err(LayoutError::new_err)?,
                )
            }
        };
        fps_app::report::pathclaims::check(&self.file, &inst.layout)
            .map_err(PathFileError::new_err)?;
        let (start, mv) = self
            .file
            .to_move(&inst.layout)
            .map_err(|e| PathFileError::new_err(e.to_string()))?;
        let claims = self.file.claims(&inst.layout);
        let segments = mv.segments();
        let verifier = inst.clone();
        let report = detached(py, "verification", move || {
            verifier.verifier.verify_claims(&start, &mv, &claims)
        })?;
        Ok(Verification {
            report,
            inst,
            segments,
        })
    }
}
