//! Gearbox calibration tables (seed §5.2; issue 30 part 2): every working FPU's arm
//! error curve measured with the metrology camera, fitted and stored in the status
//! database, and used to turn targets into the step counts to command.
//!
//! The measurement is safe by construction: every move is a calibration move
//! ([`Controller::calibrate`]): all movers turn by the same steps from the same start,
//! which cannot collide (seed §2.1), and each goes through the verification gate as any
//! motion does. From the datum (CAN CALIBRATE, every mover at `[0, 0]`):
//!
//! 1. one exposure at the datum (a sample of both arms);
//! 2. beta, alpha at its datum: up from the low end of the beta range to the high end in
//!    [`TablePlan::stops`] stops, then (by default, [`TablePlan::both_ways`]) down again
//!    through the same stops, so each stop is seen approached from both sides and the
//!    backlash averages out; then back to the datum;
//! 3. alpha likewise, beta at its datum.
//!
//! The sweep keeps [`TablePlan::margin_deg`] inside the narrowest travel range of the
//! movers (the instrument's ranges: the driver's safe ranges by default,
//! `planner::model::ranges`). At each stop [`TablePlan::exposures`] exposures are taken;
//! each sighting is turned into arm angles by [`pose::resolve`] with the counts as the
//! belief, and the swept arm's measured angle against its nominal angle (the counts) is
//! a sample. The camera's sightings do **not** go through [`Controller::measure_with`]:
//! they would "correct" the counts by the very gearbox error being measured.
//!
//! Each arm's table has [`TablePlan::knots`] knots over the swept range (flat beyond) and
//! is fitted by [`calibration::fit`]; the tables are stored as the next version of each
//! serial's ([`crate::db::StatusDb::put_calibration`]).
//!
//! A failure part way (a move refused or failed, the camera silent) returns the error
//! with the FPUs where they are: nothing is stored, and the caller recovers as after any
//! failed calibration move.

use std::sync::Arc;

use focal_plane::kinematics::{self, ArmAngles, Arms};
use focal_plane::metrology::Sighting;
use focal_plane::metrology::pose::{self, Believed, Solution};
use planner::instrument::Instrument;
use planner::model::calibration::{self, ArmTable, FpuCalibration};
use serde::Serialize;

use super::{ControlError, Controller};
use crate::db::{StatusDb, TOLERANCE_DEG};
use crate::fps::Operation;
use crate::metrology::{Camera, CameraError};

/// How to measure the tables.
#[derive(Debug, Clone, PartialEq)]
pub struct TablePlan {
    /// Stops per arm over its range (at least 2).
    pub stops: usize,
    /// Exposures per stop (at least 1).
    pub exposures: usize,
    /// Knots per arm's table (at least 2; default: as many as stops).
    pub knots: usize,
    /// Kept inside the narrowest travel range of the movers, at each end (deg).
    pub margin_deg: f64,
    /// Sweep each arm back down through the same stops (each stop approached from both
    /// sides: the backlash averages out of the table).
    pub both_ways: bool,
    /// Sweeps of each arm (at least 1; each up, and down with [`TablePlan::both_ways`]).
    /// A move's random error persists over the short moves between stops, so one sweep
    /// bends the table by it; more sweeps average it down.
    pub passes: usize,
    /// When the tables are measured, on the caller's clock (seconds, virtual or wall):
    /// stored with them.
    pub at_s: f64,
}

impl Default for TablePlan {
    fn default() -> TablePlan {
        TablePlan {
            stops: 12,
            exposures: 2,
            knots: 12,
            margin_deg: 1.0,
            both_ways: true,
            passes: 2,
            at_s: 0.0,
        }
    }
}

/// One FPU's new table.
#[derive(Debug, Clone, Serialize)]
pub struct FpuTable {
    /// Driver id.
    pub fpu: usize,
    /// The version stored.
    pub version: u64,
    /// The fit's rms residual per arm (deg).
    pub residual_rms_deg: [f64; 2],
    /// Samples per arm.
    pub samples: [usize; 2],
    /// Largest |error| of each arm's table (deg).
    pub max_error_deg: [f64; 2],
}

