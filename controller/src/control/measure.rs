//! Metrology (seed §1.4, §4): the camera's sightings turned into arm angles, restoring
//! UNKNOWN FPUs and correcting lost steps of known ones.
//!
//! The pose of each sighting is chosen by what the database last knew of the FPU (its
//! tracked interval; for an FPU new to the database, its counts): a sighting several
//! poses fit (the two ends of a full alpha turn, or a fibre seen without its arm's
//! target) leaves an UNKNOWN FPU UNKNOWN and says so, rather than guess.

use focal_plane::Point;
use focal_plane::kinematics::{self, ArmAngles};
use focal_plane::metrology::Sighting;
use focal_plane::metrology::pose::{self, Believed, Solution};
use focal_plane::metrology::uncertainty::{SIGHTING_ERROR_MM, pose_uncertainty};
use fpu_firmware::wire::FpuState;
use serde::Serialize;

use super::{ControlError, Controller};
use crate::db::TOLERANCE_DEG;
use crate::driver::DriverError;
use crate::metrology::Camera;
use planner::problem::steps_of;

/// A metrology point further than this from where the counts put it means the counts are
/// wrong (five times the camera's 12 µm repeatability).
pub const METROLOGY_AGREEMENT_MM: f64 = SIGHTING_ERROR_MM;

/// What a metrology measurement changed.
#[derive(Debug, Clone, Default, Serialize)]
pub struct MeasureReport {
    /// UNKNOWN FPUs restored (now KNOWN, counts offset to the measured position).
    pub restored: Vec<usize>,
    /// KNOWN FPUs whose counts disagreed with the measurement (lost steps): corrected.
    pub corrected: Vec<(usize, [i32; 2])>,
    /// FPUs whose fibre the measurement cannot explain (out of reach).
    pub unexplained: Vec<usize>,
    /// UNKNOWN FPUs several poses fit, none of them decided by what was known: still
    /// UNKNOWN.
    pub ambiguous: Vec<usize>,
    /// FPUs the camera did not see.
    pub unseen: Vec<usize>,
    /// FPUs that did not answer: their counters are not known (a powered-off FPU
    /// restarts them from zero when power returns), so a sighting cannot place them.
    /// They are UNKNOWN until they answer and are measured again.
    pub silent: Vec<usize>,
    /// FPUs silent when this session started that the camera placed: fixed obstacles
    /// where it saw them (their counts are unknown, so they stay out of every move).
    pub placed: Vec<usize>,
    /// FPUs still moving (a move or a datum search of a controller before): the driver
    /// does not ask a moving FPU for its counts, so a sighting has none to offset; they
    /// are left as they were, to be measured once at rest.
    pub moving: Vec<usize>,
}

impl Controller {
    /// One exposure of `camera`, then [`Controller::measure_sightings`]. The camera must
    /// see as many FPUs as the grid has (another count is another grid's camera). Where a
    /// KNOWN FPU is seen further from its counts than [`Controller::lost_steps_mm`], a second
    /// exposure is taken and its sightings averaged with the first before anything is
    /// corrected ([`Controller::measure_exposed`]).
    pub async fn measure_with(
        &mut self,
        camera: &mut impl Camera,
    ) -> Result<MeasureReport, ControlError> {
        self.measure_exposed(camera).await.map(|(report, _)| report)
    }

    /// [`Controller::measure_with`], also returning the first exposure (what the camera
    /// saw of every FPU, e.g. to tell how far each fibre is from its target).
    ///
    /// Why a second look: the camera's noise (12 µm, 1σ, per axis) puts a point beyond the
    /// 60 µm agreement once in about 270 000 sightings — on a full grid, two points per
    /// FPU, about once in 130 metrology checks (`fps soak` met one at its 81st
    /// observation): a false "lost steps", and a correction by a noisy offset that then is
    /// real. Lost steps stay where they are in the second exposure; noise does not, and
    /// the mean of two halves its variance (60 µm is then 7σ: once in about 10¹¹
    /// sightings).
    pub async fn measure_exposed(
        &mut self,
        camera: &mut impl Camera,
    ) -> Result<(MeasureReport, Vec<Option<Sighting>>), ControlError> {
        let first = self.expose(camera).await?;
        let suspects = self.disagreeing(&first);
        let mut seen = first.clone();
        if !suspects.is_empty() {
            let second = self.expose(camera).await?;
            for &f in &suspects {
                seen[f] = mean_of(first[f], second[f]);
            }
            self.note(format!(
                "metrology: {} FPUs seen off their counts in one exposure{}: a second exposure taken, the two averaged",
                suspects.len(),
                self.layout_ids(&suspects)
            ));
        }
        let report = self.measure_sightings(&seen).await?;
        Ok((report, first))
    }

