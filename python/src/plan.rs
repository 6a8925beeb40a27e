//! `plan()` and `Plan`: a target set planned by Scrooge or DNF and verified (as `fps
//! plan` does), with every FPU's outcome, the waveforms and fibre tracks as arrays.

use std::path::PathBuf;
use std::sync::Arc;

use focal_plane::targets::TargetSet;
use numpy::PyArray1;
use planner::check::pathfile::Outcome;
use planner::check::verify::angles_of;
use planner::instrument::{Instrument, Planner};
use planner::planners::dnf;
use planner::planners::scrooge;
use planner::problem::Rejected;
use planner::{Plan as Planned, Problem};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{pairs, shaped, vec1};
use crate::errors::{PathFileError, TargetError};
use crate::guard::detached;
use crate::layout::Layout;
use crate::options::{self, Options};
use crate::pathfile::PathFile;
use crate::targets::Targets;
use crate::verification::Verification;

/// A planned and verified move of every FPU of a layout to a target set.
#[pyclass(module = "moons_fps", frozen)]
pub struct Plan {
    inst: Arc<Instrument>,
    set: TargetSet,
    problem: Problem,
    plan: Planned,
    planner: Planner,
    seed: u64,
}

/// The colour of every outcome in the `fps` pictures, for `moons_fps.plot`.
pub fn outcome_colours(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    for o in Outcome::ALL {
        d.set_item(o.word(), fps_app::report::colour(o))?;
    }
    Ok(d)
}

