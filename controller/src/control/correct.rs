//! The final adjustment (seed §4.1, Figure 12): after a blind move the camera measures
//! every fibre, and each FPU further than a threshold from its target makes a small
//! correction move computed from the measurement — if the correction is small enough.
//!
//! The correction works in the controller's own model, so what the model gets wrong (a
//! gearbox error, an FPU centre off its nominal place, a plate grown with temperature)
//! cancels to first order: the fibre is seen `e` from its target, so the FPU is sent to
//! where the model puts its fibre, minus `e`. Corrections above a bound are not made
//! (they mean something else is wrong: lost steps, a wrong pose) and are reported by FPU.
//! A correction is a move like any other: verified, uploaded and executed together, and
//! written to the database before it runs.
//!
//! The way home after corrections: the firmware's REVERSE covers only the last waveform,
//! so [`Controller::return_over`] plays the last one backwards and uploads every earlier
//! one reversed, each verified from where the FPUs then are.

use focal_plane::Point;
use focal_plane::kinematics::{self, ArmAngles, Arms, Parity};
use focal_plane::metrology::Sighting;
use planner::Move;
use planner::problem::steps_of;
use serde::Serialize;

use super::{ControlError, Controller, MoveReport};
use crate::fps::Operation;

/// What a correction is allowed to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorrectionLimits {
    /// A fibre within this of its target is left alone (mm).
    pub threshold_mm: f64,
    /// A fibre further than this from its target is not corrected but reported (mm):
    /// the blind move's error is tens of µm, so hundreds mean another fault.
    pub bound_mm: f64,
}

impl Default for CorrectionLimits {
    fn default() -> Self {
        CorrectionLimits {
            threshold_mm: 0.002,
            bound_mm: 0.25,
        }
    }
}

/// One FPU's correction, or why it got none.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Adjustment {
    /// Within the threshold: nothing to do.
    Within,
    /// Corrected by these steps.
    Corrected([i32; 2]),
    /// Seen further from its target than the bound (mm): left alone.
    TooLarge(f64),
    /// The corrected pose is outside its travel range, or no pose reaches it.
    OutOfReach,
    /// Not seen by the camera, or its sighting fits no pose.
    Unseen,
}

/// What one round of corrections found and did.
#[derive(Debug, Clone, Default, Serialize)]
pub struct CorrectionReport {
    /// Per FPU with a target: its measured distance from the target before the round
    /// (mm) and what was done.
    pub adjustments: Vec<(usize, f64, Adjustment)>,
    /// The correction move, if any FPU needed one, and how it ran.
    #[serde(skip)]
    pub motion: Option<(Move, MoveReport)>,
}

impl CorrectionReport {
    /// FPUs corrected.
    pub fn corrected(&self) -> Vec<usize> {
        self.pick(|a| matches!(a, Adjustment::Corrected(_)))
    }

    /// FPUs whose correction was refused as too large, with their distance (mm).
    pub fn too_large(&self) -> Vec<(usize, f64)> {
        self.adjustments
            .iter()
            .filter_map(|&(f, _, a)| match a {
                Adjustment::TooLarge(d) => Some((f, d)),
                _ => None,
            })
            .collect()
    }

    /// FPUs that could not be corrected for another reason (out of reach, unseen).
    pub fn uncorrectable(&self) -> Vec<usize> {
        self.pick(|a| matches!(a, Adjustment::OutOfReach | Adjustment::Unseen))
    }

    fn pick(&self, p: impl Fn(&Adjustment) -> bool) -> Vec<usize> {
        self.adjustments
            .iter()
            .filter(|(_, _, a)| p(a))
            .map(|&(f, _, _)| f)
            .collect()
    }
}

/// The steps that move a fibre seen at `seen` towards `target`, for an FPU whose counts
/// are `at` (the controller's steps, offsets included), in the model `arms`.
///
/// The model's fibre at `at` moved by `target − seen`, solved for the pose of the same
/// parity; `None` if the model cannot reach that point within `arms`' ranges.
pub fn corrected_steps(arms: &Arms, at: [i32; 2], seen: Point, target: Point) -> Option<[i32; 2]> {
    let now = kinematics::angles_of_steps(at);
    let want = arms.fibre(now) + (target - seen);
    let parity = if now.beta >= 0.0 {
        Parity::Right
    } else {
        Parity::Left
    };
    let pose = arms.inverse(want, parity)?;
    // The alpha solution nearest the present one (a full turn apart are the same point).
    let alpha = [pose.alpha - 360.0, pose.alpha, pose.alpha + 360.0]
        .into_iter()
        .filter(|&a| arms.within_limits(ArmAngles { alpha: a, ..pose }))
        .min_by(|a, b| (a - now.alpha).abs().total_cmp(&(b - now.alpha).abs()))?;
    Some(steps_of(ArmAngles { alpha, ..pose }))
}