    async fn expose(
        &self,
        camera: &mut impl Camera,
    ) -> Result<Vec<Option<Sighting>>, ControlError> {
        let seen = camera.measure().await.map_err(ControlError::Camera)?;
        if seen.len() != self.len() {
            return Err(ControlError::Camera(crate::metrology::CameraError(
                format!(
                    "it sees {} FPUs, the grid has {}: the camera of another grid (or another --fpus)?",
                    seen.len(),
                    self.len()
                ),
            )));
        }
        Ok(seen)
    }

    /// KNOWN FPUs (not fixed) that `seen` puts further than [`Controller::lost_steps_mm`]
    /// from where their counts say.
    fn disagreeing(&self, seen: &[Option<Sighting>]) -> Vec<usize> {
        let at = self.positions();
        let mechanical = kinematics::Arms::of_layout(&self.instrument.layout);
        (0..self.len().min(seen.len()))
            .filter(|&f| !self.knowledge[f].unknown && !self.knowledge[f].fixed)
            .filter(|&f| {
                seen[f].is_some_and(|s| off_counts(&mechanical[f], at[f], &s) > self.lost_steps_mm)
            })
            .collect()
    }

    /// A measurement of both metrology points (the fibre and the beta-arm target) of
    /// every FPU, as an in-process simulator gives it.
    pub async fn measure(&mut self, seen: &[[Point; 2]]) -> Result<MeasureReport, ControlError> {
        let sightings: Vec<Option<Sighting>> = seen
            .iter()
            .map(|&[fibre, target]| {
                Some(Sighting {
                    fibre,
                    target: Some(target),
                })
            })
            .collect();
        self.measure_sightings(&sightings).await
    }

