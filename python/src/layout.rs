//! `Layout`: a PAF layout or the generated grid, with everything planning needs (the
//! controller's `Instrument`): ids, centres, limits as arrays, neighbours, kinematics.

use std::path::PathBuf;
use std::sync::Arc;

use focal_plane::geometry::Point;
use focal_plane::kinematics::{self, ArmAngles, Parity};
use numpy::{PyArray1, PyReadonlyArray1};
use planner::check::verify::angles_of;
use planner::instrument::Instrument;
use planner::model::ranges::Ranges;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::arrays::{pairs, vec1};
use crate::errors::{self, LayoutError};

/// A focal-plane layout: the generated MOONS-like grid or a PAF file, within the travel
/// ranges plans keep to ("driver": the MOONS driver's default safe ranges, or
/// "mechanical": the layout's limits).
#[pyclass(module = "moons_fps", frozen)]
pub struct Layout {
    pub inst: Arc<Instrument>,
}

/// The travel ranges of a name.
pub fn ranges_of(name: &str) -> PyResult<Ranges> {
    name.parse::<Ranges>().map_err(PyValueError::new_err)
}

fn instrument(layout: focal_plane::layout::Layout, ranges: &str) -> PyResult<Layout> {
    let inst = Instrument::with_ranges(layout, ranges_of(ranges)?).map_err(LayoutError::new_err)?;
    Ok(Layout {
        inst: Arc::new(inst),
    })
}

/// A parity of a letter.
pub fn parity_of(s: &str) -> PyResult<Parity> {
    match s {
        "R" | "r" | "right" => Ok(Parity::Right),
        "L" | "l" | "left" => Ok(Parity::Left),
        other => Err(PyValueError::new_err(format!(
            "parity {other:?}: give \"R\" (right-armed) or \"L\" (left-armed)"
        ))),
    }
}

/// The letter of a parity.
pub fn letter(p: Parity) -> &'static str {
    match p {
        Parity::Right => "R",
        Parity::Left => "L",
    }
}

impl Layout {
    /// Layout indices of `fpus` (unit ids), or every unit in order.
    pub fn indices(&self, fpus: Option<PyReadonlyArray1<'_, u32>>) -> PyResult<Vec<usize>> {
        let layout = &self.inst.layout;
        match fpus {
            None => Ok((0..layout.units.len()).collect()),
            Some(ids) => ids.as_array().iter().map(|&id| self.index(id)).collect(),
        }
    }

    /// The layout index of unit `id`.
    pub fn index(&self, id: u32) -> PyResult<usize> {
        self.inst.layout.index_of(id).ok_or_else(|| {
            LayoutError::new_err(format!(
                "FPU {id}: {} has no such unit",
                self.inst.layout.source
            ))
        })
    }

    fn same_length(what: &str, n: usize, m: usize) -> PyResult<()> {
        if n == m {
            Ok(())
        } else {
            Err(PyValueError::new_err(format!(
                "{what}: {m} values for {n} FPUs"
            )))
        }
    }
}

#[pymethods]
impl Layout {
    /// Reads a PAF layout file.
    #[staticmethod]
    #[pyo3(signature = (path, ranges = "driver"))]
    fn read(py: Python<'_>, path: PathBuf, ranges: &str) -> PyResult<Layout> {
        let layout = focal_plane::layout::Layout::read(&path).map_err(|e| errors::paf(py, &e))?;
        instrument(layout, ranges)
    }

    /// The generated MOONS-like grid (1062 FPUs).
    #[staticmethod]
    #[pyo3(signature = (ranges = "driver"))]
    fn generated(ranges: &str) -> PyResult<Layout> {
        instrument(focal_plane::grid::moons_like(), ranges)
    }

    /// The `n` FPUs nearest the field centre (as `fps sim --fpus`).
    fn central(&self, n: usize) -> PyResult<Layout> {
        let part = self.inst.layout.patch(n).map_err(LayoutError::new_err)?;
        let inst = Instrument::with_ranges(part, self.inst.ranges.clone())
            .map_err(LayoutError::new_err)?;
        Ok(Layout {
            inst: Arc::new(inst),
        })
    }

    /// The same layout within other travel ranges ("driver" or "mechanical").
    fn within(&self, ranges: &str) -> PyResult<Layout> {
        let inst = self
            .inst
            .within(ranges_of(ranges)?)
            .map_err(LayoutError::new_err)?;
        Ok(Layout {
            inst: Arc::new(inst),
        })
    }