/// What [`Controller::calibrate_tables`] did.
#[derive(Debug, Clone, Default, Serialize)]
pub struct TableReport {
    /// FPUs given a new table.
    pub tables: Vec<FpuTable>,
    /// Movers left without a table: too few sightings resolved to one pose (unseen,
    /// ambiguous, unexplained) — fewer than 2 per arm.
    pub unmeasured: Vec<usize>,
    /// FPUs that did not take part (fixed, held, silent, without a serial number).
    pub left_out: Vec<usize>,
    /// Calibration moves made.
    pub moves: usize,
    /// Exposures taken.
    pub exposures: usize,
    /// Sightings that did not resolve to one pose (not samples).
    pub unresolved: usize,
    /// The nominal ranges swept (deg): alpha, beta.
    pub swept_deg: [(f64, f64); 2],
}

/// `instrument` with every FPU's newest calibration table of `db` (by serial number;
/// `serials` in driver order, empty for a silent FPU): the planners turn targets into
/// counts with them and the verifier judges "reached" with them. Unchanged without any
/// table.
pub fn with_stored_tables(
    instrument: Arc<Instrument>,
    db: &StatusDb,
    serials: &[String],
) -> Result<Arc<Instrument>, ControlError> {
    let mut tables = Vec::with_capacity(serials.len());
    for s in serials {
        let t = if s.is_empty() {
            None
        } else {
            db.get_calibration(s)?.map(|r| r.table)
        };
        tables.push(t);
    }
    if tables.iter().all(Option::is_none) && instrument.calibrated() == 0 {
        return Ok(instrument);
    }
    let with = instrument
        .with_tables(tables)
        .map_err(ControlError::Ranges)?;
    Ok(Arc::new(with))
}

impl Controller {
    /// Measures, fits and stores every working FPU's gearbox calibration table (see the
    /// module docs), from and back to the datum by calibration moves.
    pub async fn calibrate_tables(
        &mut self,
        camera: &mut impl Camera,
        plan: &TablePlan,
    ) -> Result<TableReport, ControlError> {
        self.admit(Operation::Calibrate)?;
        let n = self.len();
        let fixed = self.fixed();
        let movers: Vec<usize> = (0..n)
            .filter(|&f| !fixed[f] && self.answers(f) && !self.serials[f].is_empty())
            .collect();
        let mut report = TableReport {
            left_out: (0..n).filter(|f| !movers.contains(f)).collect(),
            ..TableReport::default()
        };
        if movers.is_empty() {
            return Err(ControlError::Unverified(
                "calibration tables: no FPU can move".into(),
            ));
        }
        let at = self.positions();
        if let Some(&f) = movers.iter().find(|&&f| at[f] != [0, 0]) {
            return Err(ControlError::Unverified(format!(
                "calibration tables start at the datum: {} is at {:?} steps (datum the grid first)",
                self.name(f),
                at[f]
            )));
        }
        let stops = plan.stops.max(2);
        // The narrowest travel of the movers, less the margin, as steps of each arm.
        let margin = kinematics::turn_steps(plan.margin_deg, plan.margin_deg);
        let travel = self.instrument.geometry.travel.clone();
        let range = |arm: usize| {
            let lo = movers.iter().map(|&f| travel[f][arm][0]).max().unwrap_or(0) + margin[arm];
            let hi = movers.iter().map(|&f| travel[f][arm][1]).min().unwrap_or(0) - margin[arm];
            (lo.min(0), hi.max(0))
        };
        let deg = [
            kinematics::alpha_deg as fn(i32) -> f64,
            kinematics::beta_deg,
        ];
        let mut samples: Vec<[Vec<(f64, f64)>; 2]> = vec![[Vec::new(), Vec::new()]; n];
        self.note(format!(
            "calibration tables: {} FPUs, {stops} stops per arm, {} exposures per stop",
            movers.len(),
            plan.exposures.max(1)
        ));
        // The datum's exposures belong to beta's sweep: alpha holds still from the datum
        // to the end of it (beta comes back to its datum by a move of its own, with an
        // error of its own, before alpha's sweep).
        let mut sweep: Vec<Vec<Seen>> = vec![Vec::new(); n];
        self.expose_stop(camera, plan, &movers, &mut sweep, &mut report)
            .await?;
        for arm in [1, 0] {
            let (lo, hi) = range(arm);
            report.swept_deg[arm] = (deg[arm](lo), deg[arm](hi));
            let mut path: Vec<i32> = (0..stops)
                .map(|k| lo + ((hi - lo) as f64 * k as f64 / (stops - 1) as f64).round() as i32)
                .collect();
            if plan.both_ways {
                let down: Vec<i32> = path.iter().rev().skip(1).copied().collect();
                path.extend(down);
            }
            let one = path.clone();
            for _ in 1..plan.passes.max(1) {
                path.extend(one.iter().skip(1));
            }
            let mut now = 0;
            for &stop in &path {
                self.step_arm(arm, stop - now, &mut report).await?;
                now = stop;
                self.expose_stop(camera, plan, &movers, &mut sweep, &mut report)
                    .await?;
            }
            self.step_arm(arm, -now, &mut report).await?;
            let mechanical = kinematics::Arms::of_layout(&self.instrument.layout);
            for &f in &movers {
                let seen = std::mem::take(&mut sweep[f]);
                let (found, unresolved) = sweep_samples(&mechanical[f], arm, &seen);
                samples[f][arm] = found;
                report.unresolved += unresolved;
            }
        }
        // Fit and store.
        for &f in &movers {
            let s = &samples[f];
            if s[0].len() < 2 || s[1].len() < 2 {
                report.unmeasured.push(f);
                continue;
            }
            let mut fitted = Vec::new();
            for (arm, arm_samples) in s.iter().enumerate() {
                let (lo, hi) = report.swept_deg[arm];
                let knots = ArmTable::knots_over(lo, hi, plan.knots.max(2));
                fitted.push(calibration::fit(arm_samples, &knots));
            }
            let (beta, rb) = fitted.pop().expect("two arms");
            let (alpha, ra) = fitted.pop().expect("two arms");
            let table = FpuCalibration {
                arms: [alpha, beta],
            };
            let counts = [s[0].len(), s[1].len()];
            let record =
                self.db
                    .put_calibration(&self.serials[f], &table, [ra, rb], counts, plan.at_s)?;
            report.tables.push(FpuTable {
                fpu: f,
                version: record.version,
                residual_rms_deg: [ra, rb],
                samples: counts,
                max_error_deg: [table.arms[0].max_abs(), table.arms[1].max_abs()],
            });
        }
        for t in &report.tables {
            self.log_health(t.fpu, &format!("calibration table v{} stored", t.version))?;
        }
        self.use_stored_tables()?;
        let worst = |arm: usize| {
            report
                .tables
                .iter()
                .map(|t| t.residual_rms_deg[arm])
                .fold(0.0, f64::max)
        };
        self.note(format!(
            "calibration tables: {} stored, {} unmeasured, {} left out; {} moves, {} exposures; worst residual alpha {:.4}°, beta {:.4}°",
            report.tables.len(),
            report.unmeasured.len(),
            report.left_out.len(),
            report.moves,
            report.exposures,
            worst(0),
            worst(1)
        ));
        Ok(report)
    }

