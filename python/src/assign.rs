//! `Assignment` and the columns form of `moons_fps.assign()`: a catalogue handed over as
//! columns (numpy arrays, lists of text) or a CSV path, turned into the catalogue's
//! objects with the checks `fps assign` makes (`fps_app::assign::catalogue`), assigned
//! by `fps_app::assign::assign` with the GIL released. The Python side
//! (`moons_fps/_assign.py`) turns DataFrames, astropy Tables and FITS files into columns.

use std::collections::{HashMap, HashSet};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use focal_plane::targets::TargetSet;
use fps_app::assign::catalogue::{self, CatalogueError, Column, Kind, Object};
use fps_app::assign::projection::{FieldCentre, Offset};
use fps_app::assign::report::Report;
use fps_app::assign::{self, Mode, Options, Row};
use numpy::{PyReadonlyArray1, PyUntypedArray, PyUntypedArrayMethods};
use planner::instrument::{DEFAULT_PLATE_SCALE, Instrument};
use pyo3::exceptions::{PyImportError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors;
use crate::guard::detached;
use crate::layout::Layout;
use crate::targets::Targets;

/// What one catalogue object is, for the assignment table.
struct Info {
    priority: u32,
    kind: Kind,
}

/// A catalogue assigned to the FPUs of a layout (`moons_fps.assign`).
#[pyclass(module = "moons_fps", frozen)]
pub struct Assignment {
    inst: Arc<Instrument>,
    set: TargetSet,
    rows: Vec<Row>,
    report: Report,
    headline: String,
    mode: Mode,
    objects: usize,
    info: HashMap<String, Info>,
    excluded: usize,
    excluded_on_plate: Vec<String>,
}

/// A catalogue error as a ValueError with the message `fps assign` prints, and its
/// `file`, `line`, `row` and `column` as attributes.
fn catalogue_error(py: Python<'_>, e: &CatalogueError) -> PyErr {
    errors::with_attrs::<PyValueError>(py, e.to_string(), |v| {
        v.setattr("file", &e.file)?;
        v.setattr("line", e.line)?;
        v.setattr("row", e.row)?;
        v.setattr("column", e.column.as_deref())
    })
}

/// One column from Python: int64 and float64 arrays as numbers, a list of str as text.
/// An array that is not aligned (as numpy may unpickle one, out of a Dask message) is
/// copied first.
fn column(name: &str, v: &Bound<'_, PyAny>) -> PyResult<Column> {
    let aligned;
    let v = match v.cast::<PyUntypedArray>() {
        Ok(a) if !a.is_aligned() => {
            aligned = v.call_method0("copy")?;
            &aligned
        }
        _ => v,
    };
    if let Ok(a) = v.extract::<PyReadonlyArray1<'_, i64>>() {
        return Ok(Column::Integer(
            a.as_array().iter().map(|&x| i128::from(x)).collect(),
        ));
    }
    if let Ok(a) = v.extract::<PyReadonlyArray1<'_, f64>>() {
        return Ok(Column::Number(a.as_array().to_vec()));
    }
    if let Ok(l) = v.cast::<PyList>() {
        let mut out = Vec::with_capacity(l.len());
        for x in l.iter() {
            out.push(x.extract::<String>().map_err(|_| {
                PyTypeError::new_err(format!(
                    "column `{name}`: a list of str, an int64 or a float64 array"
                ))
            })?);
        }
        return Ok(Column::Text(out));
    }
    Err(PyTypeError::new_err(format!(
        "column `{name}`: give a list of str, an int64 or a float64 array"
    )))
}

fn mode_of(mode: &str, offset: Option<(f64, f64)>) -> PyResult<Mode> {
    match (mode.to_lowercase().as_str(), offset) {
        ("stare", None) => Ok(Mode::Stare),
        ("stare", Some(_)) => Err(PyValueError::new_err(
            "offset is for mode=\"xswitch\" (STARE takes one fibre per object)",
        )),
        ("xswitch", Some((arcsec, pa_deg))) => {
            if !(arcsec > 0.0 && arcsec <= 600.0) {
                return Err(PyValueError::new_err(format!(
                    "offset {arcsec}″: give a length above 0 and at most 600″"
                )));
            }
            if !pa_deg.is_finite() {
                return Err(PyValueError::new_err(format!(
                    "offset position angle {pa_deg}: give degrees"
                )));
            }
            Ok(Mode::Xswitch(Offset { arcsec, pa_deg }))
        }
        ("xswitch", None) => Err(PyValueError::new_err(
            "mode=\"xswitch\" needs the nod: offset=ARCSEC or (ARCSEC, PA_DEG)",
        )),
        (other, _) => Err(PyValueError::new_err(format!(
            "mode {other:?}: \"stare\" or \"xswitch\""
        ))),
    }
}