    /// Takes a metrology measurement: UNKNOWN FPUs become KNOWN at the measured angles
    /// (the firmware's counts get an offset); KNOWN FPUs whose counts put either point
    /// further than [`Controller::lost_steps_mm`] from where it was seen (lost steps) are
    /// corrected and reported.
    pub async fn measure_sightings(
        &mut self,
        seen: &[Option<Sighting>],
    ) -> Result<MeasureReport, ControlError> {
        let (silent, doubtful) = self.read_counts_twice().await?;
        let unplaced_before = self.unplaced();
        let mut report = MeasureReport::default();
        let mut stale = Vec::new();
        let mut widened = Vec::new();
        let at = self.positions();
        // The camera sees where an FPU physically is, anywhere its mechanical limits allow
        // (a fault can leave it beyond the ranges plans keep to).
        let mechanical = kinematics::Arms::of_layout(&self.instrument.layout);
        for f in 0..self.len().min(seen.len()) {
            // An FPU silent when the controller started has no serial number to look up
            // nor counts to offset: the camera only tells where it stands as an obstacle.
            if self.knowledge[f].silent_at_start || self.serials[f].is_empty() {
                match seen[f] {
                    Some(s) if self.knowledge[f].silent_at_start => {
                        if self.place_silent(f, &mechanical[f], &s) {
                            report.placed.push(f);
                        } else {
                            report.silent.push(f);
                        }
                    }
                    _ => report.silent.push(f),
                }
                continue;
            }
            if self.knowledge[f].fixed && self.driver.core.fpus[f].state == FpuState::Unknown {
                continue;
            }
            if (silent.contains(&f) || doubtful.contains(&f)) && !self.knowledge[f].fixed {
                if !self.knowledge[f].unknown {
                    self.knowledge[f].unknown = true;
                    self.log_health(f, "silent at metrology: unknown")?;
                }
                report.silent.push(f);
                continue;
            }
            if self.moving(f) {
                report.moving.push(f);
                continue;
            }
            let Some(sighting) = seen[f] else {
                report.unseen.push(f);
                continue;
            };
            let arms = mechanical[f];
            let believed = match self.db.get(&self.serials[f])? {
                Some(r) => Believed {
                    alpha: (r.alpha.lo, r.alpha.hi),
                    beta: (r.beta.lo, r.beta.hi),
                },
                None => Believed::at(ArmAngles {
                    alpha: kinematics::alpha_deg(at[f][0]),
                    beta: kinematics::beta_deg(at[f][1]),
                }),
            };
            // Where the FPU's motions since the datum took it (this session's, or those a
            // session before recorded) belongs to the belief: an arm that stuck or lost
            // steps lies in there, not where its counts say, and it decides between poses
            // the camera cannot tell apart (the two ends of a full alpha turn: nearest to
            // the counts is then the wrong end).
            let belief = match self.knowledge[f].travelled {
                Some(t) => Believed {
                    alpha: (
                        believed.alpha.0.min(kinematics::alpha_deg(t[0][0])),
                        believed.alpha.1.max(kinematics::alpha_deg(t[0][1])),
                    ),
                    beta: (
                        believed.beta.0.min(kinematics::beta_deg(t[1][0])),
                        believed.beta.1.max(kinematics::beta_deg(t[1][1])),
                    ),
                },
                _ => believed,
            };
            let solution = pose::resolve(&arms, &sighting, Some(belief), TOLERANCE_DEG);
            let angles = match solution {
                Solution::Unique(a) => a,
                Solution::Unexplained => {
                    report.unexplained.push(f);
                    continue;
                }
                Solution::Ambiguous(poses) => {
                    if self.knowledge[f].unknown {
                        self.ambiguous(f, &poses, belief)?;
                        report.ambiguous.push(f);
                    } else if off_counts(&arms, at[f], &sighting) > self.lost_steps_mm {
                        // Several poses fit, none where the counts say (a stuck motor, lost
                        // steps, the two ends of a full alpha turn): the FPU is not where it
                        // is believed, and the camera cannot say where.
                        self.knowledge[f].unknown = true;
                        self.log_health(f, "several poses fit, none at the counts: unknown")?;
                        self.ambiguous(f, &poses, belief)?;
                        report.ambiguous.push(f);
                    }
                    continue;
                }
            };
            let measured = self.measured_steps(f, &arms, angles, &sighting);
            let counts = self.driver.core.fpus[f].steps;
            let offset = [measured[0] - counts[0], measured[1] - counts[1]];
            let spread = spread_of(&arms, angles, &sighting);
            if self.knowledge[f].unknown {
                self.knowledge[f].unknown = false;
                self.knowledge[f].offset = offset;
                self.knowledge[f].spread = spread;
                report.restored.push(f);
                self.log_health(f, "restored by metrology")?;
                continue;
            }
            if off_counts(&arms, at[f], &sighting) > self.lost_steps_mm {
                self.knowledge[f].offset = offset;
                self.knowledge[f].spread = spread;
                let delta = [measured[0] - at[f][0], measured[1] - at[f][1]];
                report.corrected.push((f, delta));
                self.log_health(
                    f,
                    &format!(
                        "metrology disagrees with the counts by alpha {} beta {} steps: corrected",
                        delta[0], delta[1]
                    ),
                )?;
            } else {
                // The camera agrees with the counts, but only to its resolution: steps
                // lost below it are invisible, so the record claims no more than the
                // camera vouches for (the measured pose ± its uncertainty).
                let vouched = vouched_spread(self.knowledge[f].spread, spread, measured, at[f]);
                if let Some(wider) = vouched {
                    self.knowledge[f].spread = wider;
                }
                if believed.distance(kinematics::angles_of_steps(at[f])) > TOLERANCE_DEG {
                    // The database does not agree: it followed counts a damaged reply
                    // gave (a real bus's CRC would have dropped it).
                    stale.push(f);
                    self.log_health(
                        f,
                        "the database disagreed with the counts; metrology sides with the counts",
                    )?;
                } else if vouched.is_some() {
                    widened.push(f);
                }
            }
        }
        if !stale.is_empty() {
            self.note(format!(
                "metrology: the database of {} FPUs (first {}) disagreed with their counts, which the camera confirms: it follows the counts",
                stale.len(),
                self.name(stale[0])
            ));
        }
        let changed: Vec<usize> = report
            .restored
            .iter()
            .copied()
            .chain(report.corrected.iter().map(|c| c.0))
            .chain(stale)
            .chain(widened)
            .collect();
        let newly: Vec<usize> = report
            .placed
            .iter()
            .copied()
            .filter(|f| unplaced_before.contains(f))
            .collect();
        if !newly.is_empty() {
            let still = self.unplaced();
            let held = self.hold_beside_unplaced();
            self.note(format!(
                "metrology: {} silent FPUs placed{} as fixed obstacles where the camera saw them; {} still without a place, {} neighbours held",
                newly.len(),
                self.layout_ids(&newly),
                still.len(),
                held.len()
            ));
        }
        self.collapse(&changed, false)?;
        self.rebase_counters(&changed, "metrology").await?;
        self.note(format!(
            "metrology: {} restored, {} corrected, {} unexplained, {} ambiguous, {} unseen, {} silent{}{}",
            report.restored.len(),
            report.corrected.len(),
            report.unexplained.len(),
            report.ambiguous.len(),
            report.unseen.len(),
            report.silent.len(),
            if report.placed.is_empty() {
                String::new()
            } else {
                format!(" (and {} silent since the start, placed)", report.placed.len())
            },
            if report.moving.is_empty() {
                String::new()
            } else {
                format!(", {} still moving (not measured)", report.moving.len())
            }
        ));
        Ok(report)
    }

