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
//! Backlash: gears driven one way and then the other lose their backlash in between, so
//! a correction against the direction the arm last turned would land short by it. Such
//! an arm overshoots by [`CorrectionLimits::overshoot_deg`] and comes back, so that every
//! arm ends its correction turning the way it approached its target (a one-way approach:
//! no backlash value is needed, only one larger than it).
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
    /// How far an arm corrected against its last direction goes past its goal before
    /// coming back to it (deg): more than any gear's backlash. 0 moves straight.
    pub overshoot_deg: f64,
}

impl Default for CorrectionLimits {
    fn default() -> Self {
        CorrectionLimits {
            threshold_mm: 0.002,
            bound_mm: 0.3,
            overshoot_deg: 0.1,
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
    /// The whole correction would leave the travel range: corrected by these steps, this
    /// fraction of the way (the largest of ¾, ½, ¼ that stays within it).
    Partial([i32; 2], f64),
    /// Seen further from its target than the bound (mm): left alone.
    TooLarge(f64),
    /// The corrected pose is outside its travel range, or no pose reaches it.
    OutOfReach,
    /// Not seen by the camera, or its sighting fits no pose.
    Unseen,
    /// Its correction would bring it too close to this neighbour (driver id), whose
    /// correction is left out too: both keep their blind places.
    Blocked(usize),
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
        self.pick(|a| matches!(a, Adjustment::Corrected(_) | Adjustment::Partial(..)))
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

    /// FPUs that could not be corrected for another reason (out of reach, unseen, a
    /// neighbour too close).
    pub fn uncorrectable(&self) -> Vec<usize> {
        self.pick(|a| {
            matches!(
                a,
                Adjustment::OutOfReach | Adjustment::Unseen | Adjustment::Blocked(_)
            )
        })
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

/// Where each FPU goes first on its way from `start` to `end`: past `end` by
/// `overshoot_deg` on every arm that would turn against its `approach`, so that it comes
/// back the way it approached; `end` itself for the others.
pub fn overshoot(
    start: &[[i32; 2]],
    end: &[[i32; 2]],
    approach: &[[i8; 2]],
    overshoot_deg: f64,
) -> Vec<[i32; 2]> {
    let past = [
        (overshoot_deg * kinematics::ALPHA_STEPS_PER_DEGREE).ceil() as i32,
        (overshoot_deg * kinematics::BETA_STEPS_PER_DEGREE).ceil() as i32,
    ];
    start
        .iter()
        .zip(end)
        .enumerate()
        .map(|(f, (s, e))| {
            let way = approach.get(f).copied().unwrap_or([0, 0]);
            [0, 1].map(|arm| {
                let turn = (e[arm] - s[arm]).signum();
                let back = i32::from(way[arm]);
                if turn != 0 && back != 0 && turn != back {
                    e[arm] - back * past[arm]
                } else {
                    e[arm]
                }
            })
        })
        .collect()
}

/// Rounds of dropping pairs that would come too close before the correction runs as it
/// stands (each round drops every pair found; the verification gate has the last word).
const MAX_BLOCKED_ROUNDS: usize = 4;

/// Marks FPU `f`'s correction as left out for `other`, a neighbour too close.
fn block(report: &mut CorrectionReport, f: usize, other: usize) {
    for adjustment in report.adjustments.iter_mut().filter(|a| a.0 == f) {
        adjustment.2 = Adjustment::Blocked(other);
    }
}

impl Controller {
    /// One round of corrections: every FPU with a target in `targets` (by driver id) that
    /// `seen` puts further than the threshold from it, and within the bound, is moved by
    /// the correction; the move is verified and executed like any other (the FPS must be
    /// KNOWN and INITIALISED). Fixed FPUs are left out. `approach` is the direction each
    /// arm last turned in (by driver id, as [`Move::last_directions`] gives it; 0 or
    /// missing where not known): an arm to be corrected the other way overshoots and comes
    /// back (see the module's header).
    pub async fn correct(
        &mut self,
        targets: &[Option<Point>],
        seen: &[Option<Sighting>],
        limits: CorrectionLimits,
        approach: &[[i8; 2]],
    ) -> Result<CorrectionReport, ControlError> {
        let mut report = CorrectionReport {
            adjustments: self.adjustments(targets, seen, limits)?,
            motion: None,
        };
        let start = self.positions();
        let mut end = start.clone();
        for &(f, _, a) in &report.adjustments {
            if let Adjustment::Corrected(d) | Adjustment::Partial(d, _) = a {
                end[f] = [start[f][0] + d[0], start[f][1] + d[1]];
            }
        }
        let mut mv = self.correction_move(&start, &end, approach, limits)?;
        // Neighbours sit close at their targets: a pair whose corrections would bring them
        // too close keeps its blind place (both are named), as does an FPU whose correction
        // would leave its travel range; the rest is checked again.
        for _ in 0..MAX_BLOCKED_ROUNDS {
            let found = self.instrument.verifier.verify(&start, &mv);
            if found.collisions.is_empty() && found.limits.is_empty() {
                break;
            }
            // (The verifier judges the range in steps, exactly at its ends.)
            for &(f, _) in &found.limits {
                if end[f] != start[f] {
                    end[f] = start[f];
                    for a in report.adjustments.iter_mut().filter(|a| a.0 == f) {
                        a.2 = Adjustment::OutOfReach;
                    }
                }
            }
            for c in &found.collisions {
                for (f, other) in [(c.a, c.b), (c.b, c.a)] {
                    if end[f] != start[f] {
                        end[f] = start[f];
                        block(&mut report, f, other);
                    }
                }
            }
            mv = self.correction_move(&start, &end, approach, limits)?;
        }
        self.journal_corrections(&report);
        if end != start {
            let ran = self.run_move(&mv, Operation::Move, "correction").await?;
            report.motion = Some((mv, ran));
        }
        Ok(report)
    }

    /// The move from `start` to `end`, arms against their approach going past and back
    /// (where that stays within their travel range).
    fn correction_move(
        &self,
        start: &[[i32; 2]],
        end: &[[i32; 2]],
        approach: &[[i8; 2]],
        limits: CorrectionLimits,
    ) -> Result<Move, ControlError> {
        let arms = self
            .instrument
            .ranges
            .arms(&self.instrument.layout)
            .map_err(ControlError::Unverified)?;
        let mut via = overshoot(start, end, approach, limits.overshoot_deg);
        for (f, v) in via.iter_mut().enumerate() {
            if !arms[f].within_limits(kinematics::angles_of_steps(*v)) {
                *v = end[f];
            }
        }
        let l = &self.driver.limits;
        Ok(if via == end {
            Move::direct(start, end, l)
        } else {
            Move::direct(start, &via, l).then(&Move::direct(&via, end, l))
        })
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
                let by = |s: [i32; 2]| [s[0] - at[f][0], s[1] - at[f][1]];
                match corrected_steps(&arms[f], at[f], fibre, target) {
                    Some(s) => Adjustment::Corrected(by(s)),
                    None => [0.75, 0.5, 0.25]
                        .into_iter()
                        .find_map(|k| {
                            let part = fibre + (target - fibre) * k;
                            corrected_steps(&arms[f], at[f], fibre, part)
                                .map(|s| Adjustment::Partial(by(s), k))
                        })
                        .unwrap_or(Adjustment::OutOfReach),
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
                "correction: {} FPUs unseen, out of reach or too close to a neighbour to correct{}",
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