fn field_of(field: Option<(f64, f64, f64)>) -> PyResult<Option<FieldCentre>> {
    let Some((ra_deg, dec_deg, pa_deg)) = field else {
        return Ok(None);
    };
    if !(ra_deg.is_finite() && pa_deg.is_finite() && (-90.0..=90.0).contains(&dec_deg)) {
        return Err(PyValueError::new_err(format!(
            "field ({ra_deg}, {dec_deg}, {pa_deg}): give RA, Dec within −90..90° and PA, in degrees"
        )));
    }
    Ok(Some(FieldCentre {
        ra_deg,
        dec_deg,
        pa_deg,
    }))
}

fn at_least_zero(what: &str, v: f64, unit: &str) -> PyResult<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!(
            "{what} {v}: give {unit} ≥ 0"
        )))
    }
}

/// The catalogue's objects, checked as `fps assign` checks them: from columns, or with
/// `names` None from the CSV or FITS file `source`.
fn objects_of(
    py: Python<'_>,
    source: &str,
    names: Option<Vec<String>>,
    columns: Option<&Bound<'_, PyDict>>,
) -> PyResult<Vec<Object>> {
    Ok(match names {
        None => catalogue::read(&PathBuf::from(source)).map_err(|e| catalogue_error(py, &e))?,
        Some(names) => {
            let mut given: HashMap<String, Column> = HashMap::new();
            if let Some(d) = columns {
                for (k, v) in d.iter() {
                    let k: String = k.extract()?;
                    let c = column(&k, &v)?;
                    given.insert(k.to_lowercase(), c);
                }
            }
            catalogue::from_columns(
                source,
                &names,
                |c| {
                    let name = names[c].to_lowercase();
                    given
                        .remove(&name)
                        .ok_or_else(|| (None, format!("column `{name}` was not handed over")))
                },
                0,
            )
            .map_err(|e| catalogue_error(py, &e))?
        }
    })
}

/// The ids of a catalogue (as `_assign_columns` takes it), checked: what the survey
/// counts visits by.
#[pyfunction]
#[pyo3(name = "_catalogue_ids")]
pub fn catalogue_ids(
    py: Python<'_>,
    source: String,
    names: Option<Vec<String>>,
    columns: Option<&Bound<'_, PyDict>>,
) -> PyResult<Vec<(String, bool)>> {
    Ok(objects_of(py, &source, names, columns)?
        .into_iter()
        .map(|o| (o.id, o.kind == Kind::Science))
        .collect())
}