/// Plans `targets` (on their layout) with `planner` ("scrooge" or "dnf") and verifies
/// the move independently; the GIL is released meanwhile. `options` sets planner
/// options by name (ScroogeOptions / DnfOptions fields). Raises PlanRejected if the
/// move fails verification, TargetError if no FPU can take any target.
#[pyfunction]
#[pyo3(signature = (targets, planner = "scrooge", seed = 1, options = None))]
pub fn plan(
    py: Python<'_>,
    targets: &Targets,
    planner: &str,
    seed: u64,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<Plan> {
    let planner: Planner = planner.parse().map_err(PyValueError::new_err)?;
    let options = options::parse(planner, seed, options)?;
    let inst = targets.inst.clone();
    let set = targets.set.clone();
    fps_app::observe::nothing_to_move(&inst, &set)
        .map_err(|e| TargetError::new_err(e.to_string()))?;
    let work = {
        let inst = inst.clone();
        let set = set.clone();
        move || -> (Problem, Result<Planned, Rejected>) {
            let problem = inst.problem(&set);
            let result = match &options {
                Options::Scrooge(o) => scrooge::plan(&inst.geometry, &problem, &inst.verifier, o),
                Options::Dnf(o) => dnf::plan(&inst.geometry, &problem, &inst.verifier, o),
            };
            (problem, result)
        }
    };
    let (problem, result) = detached(py, "planning", work)?;
    match result {
        Ok(plan) => Ok(Plan {
            inst,
            set,
            problem,
            plan,
            planner,
            seed,
        }),
        // A rejected plan keeps only the verifier's report, not the move.
        Err(r) => Err(Verification {
            report: *r.report,
            inst,
            segments: 0,
        }
        .rejected(py)),
    }
}

impl Plan {
    fn n(&self) -> usize {
        self.inst.layout.units.len()
    }

    fn ends(&self) -> Vec<[i32; 2]> {
        self.problem
            .start
            .iter()
            .zip(&self.plan.mv.waveforms)
            .map(|(s, w)| {
                w.iter()
                    .fold(*s, |at, step| [at[0] + step[0], at[1] + step[1]])
            })
            .collect()
    }
}

#[pymethods]
impl Plan {
    /// "scrooge" or "dnf".
    #[getter]
    fn planner(&self) -> String {
        self.planner.to_string()
    }

    /// The seed planned with.
    #[getter]
    fn seed(&self) -> u64 {
        self.seed
    }

    /// The layout planned for.
    #[getter]
    fn layout(&self) -> Layout {
        Layout {
            inst: self.inst.clone(),
        }
    }

    /// Segments of the move (125 ms each).
    #[getter]
    fn segments(&self) -> usize {
        self.plan.mv.segments()
    }

    /// FPUs that end on their targets.
    #[getter]
    fn reached(&self) -> usize {
        self.plan.reached()
    }

    /// FPUs given a target to plan for (after the conflict check).
    #[getter]
    fn planned(&self) -> usize {
        self.problem.assigned()
    }

    /// Targets in the set.
    #[getter]
    fn targets(&self) -> usize {
        self.set.targets.len()
    }

    /// Targets dropped before planning: in conflict, and beyond reach.
    #[getter]
    fn dropped(&self) -> (usize, usize) {
        fps_app::report::dropped(&self.problem)
    }

    /// XSWITCH pairs with both fibres on target and all pairs, or None without pairs.
    #[getter]
    fn pairs(&self) -> Option<(usize, usize)> {
        self.plan.pairs(&self.inst.layout, &self.set)
    }

    /// Seconds spent planning (waveforms included).
    #[getter]
    fn planning_s(&self) -> f64 {
        self.plan.planning.as_secs_f64()
    }

    /// Seconds spent in the independent verification.
    #[getter]
    fn verification_s(&self) -> f64 {
        self.plan.verification.as_secs_f64()
    }

    /// Unit ids, in layout order (the order of every per-FPU array).
    #[getter]
    fn ids<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        vec1(py, self.inst.layout.units.iter().map(|u| u.id).collect())
    }

    /// Outcome of each FPU: "reached", "stopped", "not_assigned", "unreachable", "fixed".
    #[getter]
    fn outcomes(&self) -> Vec<&'static str> {
        self.plan.results.iter().map(|r| r.outcome.word()).collect()
    }

    /// Why each FPU does not end on a target, in words (None when it does).
    #[getter]
    fn why(&self) -> Vec<Option<String>> {
        (0..self.n())
            .map(|i| self.plan.why(&self.inst.layout, &self.problem, i))
            .collect()
    }

    /// The target each FPU was given (mm), shape (n, 2); NaN without one.
    #[getter]
    fn target_positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let t: Vec<[f64; 2]> = (0..self.n())
            .map(|i| {
                self.problem
                    .target(i)
                    .map_or([f64::NAN, f64::NAN], |p| [p.x, p.y])
            })
            .collect();
        pairs(py, &t)
    }

    /// Step counts at the start, shape (n, 2).
    #[getter]
    fn start_steps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        pairs(py, &self.problem.start)
    }

    /// Step counts at the end, shape (n, 2).
    #[getter]
    fn end_steps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        pairs(py, &self.ends())
    }

    /// Signed alpha/beta steps of every segment, shape (n, segments, 2), int32.
    #[getter]
    fn waveforms<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let s = self.plan.mv.segments();
        let flat: Vec<i32> = self
            .plan
            .mv
            .waveforms
            .iter()
            .flat_map(|w| w.iter().flatten().copied())
            .collect();
        shaped(py, flat, [self.n(), s, 2])
    }

    /// Every fibre's position (mm) at the start and after each segment, shape
    /// (n, segments + 1, 2): the tracks `moons_fps.plot` draws.
    fn trajectories<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let s = self.plan.mv.segments();
        let mut flat = Vec::with_capacity(self.n() * (s + 1) * 2);
        for (i, w) in self.plan.mv.waveforms.iter().enumerate() {
            let arms = &self.inst.geometry.arms[i];
            let mut at = self.problem.start[i];
            let p = arms.fibre(angles_of(at));
            flat.extend([p.x, p.y]);
            for step in w {
                at = [at[0] + step[0], at[1] + step[1]];
                let p = arms.fibre(angles_of(at));
                flat.extend([p.x, p.y]);
            }
        }
        shaped(py, flat, [self.n(), s + 1, 2])
    }

    /// Runs the independent verification again (exact contact test, limits, motor
    /// rules, outcome labels), without the GIL.
    fn verify(&self, py: Python<'_>) -> PyResult<Verification> {
        let claims = self.to_path_file_inner().claims(&self.inst.layout);
        let inst = self.inst.clone();
        let start = self.problem.start.clone();
        let mv = self.plan.mv.clone();
        let segments = mv.segments();
        let report = detached(py, "verification", move || {
            inst.verifier.verify_claims(&start, &mv, &claims)
        })?;
        Ok(Verification {
            report,
            inst: self.inst.clone(),
            segments,
        })
    }

    /// The path file of this plan (what `fps plan` writes).
    fn path_file(&self) -> PathFile {
        PathFile {
            file: self.to_path_file_inner(),
        }
    }

    /// Writes the path file to `path`.
    fn write(&self, path: PathBuf) -> PyResult<()> {
        std::fs::write(&path, self.to_path_file_inner().to_json())
            .map_err(|e| PathFileError::new_err(format!("{}: cannot write: {e}", path.display())))
    }

    /// An SVG picture (as `fps plan --svg` and `fps observe` draw): "focal-plane" (every
    /// FPU at its end, coloured by outcome) or "paths" (the fibre tracks).
    #[pyo3(signature = (kind = "focal-plane"))]
    fn svg(&self, kind: &str) -> PyResult<String> {
        let title =
            fps_app::report::plan_title(&self.inst, &self.problem, &self.plan, self.planner);
        match kind {
            "focal-plane" => Ok(fps_app::report::focal_plane_svg(
                &self.inst,
                &self.problem,
                &self.plan,
                &title,
            )),
            "paths" => Ok(fps_app::report::paths_svg(
                &self.inst,
                &self.problem,
                &self.plan,
                &title,
            )),
            other => Err(PyValueError::new_err(format!(
                "svg kind {other:?}: \"focal-plane\" or \"paths\""
            ))),
        }
    }

    /// The figures `fps plan` prints: a dict (`moons_fps._summary.PlanSummary`) whose
    /// `str` is the sentence.
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let d = PyDict::new(py);
        let (conflict, beyond) = fps_app::report::dropped(&self.problem);
        d.set_item("planner", self.planner.to_string())?;
        d.set_item("seed", self.seed)?;
        d.set_item("layout", self.inst.layout.source.clone())?;
        d.set_item("fpus", self.n())?;
        d.set_item("targets", self.set.targets.len())?;
        d.set_item("conflicts", conflict)?;
        d.set_item("beyond_reach", beyond)?;
        d.set_item("planned", self.problem.assigned())?;
        d.set_item("reached", self.plan.reached())?;
        let (both, pairs) = self
            .plan
            .pairs(&self.inst.layout, &self.set)
            .unwrap_or((0, 0));
        d.set_item("pairs", pairs)?;
        d.set_item("pairs_reached", both)?;
        d.set_item("segments", self.plan.mv.segments())?;
        d.set_item("planning_s", self.plan.planning.as_secs_f64())?;
        d.set_item("verification_s", self.plan.verification.as_secs_f64())?;
        d.set_item("verified", self.plan.report.ok())?;
        py.import("moons_fps._summary")?
            .getattr("PlanSummary")?
            .call1((d,))
    }

    fn __repr__(&self) -> String {
        format!(
            "Plan({}: {} of {} planned FPUs on target, {} segments)",
            self.planner,
            self.plan.reached(),
            self.problem.assigned(),
            self.plan.mv.segments()
        )
    }
}

impl Plan {
    fn to_path_file_inner(&self) -> planner::check::pathfile::PathFile {
        self.plan
            .to_path_file(&self.inst.layout, &self.problem, &self.inst.layout.source)
    }
}