    /// Pings every FPU twice and a third time those whose counts differed (an FPU at rest
    /// counts nothing, so two readings apart mean a damaged reply: the offset metrology
    /// gives is taken against counts two readings agree on). Returns the silent FPUs and
    /// those with no two readings alike. Without a connection to the grid there are no
    /// counts to offset a sighting against (the mirror's are a lost session's): an error.
    async fn read_counts_twice(&mut self) -> Result<(Vec<usize>, Vec<usize>), ControlError> {
        let mut timed_out = Vec::new();
        let mut readings = Vec::new();
        for _ in 0..2 {
            timed_out.push(match self.driver.ping(&[]).await {
                Err(DriverError::Timeout(fpus)) => fpus,
                Err(e @ DriverError::NoConnection { .. }) => return Err(e.into()),
                _ => Vec::new(),
            });
            readings.push(
                self.driver
                    .core
                    .fpus
                    .iter()
                    .map(|m| m.steps)
                    .collect::<Vec<_>>(),
            );
        }
        // Silent: no answer to either ping (one lost reply is a noisy bus).
        let silent: Vec<usize> = timed_out[0]
            .iter()
            .copied()
            .filter(|f| timed_out[1].contains(f))
            .collect();
        let differ: Vec<usize> = (0..self.len())
            .filter(|&f| !silent.contains(&f) && readings[0][f] != readings[1][f])
            .collect();
        if differ.is_empty() {
            return Ok((silent, Vec::new()));
        }
        let _ = self.driver.ping(&differ).await;
        let doubtful: Vec<usize> = differ
            .into_iter()
            .filter(|&f| {
                let third = self.driver.core.fpus[f].steps;
                third != readings[0][f] && third != readings[1][f]
            })
            .collect();
        Ok((silent, doubtful))
    }

    /// Places FPU `f`, silent since this session started, where `sighting` shows it (the
    /// pose chosen by the record that last answered at its driver id, or by its datum
    /// with none): returns whether one pose was chosen.
    fn place_silent(&mut self, f: usize, arms: &kinematics::Arms, sighting: &Sighting) -> bool {
        let deg = |r: [i32; 2], of: fn(i32) -> f64| (of(r[0]), of(r[1]));
        let belief = match self.knowledge[f].last_record {
            Some([alpha, beta]) => Believed {
                alpha: deg(alpha, kinematics::alpha_deg),
                beta: deg(beta, kinematics::beta_deg),
            },
            None => Believed::at(kinematics::angles_of_steps([0, 0])),
        };
        match pose::resolve(arms, sighting, Some(belief), TOLERANCE_DEG) {
            Solution::Unique(a) => {
                self.knowledge[f].last_seen = Some(self.measured_steps(f, arms, a, sighting));
                true
            }
            Solution::Ambiguous(poses) => {
                self.note(format!(
                    "metrology: {}, silent, is seen where {} all fit: its place is still not known",
                    self.name(f),
                    fits(&poses)
                ));
                false
            }
            Solution::Unexplained => false,
        }
    }

    /// The pose `angles` of FPU `f` as steps from the datum. An arm at its travel limit
    /// can be seen beyond it by the camera's noise (a folded arm's alpha by a degree or
    /// more): within [`pose::limit_slack`] it is read at the limit.
    fn measured_steps(
        &self,
        f: usize,
        arms: &kinematics::Arms,
        angles: ArmAngles,
        sighting: &Sighting,
    ) -> [i32; 2] {
        let travel = self.instrument.geometry.travel[f];
        let slack = degrees_to_steps(pose::limit_slack(arms, angles, sighting));
        let at = steps_of(angles);
        [
            clamp_near(at[0], travel[0], slack[0]),
            clamp_near(at[1], travel[1], slack[1]),
        ]
    }

