//! The instrument as the controller sees it: a layout with everything planning and
//! verification need, built once, and the planners by name.

use std::path::Path;

use crate::check::verify::Verifier;
use crate::model::calibration::{self, FpuCalibration};
use crate::model::ranges::Ranges;
use crate::model::rules::Limits;
use crate::planners::dnf::{self, DnfOptions};
use crate::planners::engine::Geometry;
use crate::planners::scrooge::{self, ScroogeOptions};
use crate::problem::{DATUM, Goal, Rejected, Why};
use crate::{Plan, Problem};
use focal_plane::generate;
use focal_plane::kinematics::Parity;
use focal_plane::layout::Layout;
use focal_plane::neighbours::Neighbours;
use focal_plane::targets::TargetSet;
use focal_plane::zones::ZoneSet;

/// The plate scale of the generated default (arcsec/mm, the MOONS value).
pub const DEFAULT_PLATE_SCALE: f64 = 1.718;

/// The largest positioning margin an instrument takes (mm): beyond it neighbours' targets
/// conflict nearly everywhere.
pub const MAX_MARGIN_MM: f64 = 1.0;

/// Which planner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Planner {
    /// Backward greedy / Markov chain (seed §3.3).
    Scrooge,
    /// Navigation function with tiptoe (seed §3.1–3.2).
    Dnf,
}

impl std::str::FromStr for Planner {
    type Err = String;
    fn from_str(s: &str) -> Result<Planner, String> {
        match s {
            "scrooge" => Ok(Planner::Scrooge),
            "dnf" => Ok(Planner::Dnf),
            other => Err(format!("unknown planner `{other}` (scrooge or dnf)")),
        }
    }
}

impl std::fmt::Display for Planner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Planner::Scrooge => "scrooge",
            Planner::Dnf => "dnf",
        })
    }
}

/// A layout with everything planning and verification need.
pub struct Instrument {
    /// The layout.
    pub layout: Layout,
    /// Its zones.
    pub zones: ZoneSet,
    /// Its neighbour graph.
    pub neighbours: Neighbours,
    /// The planners' geometry.
    pub geometry: Geometry,
    /// The independent verifier.
    pub verifier: Verifier,
    /// The travel ranges plans and verification keep to.
    pub ranges: Ranges,
    /// Padding (mm) the planners, the conflict check and the verifier add to every zone on
    /// top of the layout's SAFETY: room for the blind move's positioning error, so that arms
    /// that land off their commanded poses still keep the layout's tolerance (the simulated
    /// world judges contact on the layout's own padding). 0 plans to the layout.
    pub margin_mm: f64,
    /// Gearbox calibration tables (layout order; empty: none): [`Instrument::problem_at`]
    /// turns targets into the counts that truly put the fibres there, and the verifier
    /// judges "reached" with them.
    pub tables: Vec<Option<FpuCalibration>>,
}

impl Instrument {
    /// The generated MOONS-like grid, or the PAF layout at `path`, within the driver's
    /// default safe ranges.
    pub fn load(path: Option<&Path>) -> Result<Instrument, String> {
        Instrument::load_with(path, Ranges::Driver)
    }

    /// Like [`Instrument::load`], within `ranges`.
    pub fn load_with(path: Option<&Path>, ranges: Ranges) -> Result<Instrument, String> {
        let layout = match path {
            None => focal_plane::grid::moons_like(),
            Some(p) => Layout::read(p).map_err(|e| format!("{}: {e}", p.display()))?,
        };
        Instrument::with_ranges(layout, ranges)
    }

    /// For a layout, within the driver's default safe ranges.
    pub fn of(layout: Layout) -> Result<Instrument, String> {
        Instrument::with_ranges(layout, Ranges::Driver)
    }

    /// For a layout, within `ranges`.
    pub fn with_ranges(layout: Layout, ranges: Ranges) -> Result<Instrument, String> {
        Instrument::build(layout, ranges, 0.0, Vec::new())
    }

    /// The same instrument keeping `margin_mm` more between zones than the layout asks
    /// (see [`Instrument::margin_mm`]).
    pub fn with_margin(&self, margin_mm: f64) -> Result<Instrument, String> {
        Instrument::build(
            self.layout.clone(),
            self.ranges.clone(),
            margin_mm,
            self.tables.clone(),
        )
    }

    /// The same instrument with the FPUs' gearbox calibration `tables` (layout order,
    /// `None` for an FPU without one; see [`Instrument::tables`]). More tables than FPUs
    /// is an error.
    pub fn with_tables(&self, tables: Vec<Option<FpuCalibration>>) -> Result<Instrument, String> {
        if tables.len() > self.layout.units.len() {
            return Err(format!(
                "{} calibration tables for a layout of {} FPUs",
                tables.len(),
                self.layout.units.len()
            ));
        }
        Instrument::build(
            self.layout.clone(),
            self.ranges.clone(),
            self.margin_mm,
            tables,
        )
    }

    /// How many FPUs have a calibration table.
    pub fn calibrated(&self) -> usize {
        self.tables.iter().flatten().count()
    }