    /// Where the layout came from: its file, or "generated:moons-like".
    #[getter]
    fn source(&self) -> String {
        self.inst.layout.source.clone()
    }

    /// The travel ranges plans keep to, in words.
    #[getter]
    fn ranges(&self) -> &'static str {
        self.inst.ranges.name()
    }

    fn __len__(&self) -> usize {
        self.inst.layout.units.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Layout({:?}, {} FPUs, within {})",
            self.inst.layout.source,
            self.inst.layout.units.len(),
            self.inst.ranges.name()
        )
    }

    /// Unit ids, in layout order (uint32).
    #[getter]
    fn ids<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        vec1(py, self.inst.layout.units.iter().map(|u| u.id).collect())
    }

    /// Centres (mm), shape (n, 2).
    #[getter]
    fn centres<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let c: Vec<[f64; 2]> = self
            .inst
            .layout
            .units
            .iter()
            .map(|u| [u.centre.x, u.centre.y])
            .collect();
        pairs(py, &c)
    }

    /// Orientations (degrees).
    #[getter]
    fn orientations<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec1(
            py,
            self.inst
                .layout
                .units
                .iter()
                .map(|u| u.orientation)
                .collect(),
        )
    }

    /// Grid columns and rows, shape (n, 2).
    #[getter]
    fn grid_positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let c: Vec<[i32; 2]> = self
            .inst
            .layout
            .units
            .iter()
            .map(|u| [u.column, u.row])
            .collect();
        pairs(py, &c)
    }

    /// Locked (or broken) units: they stay where they are.
    #[getter]
    fn locked<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        vec1(
            py,
            self.inst.layout.units.iter().map(|u| u.locked).collect(),
        )
    }

    /// Alpha limits within the travel ranges (degrees), shape (n, 2).
    #[getter]
    fn alpha_limits<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let l: Vec<[f64; 2]> = self
            .inst
            .geometry
            .arms
            .iter()
            .map(|a| [a.alpha_limits.0, a.alpha_limits.1])
            .collect();
        pairs(py, &l)
    }

    /// Beta limits within the travel ranges (degrees), shape (n, 2).
    #[getter]
    fn beta_limits<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let l: Vec<[f64; 2]> = self
            .inst
            .geometry
            .arms
            .iter()
            .map(|a| [a.beta_limits.0, a.beta_limits.1])
            .collect();
        pairs(py, &l)
    }

    /// The positioner parameters of the layout (PAF `INS.POS.*` keys, without the prefix).
    #[getter]
    fn params(&self) -> std::collections::BTreeMap<String, f64> {
        self.inst.layout.params.all.clone()
    }

    /// Shortest and longest fibre reach from an FPU centre (mm): the patrol annulus.
    #[getter]
    fn reach(&self) -> (f64, f64) {
        (
            self.inst.layout.params.min_reach(),
            self.inst.layout.params.max_reach(),
        )
    }

    /// The layout index of unit `id` (LayoutError if it has none).
    fn index_of(&self, id: u32) -> PyResult<usize> {
        self.index(id)
    }

    /// Ids of the FPUs whose patrol areas reach into unit `id`'s.
    fn neighbours<'py>(&self, py: Python<'py>, id: u32) -> PyResult<Bound<'py, PyArray1<u32>>> {
        let i = self.index(id)?;
        let units = &self.inst.layout.units;
        Ok(vec1(
            py,
            self.inst.neighbours.reach[i]
                .iter()
                .map(|&j| units[j].id)
                .collect(),
        ))
    }

    /// Every neighbouring pair once, as unit ids, shape (m, 2).
    fn neighbour_pairs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let units = &self.inst.layout.units;
        let p: Vec<[u32; 2]> = self
            .inst
            .neighbours
            .pairs()
            .map(|(a, b)| [units[a].id, units[b].id])
            .collect();
        pairs(py, &p)
    }

    /// Fibre positions (mm, shape (n, 2)) of arm angles (conventional degrees), one per
    /// FPU of `fpus` (unit ids; default every FPU in layout order).
    #[pyo3(signature = (alpha, beta, fpus = None))]
    fn forward<'py>(
        &self,
        py: Python<'py>,
        alpha: PyReadonlyArray1<'py, f64>,
        beta: PyReadonlyArray1<'py, f64>,
        fpus: Option<PyReadonlyArray1<'py, u32>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let idx = self.indices(fpus)?;
        let (a, b) = (alpha.as_array(), beta.as_array());
        Layout::same_length("alpha", idx.len(), a.len())?;
        Layout::same_length("beta", idx.len(), b.len())?;
        let arms = &self.inst.geometry.arms;
        let out: Vec<[f64; 2]> = idx
            .iter()
            .zip(a.iter().zip(b.iter()))
            .map(|(&i, (&alpha, &beta))| {
                let p = arms[i].fibre(ArmAngles { alpha, beta });
                [p.x, p.y]
            })
            .collect();
        pairs(py, &out)
    }

    /// Arm angles (conventional degrees, shape (n, 2)) that put each fibre on a point
    /// (mm) with the given parity ("R" or "L"); NaN where the FPU cannot reach it within
    /// its travel ranges.
    #[pyo3(signature = (x, y, parity = "R", fpus = None))]
    fn inverse<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray1<'py, f64>,
        y: PyReadonlyArray1<'py, f64>,
        parity: &str,
        fpus: Option<PyReadonlyArray1<'py, u32>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let parity = parity_of(parity)?;
        let idx = self.indices(fpus)?;
        let (x, y) = (x.as_array(), y.as_array());
        Layout::same_length("x", idx.len(), x.len())?;
        Layout::same_length("y", idx.len(), y.len())?;
        let arms = &self.inst.geometry.arms;
        let out: Vec<[f64; 2]> = idx
            .iter()
            .zip(x.iter().zip(y.iter()))
            .map(|(&i, (&x, &y))| {
                match arms[i]
                    .inverse(Point::new(x, y), parity)
                    .filter(|a| arms[i].within_limits(*a))
                {
                    Some(a) => [a.alpha, a.beta],
                    None => [f64::NAN, f64::NAN],
                }
            })
            .collect();
        pairs(py, &out)
    }

    /// Fibre positions (mm, shape (n, 2)) of step counts (shape (n, 2): alpha, beta; the
    /// datum is [0, 0]).
    #[pyo3(signature = (steps, fpus = None))]
    fn fibres_at<'py>(
        &self,
        py: Python<'py>,
        steps: numpy::PyReadonlyArray2<'py, i32>,
        fpus: Option<PyReadonlyArray1<'py, u32>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let idx = self.indices(fpus)?;
        let s = steps.as_array();
        if s.ncols() != 2 {
            return Err(PyValueError::new_err(format!(
                "steps: shape (n, 2) wanted, not {:?}",
                s.shape()
            )));
        }
        Layout::same_length("steps", idx.len(), s.nrows())?;
        let arms = &self.inst.geometry.arms;
        let out: Vec<[f64; 2]> = idx
            .iter()
            .zip(s.rows())
            .map(|(&i, r)| {
                let p = arms[i].fibre(angles_of([r[0], r[1]]));
                [p.x, p.y]
            })
            .collect();
        pairs(py, &out)
    }
}

