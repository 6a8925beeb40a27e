//! `Targets`: a target set for a layout, read from any format the crates read (the MOONS
//! 7-, 6- and 5-column files, our JSON) or generated (STARE, XSWITCH), written as JSON.

use std::path::PathBuf;
use std::sync::Arc;

use focal_plane::conflict::{self, CheckOptions};
use focal_plane::generate;
use focal_plane::kinematics::ArmAngles;
use focal_plane::targets::TargetSet;
use numpy::PyArray1;
use planner::instrument::{DEFAULT_PLATE_SCALE, Instrument};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::arrays::{pairs, vec1};
use crate::conflicts::Conflicts;
use crate::errors::{self, TargetError};
use crate::layout::{Layout, letter};

/// Targets of one field for one layout: which FPU puts its fibre where.
#[pyclass(module = "moons_fps", frozen)]
pub struct Targets {
    pub set: TargetSet,
    pub inst: Arc<Instrument>,
}

fn plate_scale(inst: &Instrument) -> f64 {
    inst.layout
        .params
        .plate_scale
        .unwrap_or(DEFAULT_PLATE_SCALE)
}

fn density_ok(density: f64) -> PyResult<()> {
    if density.is_finite() && density > 0.0 && density <= 100.0 {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!(
            "density {density}: give targets per arcmin², 0 < density ≤ 100"
        )))
    }
}

#[pymethods]
impl Targets {
    /// Reads a target file for `layout`: a MOONS field or test case (7, 6 or 5 columns)
    /// or our JSON; TargetError names the file and line.
    #[staticmethod]
    fn read(py: Python<'_>, path: PathBuf, layout: &Layout) -> PyResult<Targets> {
        let set =
            TargetSet::read(&path, &layout.inst.layout).map_err(|e| errors::target(py, &e))?;
        Ok(Targets {
            set,
            inst: layout.inst.clone(),
        })
    }

    /// Parses our JSON target format (`name` is used in error messages).
    #[staticmethod]
    #[pyo3(signature = (text, layout, name = "<string>"))]
    fn from_json(py: Python<'_>, text: &str, layout: &Layout, name: &str) -> PyResult<Targets> {
        let set = TargetSet::from_json(name, text, &layout.inst.layout)
            .map_err(|e| errors::target(py, &e))?;
        Ok(Targets {
            set,
            inst: layout.inst.clone(),
        })
    }

    /// A generated STARE field: sky targets at `density` per arcmin², parity free.
    #[staticmethod]
    #[pyo3(signature = (layout, density = 5.0, seed = 1))]
    fn stare(layout: &Layout, density: f64, seed: u64) -> PyResult<Targets> {
        density_ok(density)?;
        let inst = &layout.inst;
        Ok(Targets {
            set: generate::stare(&inst.layout, plate_scale(inst), density, seed),
            inst: inst.clone(),
        })
    }

    /// A generated XSWITCH set: objects at `density` per arcmin², each with a sky
    /// position `separation` arcsec away, kept only when two FPUs take the pair.
    #[staticmethod]
    #[pyo3(signature = (layout, density = 2.0, separation = 10.0, seed = 1))]
    fn xswitch(layout: &Layout, density: f64, separation: f64, seed: u64) -> PyResult<Targets> {
        density_ok(density)?;
        if !(separation.is_finite() && separation > 0.0) {
            return Err(PyValueError::new_err(format!(
                "separation {separation}: give a positive distance (arcsec)"
            )));
        }
        let inst = &layout.inst;
        Ok(Targets {
            set: generate::xswitch(&inst.layout, plate_scale(inst), density, separation, seed),
            inst: inst.clone(),
        })
    }

    /// Our JSON format (what `read` and `fps --targets` read back).
    fn to_json(&self) -> String {
        self.set.to_json()
    }

    /// Writes our JSON format to `path`.
    fn write(&self, path: PathBuf) -> PyResult<()> {
        std::fs::write(&path, self.set.to_json())
            .map_err(|e| TargetError::new_err(format!("{}: cannot write: {e}", path.display())))
    }

    /// The layout the set is for.
    #[getter]
    fn layout(&self) -> Layout {
        Layout {
            inst: self.inst.clone(),
        }
    }

    fn __len__(&self) -> usize {
        self.set.targets.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Targets({} targets for {:?})",
            self.set.targets.len(),
            self.set.layout
        )
    }

    /// Unit id of the FPU that takes each target.
    #[getter]
    fn fpus<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        vec1(py, self.set.targets.iter().map(|t| t.fpu).collect())
    }

    /// Target positions (mm), shape (n, 2).
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let p: Vec<[f64; 2]> = self.set.targets.iter().map(|t| [t.x_mm, t.y_mm]).collect();
        pairs(py, &p)
    }

    /// Required parity of each target: "R", "L" or None (free).
    #[getter]
    fn parities(&self) -> Vec<Option<&'static str>> {
        self.set
            .targets
            .iter()
            .map(|t| t.parity.map(letter))
            .collect()
    }

    /// Priorities (1 = highest).
    #[getter]
    fn priorities<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        vec1(py, self.set.targets.iter().map(|t| t.priority).collect())
    }

    /// XSWITCH pair number of each target, -1 where it has none.
    #[getter]
    fn pairs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        vec1(
            py,
            self.set
                .targets
                .iter()
                .map(|t| t.pair.map_or(-1, i64::from))
                .collect(),
        )
    }

    /// The conflict check of the set (within the layout's travel ranges), as planning
    /// runs it: per-FPU verdicts and the overlapping pairs. `free_parities` ignores the
    /// set's parities; `keep_parities` refuses to change a given parity even where the
    /// other one would clear an overlap (planning changes it).
    #[pyo3(signature = (free_parities = false, keep_parities = false))]
    fn check(
        &self,
        py: Python<'_>,
        free_parities: bool,
        keep_parities: bool,
    ) -> PyResult<Conflicts> {
        let inst = self.inst.clone();
        let set = self.set.clone();
        let options = CheckOptions {
            rest: ArmAngles {
                alpha: focal_plane::kinematics::alpha_deg(0),
                beta: focal_plane::kinematics::beta_deg(0),
            },
            free_all_parities: free_parities,
            free_in_conflict: !keep_parities,
        };
        let report = crate::guard::detached(py, "conflict check", move || {
            conflict::check_arms(
                &inst.layout,
                &inst.geometry.arms,
                &inst.zones,
                &inst.neighbours,
                &set,
                options,
            )
        })?;
        Ok(Conflicts {
            report,
            inst: self.inst.clone(),
        })
    }
}