    /// Every FPU's newest calibration table (driver order; `None` for an FPU without
    /// one, or without a serial number), read from the status database: what was stored
    /// before this session or by [`Controller::calibrate_tables`] in it.
    pub fn calibration_tables(&self) -> Result<Vec<Option<FpuCalibration>>, ControlError> {
        self.serials
            .iter()
            .map(|s| {
                if s.is_empty() {
                    return Ok(None);
                }
                Ok(self.db.get_calibration(s)?.map(|r| r.table))
            })
            .collect()
    }

    /// Takes the status database's newest tables into the controller's instrument (see
    /// [`with_stored_tables`]); returns how many FPUs have one.
    pub fn use_stored_tables(&mut self) -> Result<usize, ControlError> {
        let inst = with_stored_tables(self.instrument.clone(), &self.db, &self.serials)?;
        self.instrument = inst;
        Ok(self.instrument.calibrated())
    }

    /// One calibration move of arm `arm` by `delta` steps (nothing for 0).
    async fn step_arm(
        &mut self,
        arm: usize,
        delta: i32,
        report: &mut TableReport,
    ) -> Result<(), ControlError> {
        if delta == 0 {
            return Ok(());
        }
        let mut d = [0, 0];
        d[arm] = delta;
        self.calibrate(d).await?;
        report.moves += 1;
        Ok(())
    }

