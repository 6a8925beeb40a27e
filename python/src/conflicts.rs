//! `Conflicts`: the conflict check's verdict on every FPU, and the overlapping pairs.

use std::sync::Arc;

use focal_plane::conflict::{ConflictReport, Verdict};
use numpy::PyArray1;
use planner::instrument::Instrument;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{pairs, vec1};
use crate::layout::letter;

/// What the conflict check says about each FPU of the layout (in layout order).
#[pyclass(module = "moons_fps", frozen)]
pub struct Conflicts {
    pub report: ConflictReport,
    pub inst: Arc<Instrument>,
}

fn kind(v: &Verdict) -> &'static str {
    match v {
        Verdict::Unassigned => "unassigned",
        Verdict::Unreachable => "unreachable",
        Verdict::Clear { .. } => "clear",
        Verdict::Conflict { .. } => "conflict",
    }
}

#[pymethods]
impl Conflicts {
    /// FPUs on target with no overlap.
    #[getter]
    fn clear(&self) -> usize {
        self.report.clear()
    }

    /// FPUs on target overlapping a neighbour.
    #[getter]
    fn in_conflict(&self) -> usize {
        self.report.in_conflict()
    }

    /// FPUs whose target is beyond reach.
    #[getter]
    fn unreachable(&self) -> usize {
        self.report.unreachable()
    }

    /// Unit ids, in layout order (the order of every array here).
    #[getter]
    fn ids<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        vec1(py, self.inst.layout.units.iter().map(|u| u.id).collect())
    }

    /// Verdict of each FPU: "unassigned", "unreachable", "clear" or "conflict".
    #[getter]
    fn verdicts(&self) -> Vec<&'static str> {
        self.report.verdicts.iter().map(kind).collect()
    }

    /// Chosen parity of each FPU on target ("R" / "L"), None otherwise.
    #[getter]
    fn parities(&self) -> Vec<Option<&'static str>> {
        self.report
            .verdicts
            .iter()
            .map(|v| match v {
                Verdict::Clear { parity, .. } | Verdict::Conflict { parity, .. } => {
                    Some(letter(*parity))
                }
                _ => None,
            })
            .collect()
    }

    /// Angles on target (degrees), shape (n, 2); NaN for FPUs not on a target.
    #[getter]
    fn angles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let a: Vec<[f64; 2]> = self
            .report
            .verdicts
            .iter()
            .map(|v| match v {
                Verdict::Clear { angles, .. } | Verdict::Conflict { angles, .. } => {
                    [angles.alpha, angles.beta]
                }
                _ => [f64::NAN, f64::NAN],
            })
            .collect();
        pairs(py, &a)
    }

    /// Nearest like-zone distance to a neighbour (mm) of clear FPUs; NaN otherwise.
    #[getter]
    fn clearance<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec1(
            py,
            self.report
                .verdicts
                .iter()
                .map(|v| match v {
                    Verdict::Clear { clearance, .. } => *clearance,
                    _ => f64::NAN,
                })
                .collect(),
        )
    }

    /// Overlapping pairs (unit ids), shape (m, 2).
    #[getter]
    fn pairs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let p: Vec<[u32; 2]> = self.report.pairs.iter().map(|p| [p.a, p.b]).collect();
        pairs(py, &p)
    }

    /// The verdict of unit `id` as a dict (verdict, parity, alpha, beta, clearance, with).
    fn verdict<'py>(&self, py: Python<'py>, id: u32) -> PyResult<Bound<'py, PyDict>> {
        let i = self.inst.layout.index_of(id).ok_or_else(|| {
            crate::errors::LayoutError::new_err(format!(
                "FPU {id}: {} has no such unit",
                self.inst.layout.source
            ))
        })?;
        let v = &self.report.verdicts[i];
        let d = PyDict::new(py);
        d.set_item("fpu", id)?;
        d.set_item("verdict", kind(v))?;
        match v {
            Verdict::Clear {
                parity,
                angles,
                clearance,
            } => {
                d.set_item("parity", letter(*parity))?;
                d.set_item("alpha", angles.alpha)?;
                d.set_item("beta", angles.beta)?;
                d.set_item("clearance", *clearance)?;
            }
            Verdict::Conflict {
                parity,
                angles,
                with,
            } => {
                d.set_item("parity", letter(*parity))?;
                d.set_item("alpha", angles.alpha)?;
                d.set_item("beta", angles.beta)?;
                d.set_item("with", with.clone())?;
            }
            _ => {}
        }
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "Conflicts({} clear, {} in conflict, {} unreachable, {} pairs)",
            self.report.clear(),
            self.report.in_conflict(),
            self.report.unreachable(),
            self.report.pairs.len()
        )
    }
}