    /// Journals an UNKNOWN FPU that several poses fit.
    fn ambiguous(
        &mut self,
        f: usize,
        poses: &[ArmAngles],
        believed: Believed,
    ) -> Result<(), ControlError> {
        let line = format!(
            "metrology: {} is seen where {} all fit; the last known alpha {:.2}..{:.2}°, beta {:.2}..{:.2}° does not decide: still UNKNOWN",
            self.name(f),
            fits(poses),
            believed.alpha.0,
            believed.alpha.1,
            believed.beta.0,
            believed.beta.1
        );
        tracing::warn!("{line}");
        self.journal.push(line);
        self.log_health(f, "metrology ambiguous: still unknown")
    }
}

/// Poses for the journal: "alpha A° beta B° or …".
fn fits(poses: &[ArmAngles]) -> String {
    let each: Vec<String> = poses
        .iter()
        .map(|a| format!("alpha {:.2}° beta {:.2}°", a.alpha, a.beta))
        .collect();
    each.join(" or ")
}

/// How far (mm) a sighting is from where the counts `at` put the FPU's points: the
/// larger of the fibre's and the target's distances.
fn off_counts(arms: &kinematics::Arms, at: [i32; 2], sighting: &Sighting) -> f64 {
    let believed = planner::check::verify::angles_of(at);
    let fibre = arms.fibre(believed).distance(sighting.fibre);
    match sighting.target {
        Some(t) => fibre.max(arms.metrology_target(believed).distance(t)),
        None => fibre,
    }
}

/// The mean of two sightings of one FPU (a point seen in one only is taken as seen; the
/// target kept only where both saw it); `None` if neither saw the FPU.
fn mean_of(a: Option<Sighting>, b: Option<Sighting>) -> Option<Sighting> {
    let mid = |p: Point, q: Point| (p + q) * 0.5;
    match (a, b) {
        (Some(a), Some(b)) => Some(Sighting {
            fibre: mid(a.fibre, b.fibre),
            target: match (a.target, b.target) {
                (Some(p), Some(q)) => Some(mid(p, q)),
                _ => None,
            },
        }),
        (one, other) => one.or(other),
    }
}

/// The spread (steps, per arm) a record at the counts `at` must carry after the camera
/// measured `measured` with uncertainty `camera`: the truth lies within `camera` of the
/// measurement, the measurement within |measured − at| of the counts. `None` when the
/// spread already held, `known`, covers it.
fn vouched_spread(
    known: [i32; 2],
    camera: [i32; 2],
    measured: [i32; 2],
    at: [i32; 2],
) -> Option<[i32; 2]> {
    let needed = [0, 1].map(|k| camera[k] + (measured[k] - at[k]).abs());
    let wider = [0, 1].map(|k| known[k].max(needed[k]));
    (wider != known).then_some(wider)
}

/// `v` moved into `range` if it lies no more than `slack` (steps) outside it.
fn clamp_near(v: i32, range: [i32; 2], slack: i32) -> i32 {
    if v >= range[0] - slack && v <= range[1] + slack {
        v.clamp(range[0], range[1])
    } else {
        v
    }
}

/// How far (steps, per arm) a pose measured at `angles` may be from the truth: its
/// uncertainty ([`pose_uncertainty`]) for an error of [`METROLOGY_AGREEMENT_MM`] (five
/// times the camera's repeatability) in each coordinate of each sighted point, so the
/// database's interval holds the true position, not only the estimate.
fn spread_of(arms: &kinematics::Arms, angles: ArmAngles, sighting: &Sighting) -> [i32; 2] {
    degrees_to_steps(pose_uncertainty(
        arms,
        angles,
        sighting,
        METROLOGY_AGREEMENT_MM,
    ))
}

/// Degrees of each arm as steps, rounded up.
fn degrees_to_steps(deg: [f64; 2]) -> [i32; 2] {
    [
        (deg[0] * kinematics::ALPHA_STEPS_PER_DEGREE).ceil() as i32,
        (deg[1] * kinematics::BETA_STEPS_PER_DEGREE).ceil() as i32,
    ]
}