/// Conventional degrees of step counts (shape (n, 2): alpha, beta → degrees).
#[pyfunction]
pub fn steps_to_degrees<'py>(
    py: Python<'py>,
    steps: numpy::PyReadonlyArray2<'py, i32>,
) -> PyResult<Bound<'py, PyAny>> {
    let s = steps.as_array();
    if s.ncols() != 2 {
        return Err(PyValueError::new_err(format!(
            "steps: shape (n, 2) wanted, not {:?}",
            s.shape()
        )));
    }
    let out: Vec<[f64; 2]> = s
        .rows()
        .into_iter()
        .map(|r| [kinematics::alpha_deg(r[0]), kinematics::beta_deg(r[1])])
        .collect();
    pairs(py, &out)
}

/// Step counts of conventional degrees (shape (n, 2)), rounded as the planners round.
#[pyfunction]
pub fn degrees_to_steps<'py>(
    py: Python<'py>,
    degrees: numpy::PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let d = degrees.as_array();
    if d.ncols() != 2 {
        return Err(PyValueError::new_err(format!(
            "degrees: shape (n, 2) wanted, not {:?}",
            d.shape()
        )));
    }
    if d.iter().any(|v| !v.is_finite()) {
        return Err(PyValueError::new_err("degrees: NaN or infinite angles"));
    }
    let out: Vec<[i32; 2]> = d
        .rows()
        .into_iter()
        .map(|r| [kinematics::alpha_steps(r[0]), kinematics::beta_steps(r[1])])
        .collect();
    pairs(py, &out)
}