    fn build(
        layout: Layout,
        ranges: Ranges,
        margin_mm: f64,
        tables: Vec<Option<FpuCalibration>>,
    ) -> Result<Instrument, String> {
        if !(0.0..=MAX_MARGIN_MM).contains(&margin_mm) {
            return Err(format!(
                "a positioning margin of {margin_mm} mm: give 0 to {MAX_MARGIN_MM} mm"
            ));
        }
        // Everything the planners derive is built from the layout with the wider padding;
        // the layout itself stays as it is (the simulated world is built from it).
        let mut padded = layout.clone();
        padded.params.safety += margin_mm;
        let zones =
            ZoneSet::from_params(&padded.params).map_err(|e| format!("{}: {e}", layout.source))?;
        let arms = ranges
            .arms(&layout)
            .map_err(|e| format!("{}: {e}", layout.source))?;
        Ok(Instrument {
            neighbours: Neighbours::of(&padded),
            geometry: Geometry::new(&padded, arms.clone(), zones.clone(), Limits::default())
                .with_tables(tables.clone()),
            verifier: Verifier::new(&padded, arms, zones.exact(), Limits::default())
                .with_tables(tables.clone()),
            zones,
            layout,
            ranges,
            margin_mm,
            tables,
        })
    }

    /// The same instrument within other ranges (e.g. the status database's per-FPU
    /// limits).
    pub fn within(&self, ranges: Ranges) -> Result<Instrument, String> {
        Instrument::build(
            self.layout.clone(),
            ranges,
            self.margin_mm,
            self.tables.clone(),
        )
    }

    /// The target file at `path` (MOONS text forms or our JSON), or a generated STARE
    /// field of `density` targets per arcmin².
    pub fn targets(
        &self,
        path: Option<&Path>,
        density: f64,
        seed: u64,
    ) -> Result<TargetSet, String> {
        match path {
            Some(p) => TargetSet::read(p, &self.layout).map_err(|e| e.to_string()),
            None => {
                let scale = self
                    .layout
                    .params
                    .plate_scale
                    .unwrap_or(DEFAULT_PLATE_SCALE);
                Ok(generate::stare(&self.layout, scale, density, seed))
            }
        }
    }

    /// The problem of moving every FPU from the datum to `set` (FPUs the layout marks
    /// locked stay where they are).
    pub fn problem(&self, set: &TargetSet) -> Problem {
        let n = self.layout.units.len();
        let fixed: Vec<bool> = self.layout.units.iter().map(|u| u.locked).collect();
        self.problem_at(set, &vec![DATUM; n], &fixed)
    }

    /// The problem of moving every FPU from `start` (steps) to `set`; `fixed` FPUs are
    /// obstacles that stay. With calibration tables, each target's counts are those that
    /// truly put the fibre there, inside the ranges plans keep to (a target the ranges
    /// keep further than the tolerance from it is out of reach).
    pub fn problem_at(&self, set: &TargetSet, start: &[[i32; 2]], fixed: &[bool]) -> Problem {
        let fixed: Vec<usize> = (0..fixed.len()).filter(|&i| fixed[i]).collect();
        let mut problem = Problem::from_targets(
            &self.layout,
            &self.geometry.arms,
            &self.zones,
            &self.neighbours,
            set,
            start.to_vec(),
            &fixed,
        );
        if self.calibrated() > 0 {
            self.calibrate_goals(&mut problem);
        }
        problem
    }

    /// Turns `problem`'s targets into the counts that truly put the fibres there (the
    /// tables', [`calibration::counts_reaching`]: the chosen elbow parity first, the
    /// other if the limits keep the first further than the layout's tolerance). A target
    /// neither parity reaches is out of reach: it is dropped (the FPU stays), as the
    /// conflict check drops one beyond the limits.
    fn calibrate_goals(&self, problem: &mut Problem) {
        let tolerance = self.verifier.tolerance_mm();
        for i in 0..problem.goals.len() {
            let Goal::Target { steps, point } = problem.goals[i] else {
                continue;
            };
            let Some(table) = self.tables.get(i).and_then(Option::as_ref) else {
                continue;
            };
            let chosen = if crate::check::verify::angles_of(steps).beta < 0.0 {
                Parity::Left
            } else {
                Parity::Right
            };
            let arms = &self.geometry.arms[i];
            match calibration::counts_reaching(arms, table, point, chosen, tolerance) {
                Some(steps) => problem.goals[i] = Goal::Target { steps, point },
                None => {
                    problem.goals[i] = Goal::Stay;
                    problem.rejected[i] = Some(Why::OutOfReach);
                }
            }
        }
    }

    /// Plans and verifies.
    pub fn plan(&self, problem: &Problem, planner: Planner, seed: u64) -> Result<Plan, Rejected> {
        match planner {
            Planner::Scrooge => scrooge::plan(
                &self.geometry,
                problem,
                &self.verifier,
                &ScroogeOptions {
                    seed,
                    ..ScroogeOptions::default()
                },
            ),
            Planner::Dnf => dnf::plan(
                &self.geometry,
                problem,
                &self.verifier,
                &DnfOptions::default(),
            ),
        }
    }
}