/// Assigns a catalogue given as columns (`names`: every column's name; `columns`: the
/// used ones by lower-case name) or, with `names` None, the CSV file `source`.
#[pyfunction]
#[pyo3(name = "_assign_columns")]
#[allow(clippy::too_many_arguments)]
pub fn assign_columns(
    py: Python<'_>,
    source: String,
    names: Option<Vec<String>>,
    columns: Option<&Bound<'_, PyDict>>,
    layout: Option<&Layout>,
    mode: &str,
    offset: Option<(f64, f64)>,
    sky: usize,
    sky_clear: f64,
    field: Option<(f64, f64, f64)>,
    plate_scale: Option<f64>,
    seed: u64,
    plan: bool,
    rounds: usize,
    budget: f64,
    passes: usize,
    margin_um: f64,
    exclude: Option<Vec<String>>,
) -> PyResult<Assignment> {
    let mode = mode_of(mode, offset)?;
    let field = field_of(field)?;
    at_least_zero("budget", budget, "seconds")?;
    at_least_zero("sky_clear", sky_clear, "arcsec")?;
    at_least_zero("margin_um", margin_um, "µm")?;
    if rounds == 0 {
        return Err(PyValueError::new_err("rounds: at least 1"));
    }
    let objects = objects_of(py, &source, names, columns)?;
    if field.is_none() && objects.iter().any(Object::is_sky_position) {
        return Err(PyValueError::new_err(format!(
            "{source}: the catalogue gives sky positions (ra_deg, dec_deg): give the field centre, field=(RA, DEC) or (RA, DEC, PA)"
        )));
    }
    let base = match layout {
        Some(l) => l.inst.clone(),
        None => Arc::new(
            Instrument::of(focal_plane::grid::moons_like()).map_err(PyValueError::new_err)?,
        ),
    };
    if sky > base.layout.units.len() {
        return Err(PyValueError::new_err(format!(
            "sky {sky}: the layout has {} FPUs",
            base.layout.units.len()
        )));
    }
    let plate_scale = match plate_scale {
        Some(s) if s.is_finite() && s > 0.0 => s,
        Some(s) => {
            return Err(PyValueError::new_err(format!(
                "plate_scale {s}: give arcsec/mm above 0"
            )));
        }
        None => base
            .layout
            .params
            .plate_scale
            .unwrap_or(DEFAULT_PLATE_SCALE),
    };
    let options = Options {
        sky,
        sky_clear_arcsec: sky_clear,
        field,
        plate_scale,
        seed,
        plan,
        rounds,
        budget: Duration::try_from_secs_f64(budget)
            .map_err(|_| PyValueError::new_err(format!("budget {budget}: too long")))?,
        passes: passes.max(1),
        ..Options::new(mode)
    };
    let excluded: HashSet<String> = exclude.unwrap_or_default().into_iter().collect();
    let n_objects = objects.len();
    let (done, offered): (Vec<Object>, Vec<Object>) =
        objects.into_iter().partition(|o| excluded.contains(&o.id));
    let n_done = done.len();
    let info: HashMap<String, Info> = offered
        .iter()
        .map(|o| {
            (
                o.id.clone(),
                Info {
                    priority: o.priority,
                    kind: o.kind,
                },
            )
        })
        .collect();
    let work = move || -> Result<_, String> {
        let inst = Arc::new(base.with_margin(margin_um / 1000.0)?);
        let result = assign::assign(&inst, &offered, &options)?;
        let (placed, _) = assign::project(&inst, &done, &options)?;
        let done_on_plate: Vec<String> = placed.iter().map(|p| done[p.index].id.clone()).collect();
        Ok((inst, result, done_on_plate))
    };
    let (inst, result, excluded_on_plate) =
        detached(py, "assignment", work)?.map_err(PyValueError::new_err)?;
    let headline = assign::report::headline(
        &source,
        n_objects,
        result.set.targets.len(),
        inst.layout.units.len(),
        mode,
    );
    Ok(Assignment {
        inst,
        set: result.set,
        rows: result.rows,
        report: result.report,
        headline,
        mode,
        objects: n_objects,
        info,
        excluded: n_done,
        excluded_on_plate,
    })
}

fn pandas<'py>(py: Python<'py>, what: &str) -> PyResult<Bound<'py, PyModule>> {
    py.import("pandas").map_err(|e| {
        if e.is_instance_of::<PyImportError>(py) {
            PyImportError::new_err(format!(
                "Assignment.{what} is a pandas DataFrame: install pandas (`pip install pandas`, or the package's `survey` extra)"
            ))
        } else {
            e
        }
    })
}

fn frame<'py>(
    py: Python<'py>,
    what: &str,
    data: Bound<'py, PyDict>,
    columns: &[&str],
) -> PyResult<Bound<'py, PyAny>> {
    let kwargs = PyDict::new(py);
    kwargs.set_item("columns", columns.to_vec())?;
    pandas(py, what)?.call_method("DataFrame", (data,), Some(&kwargs))
}

impl Assignment {
    /// Fibres an object needs on target to be observed.
    fn fibres(&self) -> usize {
        match self.mode {
            Mode::Stare => 1,
            Mode::Xswitch(_) => 2,
        }
    }
}

#[pymethods]
impl Assignment {
    /// The target set (as `fps assign --out` writes it), for the layout with the margin
    /// the assignment kept: `moons_fps.plan(assignment.targets)` plans it.
    #[getter]
    fn targets(&self) -> Targets {
        Targets {
            set: self.set.clone(),
            inst: self.inst.clone(),
        }
    }