impl Controller {
    /// One round of corrections: every FPU with a target in `targets` (by driver id) that
    /// `seen` puts further than the threshold from it, and within the bound, is moved by
    /// the correction; the move is verified and executed like any other (the FPS must be
    /// KNOWN and INITIALISED). Fixed FPUs are left out.
    pub async fn correct(
        &mut self,
        targets: &[Option<Point>],
        seen: &[Option<Sighting>],
        limits: CorrectionLimits,
    ) -> Result<CorrectionReport, ControlError> {
        let mut report = CorrectionReport {
            adjustments: self.adjustments(targets, seen, limits)?,
            motion: None,
        };
        let start = self.positions();
        let mut end = start.clone();
        for &(f, _, a) in &report.adjustments {
            if let Adjustment::Corrected(d) = a {
                end[f] = [start[f][0] + d[0], start[f][1] + d[1]];
            }
        }
        self.journal_corrections(&report);
        if end != start {
            let mv = Move::direct(&start, &end, &self.driver.limits);
            let ran = self.run_move(&mv, Operation::Move, "correction").await?;
            report.motion = Some((mv, ran));
        }
        Ok(report)
    }

    /// What each FPU with a target needs, from the measurement.
    fn adjustments(
        &self,
        targets: &[Option<Point>],
        seen: &[Option<Sighting>],
        limits: CorrectionLimits,
    ) -> Result<Vec<(usize, f64, Adjustment)>, ControlError> {
        let arms = self
            .instrument
            .ranges
            .arms(&self.instrument.layout)
            .map_err(ControlError::Unverified)?;
        let at = self.positions();
        let fixed = self.fixed();
        let mut out = Vec::new();
        for (f, target) in targets.iter().enumerate().take(self.len()) {
            let Some(target) = *target else { continue };
            if fixed[f] {
                continue;
            }
            let Some(fibre) = seen.get(f).copied().flatten().map(|s| s.fibre) else {
                out.push((f, f64::NAN, Adjustment::Unseen));
                continue;
            };
            let off = (fibre - target).norm();
            let a = if off <= limits.threshold_mm {
                Adjustment::Within
            } else if off > limits.bound_mm {
                Adjustment::TooLarge(off)
            } else {
                match corrected_steps(&arms[f], at[f], fibre, target) {
                    Some(s) => Adjustment::Corrected([s[0] - at[f][0], s[1] - at[f][1]]),
                    None => Adjustment::OutOfReach,
                }
            };
            out.push((f, off, a));
        }
        Ok(out)
    }

    fn journal_corrections(&mut self, report: &CorrectionReport) {
        let corrected = report.corrected();
        let large = report.too_large();
        self.note(format!(
            "correction: {} FPUs corrected, {} within the threshold, {} too far to correct{}",
            corrected.len(),
            report
                .adjustments
                .iter()
                .filter(|(_, _, a)| *a == Adjustment::Within)
                .count(),
            large.len(),
            if large.is_empty() {
                String::new()
            } else {
                let fpus: Vec<usize> = large.iter().map(|&(f, _)| f).collect();
                self.layout_ids(&fpus)
            }
        ));
        let unseen = report.uncorrectable();
        if !unseen.is_empty() {
            self.note(format!(
                "correction: {} FPUs unseen or out of reach{}",
                unseen.len(),
                self.layout_ids(&unseen)
            ));
        }
    }

    /// The way home over what was executed: `executed` are the moves since the FPUs left
    /// home, in order (the target move, then every correction); the last is played
    /// backwards by the firmware (REVERSE), every earlier one is uploaded reversed. Each
    /// is verified from where the FPUs are when it starts.
    pub async fn return_over(
        &mut self,
        executed: &[Move],
    ) -> Result<Vec<MoveReport>, ControlError> {
        let mut reports = Vec::new();
        let Some((_, earlier)) = executed.split_last() else {
            return Ok(reports);
        };
        reports.push(self.reverse().await?);
        for mv in earlier.iter().rev() {
            let back = mv.reversed();
            reports.push(self.run_move(&back, Operation::Move, "way home").await?);
        }
        Ok(reports)
    }
}