    /// The exposures of one stop: each mover's counts and sighting, added to `sweep`.
    async fn expose_stop(
        &mut self,
        camera: &mut impl Camera,
        plan: &TablePlan,
        movers: &[usize],
        sweep: &mut [Vec<Seen>],
        report: &mut TableReport,
    ) -> Result<(), ControlError> {
        let at = self.positions();
        for _ in 0..plan.exposures.max(1) {
            let seen: Vec<Option<Sighting>> =
                camera.measure().await.map_err(ControlError::Camera)?;
            report.exposures += 1;
            if seen.len() != self.len() {
                return Err(ControlError::Camera(CameraError(format!(
                    "it sees {} FPUs, the grid has {}",
                    seen.len(),
                    self.len()
                ))));
            }
            for &f in movers {
                match seen[f] {
                    Some(sighting) => sweep[f].push(Seen {
                        nominal: kinematics::angles_of_steps(at[f]),
                        sighting,
                    }),
                    None => report.unresolved += 1,
                }
            }
        }
        Ok(())
    }
}

/// One exposure of one FPU in a sweep: the angles its counts name, what the camera saw.
#[derive(Debug, Clone, Copy)]
struct Seen {
    nominal: ArmAngles,
    sighting: Sighting,
}

/// The samples `(nominal, measured)` of arm `arm` of one FPU's sweep, and how many of its
/// sightings did not resolve to one pose.
///
/// The other arm holds still through the sweep, so its true angle is one value for
/// every exposure: it is taken as the mean of the poses solved freely, and each sighting
/// is then solved for the swept arm alone with the other held there. Solving both arms
/// of every sighting freely would let the camera's noise on the held arm leak into the
/// swept one (with beta folded, alpha's fibre is 9 mm from the centre and its metrology
/// target under 1 mm: a free solution of alpha scatters by ~0.06°, the held one by
/// ~0.025° per exposure).
fn sweep_samples(arms: &Arms, arm: usize, seen: &[Seen]) -> (Vec<(f64, f64)>, usize) {
    let mut resolved: Vec<(Seen, ArmAngles)> = Vec::with_capacity(seen.len());
    for s in seen {
        if let Solution::Unique(a) = pose::resolve(
            arms,
            &s.sighting,
            Some(Believed::at(s.nominal)),
            TOLERANCE_DEG,
        ) {
            resolved.push((*s, a));
        }
    }
    let unresolved = seen.len() - resolved.len();
    if resolved.is_empty() {
        return (Vec::new(), unresolved);
    }
    let held = 1 - arm;
    let held_deg =
        resolved.iter().map(|(_, a)| arm_of(*a, held)).sum::<f64>() / resolved.len() as f64;
    let samples = resolved
        .iter()
        .map(|(s, a)| {
            let mut start = *a;
            set_arm(&mut start, held, held_deg);
            let solved = solve_arm(arms, start, arm, &s.sighting);
            (arm_of(s.nominal, arm), arm_of(solved, arm))
        })
        .collect();
    (samples, unresolved)
}

/// Arm `arm`'s angle (0 alpha, 1 beta).
fn arm_of(a: ArmAngles, arm: usize) -> f64 {
    if arm == 0 { a.alpha } else { a.beta }
}

fn set_arm(a: &mut ArmAngles, arm: usize, deg: f64) {
    if arm == 0 {
        a.alpha = deg;
    } else {
        a.beta = deg;
    }
}

/// `start` with arm `arm` moved to where the sighting's points fit best, the other arm
/// held: a few Gauss–Newton steps on the fibre's and the metrology target's distances.
fn solve_arm(arms: &Arms, start: ArmAngles, arm: usize, s: &Sighting) -> ArmAngles {
    let residual = |a: ArmAngles| {
        let f = arms.fibre(a) - s.fibre;
        let mut r = vec![f.x, f.y];
        if let Some(t) = s.target {
            let d = arms.metrology_target(a) - t;
            r.extend([d.x, d.y]);
        }
        r
    };
    let h = 1e-4;
    let mut a = start;
    for _ in 0..6 {
        let r = residual(a);
        let mut b = a;
        set_arm(&mut b, arm, arm_of(a, arm) + h);
        let rb = residual(b);
        let (mut jj, mut jr) = (0.0, 0.0);
        for (x, y) in r.iter().zip(&rb) {
            let j = (y - x) / h;
            jj += j * j;
            jr += j * x;
        }
        if jj < 1e-18 {
            break;
        }
        let next = arm_of(a, arm) - jr / jj;
        set_arm(&mut a, arm, next);
    }
    a
}