    /// The layout assigned for.
    #[getter]
    fn layout(&self) -> Layout {
        Layout {
            inst: self.inst.clone(),
        }
    }

    /// "stare" or "xswitch".
    #[getter]
    fn mode(&self) -> &'static str {
        match self.mode {
            Mode::Stare => "stare",
            Mode::Xswitch(_) => "xswitch",
        }
    }

    /// What `fps assign` prints: the line naming the catalogue, objects read, targets and
    /// mode, then the report by priority and for the plate.
    #[getter]
    fn report(&self) -> String {
        format!("{}\n{}", self.headline, self.report)
    }

    /// The report's rows as a pandas DataFrame, highest priority first: priority,
    /// offered, on_plate, reachable, assigned, lost_to_conflict, lost_to_planning,
    /// on_target (the last two missing, <NA>, when not planned).
    fn by_priority<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let cols = [
            "priority",
            "offered",
            "on_plate",
            "reachable",
            "assigned",
            "lost_to_conflict",
            "lost_to_planning",
            "on_target",
        ];
        let c = &self.report.classes;
        let planned = self.report.planned;
        let d = PyDict::new(py);
        let ints =
            |f: fn(&assign::report::ClassRow) -> usize| -> Vec<usize> { c.iter().map(f).collect() };
        d.set_item("priority", c.iter().map(|r| r.priority).collect::<Vec<_>>())?;
        d.set_item("offered", ints(|r| r.offered))?;
        d.set_item("on_plate", ints(|r| r.on_plate))?;
        d.set_item("reachable", ints(|r| r.reachable))?;
        d.set_item("assigned", ints(|r| r.assigned))?;
        d.set_item("lost_to_conflict", ints(|r| r.lost_to_conflict))?;
        let unplanned = |v: Vec<usize>| -> Vec<Option<usize>> {
            v.into_iter().map(|x| planned.then_some(x)).collect()
        };
        d.set_item("lost_to_planning", unplanned(ints(|r| r.lost_to_planning)))?;
        d.set_item("on_target", unplanned(ints(|r| r.on_target)))?;
        let df = frame(py, "by_priority()", d, &cols)?;
        let types = PyDict::new(py);
        for k in &cols {
            types.set_item(*k, "Int64")?;
        }
        df.call_method1("astype", (types,))
    }

    /// What each FPU with a target takes, as a pandas DataFrame in layout order: object
    /// (the catalogue id; `sky` or `parked` for positions the assignment chose), fpu,
    /// role (science, or object and nod for an XSWITCH pair; sky; parked), kind (science,
    /// sky, parked), priority (<NA> for positions chosen), pair (the XSWITCH pair number
    /// in the target set, -1 for none), on_target (as planned; not planned: kept by the
    /// conflict check), x_mm, y_mm.
    #[getter]
    fn assignment<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let cols = [
            "object",
            "fpu",
            "role",
            "kind",
            "priority",
            "pair",
            "on_target",
            "x_mm",
            "y_mm",
        ];
        let by_fpu: HashMap<u32, &focal_plane::targets::Target> =
            self.set.targets.iter().map(|t| (t.fpu, t)).collect();
        let d = PyDict::new(py);
        let r = &self.rows;
        d.set_item(
            "object",
            r.iter().map(|x| x.object.clone()).collect::<Vec<_>>(),
        )?;
        d.set_item("fpu", r.iter().map(|x| x.fpu).collect::<Vec<_>>())?;
        d.set_item("role", r.iter().map(|x| x.role).collect::<Vec<_>>())?;
        let info = |x: &Row| match x.role {
            "science" | "object" | "nod" => self.info.get(&x.object),
            _ => None,
        };
        d.set_item(
            "kind",
            r.iter()
                .map(|x| match (x.role, info(x).map(|i| i.kind)) {
                    ("parked", _) => "parked",
                    ("sky", _) | (_, Some(Kind::Sky)) => "sky",
                    _ => "science",
                })
                .collect::<Vec<_>>(),
        )?;
        d.set_item(
            "priority",
            r.iter()
                .map(|x| info(x).map(|i| i.priority))
                .collect::<Vec<_>>(),
        )?;
        let target = |x: &Row| by_fpu.get(&x.fpu).copied();
        d.set_item(
            "pair",
            r.iter()
                .map(|x| target(x).and_then(|t| t.pair).map_or(-1, i64::from))
                .collect::<Vec<_>>(),
        )?;
        d.set_item(
            "on_target",
            r.iter().map(|x| x.on_target).collect::<Vec<_>>(),
        )?;
        d.set_item(
            "x_mm",
            r.iter()
                .map(|x| target(x).map_or(f64::NAN, |t| t.x_mm))
                .collect::<Vec<_>>(),
        )?;
        d.set_item(
            "y_mm",
            r.iter()
                .map(|x| target(x).map_or(f64::NAN, |t| t.y_mm))
                .collect::<Vec<_>>(),
        )?;
        let df = frame(py, "assignment", d, &cols)?;
        let types = PyDict::new(py);
        types.set_item("priority", "Int64")?;
        df.call_method1("astype", (types,))
    }

    /// Ids of the science objects observed: every fibre on target (STARE one, XSWITCH
    /// the object's and the nod's), in catalogue order of their first FPU.
    #[getter]
    fn observed(&self) -> Vec<String> {
        let mut count: HashMap<&str, (usize, usize)> = HashMap::new();
        let mut order = Vec::new();
        for r in &self.rows {
            if !matches!(r.role, "science" | "object" | "nod") {
                continue;
            }
            let e = count.entry(&r.object).or_insert_with(|| {
                order.push(r.object.as_str());
                (0, 0)
            });
            e.0 += 1;
            e.1 += usize::from(r.on_target);
        }
        let need = self.fibres();
        order
            .into_iter()
            .filter(|id| count[id] == (need, need))
            .map(str::to_string)
            .collect()
    }

    /// Ids given in `exclude` that fall on the plate (not offered: already observed).
    #[getter]
    fn excluded_on_plate(&self) -> Vec<String> {
        self.excluded_on_plate.clone()
    }

    /// The report's figures for the plate as a dict: objects (read), excluded, fpus,
    /// fpus_in_reach, on_science, on_sky, parked, pairs_complete, pairs_assigned,
    /// sky_asked, sky_placed, check_drops, planned, rounds, best_round, reoffered,
    /// assign_s, plan_s, top_fraction (the highest class on target over reachable).
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let r = &self.report;
        let d = PyDict::new(py);
        d.set_item("objects", self.objects)?;
        d.set_item("excluded", self.excluded)?;
        d.set_item("targets", self.set.targets.len())?;
        d.set_item("fpus", r.fpus)?;
        d.set_item("fpus_in_reach", r.fpus_in_reach)?;
        d.set_item("on_science", r.on_science)?;
        d.set_item("on_sky", r.on_sky)?;
        d.set_item("parked", r.parked)?;
        d.set_item("pairs_complete", r.pairs_complete)?;
        d.set_item("pairs_assigned", r.pairs_assigned)?;
        d.set_item("sky_asked", r.sky.0)?;
        d.set_item("sky_placed", r.sky.1)?;
        d.set_item("check_drops", r.check_drops)?;
        d.set_item("planned", r.planned)?;
        d.set_item("rounds", r.rounds.0)?;
        d.set_item("best_round", r.rounds.1)?;
        d.set_item("reoffered", r.rounds.2)?;
        d.set_item("assign_s", r.assign_time.as_secs_f64())?;
        d.set_item("plan_s", r.plan_time.as_secs_f64())?;
        d.set_item("top_fraction", r.top_fraction())?;
        Ok(d)
    }

    fn __len__(&self) -> usize {
        self.set.targets.len()
    }

    fn __str__(&self) -> String {
        self.report()
    }

    fn __repr__(&self) -> String {
        let r = &self.report;
        let mut s = format!(
            "Assignment({}: {} objects, {} targets for {} FPUs",
            self.mode.describe(),
            self.objects,
            self.set.targets.len(),
            r.fpus
        );
        if r.planned {
            s.push_str(&format!(", {} on science targets", r.on_science));
        } else {
            s.push_str(", not planned");
        }
        if r.pairs_assigned > 0 {
            s.push_str(&format!(
                ", {} of {} pairs complete",
                r.pairs_complete, r.pairs_assigned
            ));
        }
        s.push(')');
        s
    }
}
