//! Independent verification of a move: the final waveforms' step counts are replayed with
//! the instrument model's exact contact test, so the planner's own geometry is never the
//! only judge.
//!
//! Within a segment the firmware spreads an arm's n steps evenly (n ≥ MIN) or runs them at
//! the minimum rate and stops early (n < MIN), so every arm moves linearly in angle on at
//! most two pieces of a segment. For each pair of neighbours the segment is cut at both
//! FPUs' stop times, and each piece is checked with the swept test, which advances
//! conservatively and cannot miss a contact. Discrete steps stay within one step (< 5 µm
//! at the fibre) of the linear path; the zones' 0.5 mm safety padding covers that.
//!
//! Every pose of every FPU — the start, the end of every segment, hence the end — is
//! checked against the travel ranges in force ([`Breach`]), in 64-bit arithmetic: a step
//! count an `i32` counter cannot hold is refused as wrapping, never wrapped. An arm that
//! starts outside its range (after a fault, say) passes only on its way back: it must end
//! inside and never go further out than it started; one that stays outside is refused at
//! its start.

use focal_plane::contact::{self, AngleMove};
use focal_plane::kinematics::{self, ArmAngles, Arms};
use focal_plane::layout::Layout;
use focal_plane::neighbours::Neighbours;
use focal_plane::zones::ZoneSet;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::check::outcomes::{Claim, contradiction};
use crate::model::calibration::FpuCalibration;
use crate::model::ranges::{degrees_of, inside_count};
use crate::model::rules::{self, Limits, Violation};
use crate::model::waveform::{MAX_SEGMENTS, Move};

/// What verification found.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Pairs that touch, with the segment and the fraction of it where they first do.
    pub collisions: Vec<Collision>,
    /// FPUs with a pose outside their travel limits (or a step count that would wrap),
    /// once each, with the segment of the first such pose (0 also when it is the start):
    /// [`Verifier::range_findings`] says which pose, arm, value and limit.
    pub limits: Vec<(usize, usize)>,
    /// Waveforms that break a motor rule.
    pub rules: Vec<(usize, Violation)>,
    /// Waveforms of the wrong length, or too many segments.
    pub shape: Option<String>,
    /// FPUs whose end contradicts their outcome label (e.g. "reached" but off target).
    #[serde(default)]
    pub outcomes: Vec<(usize, String)>,
}

/// The arms' names, by index (0 alpha, 1 beta).
pub const ARM_NAMES: [&str; 2] = ["alpha", "beta"];

/// A pose of an FPU in a move.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Pose {
    /// Before the first segment.
    Start,
    /// After segment `k` (0-based); after the last segment it is the end.
    After(usize),
}

/// Why a pose is refused.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BreachKind {
    /// Outside the range, from a start inside it.
    Outside,
    /// The arm starts outside its range and the move does not bring it back inside (it
    /// stays there, or ends outside still).
    NotBack,
    /// The arm starts outside its range (at `start_deg`) and goes beyond where it started:
    /// a move from outside a range may only head back.
    FurtherOut {
        /// Where the arm starts (degrees).
        start_deg: f64,
    },
    /// The step count leaves what a 32-bit counter holds (it would wrap).
    Wraps,
}

/// A pose of one arm of one FPU outside the travel range in force.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Breach {
    /// FPU index (layout order).
    pub fpu: usize,
    /// Which pose.
    pub pose: Pose,
    /// Whether it is the move's last pose.
    pub end: bool,
    /// 0 alpha, 1 beta.
    pub arm: usize,
    /// The arm's step count at that pose.
    pub steps: i64,
    /// The same in conventional degrees.
    pub degrees: f64,
    /// The arm's range in force (degrees).
    pub range: (f64, f64),
    /// What is wrong.
    pub kind: BreachKind,
}

impl Breach {
    /// In words, naming the FPU by its layout `id` and the ranges in force by `ranges`
    /// (e.g. "the driver's default safe ranges").
    pub fn describe(&self, id: u32, ranges: &str) -> String {
        let arm = ARM_NAMES[self.arm];
        let pose = match (self.pose, self.end) {
            (Pose::Start, _) => "at the start".to_string(),
            (Pose::After(k), true) => format!("at the end (after segment {k})"),
            (Pose::After(k), false) => format!("after segment {k}"),
        };
        let (lo, hi) = self.range;
        let what = format!("{arm} {:.1}° ({} steps)", self.degrees, self.steps);
        if self.kind == BreachKind::Wraps {
            return format!(
                "FPU {id} {pose}: {what} would wrap: a step count holds {}..{}",
                i32::MIN,
                i32::MAX
            );
        }
        let below = self.degrees < lo;
        let (side, limit, within) = if below {
            ("below the lower limit", lo, "≥")
        } else {
            ("above the upper limit", hi, "≤")
        };
        let inside = inside_count(self.arm, limit, below);
        let breach = format!(
            "FPU {id} {pose}: {what} is {side} {limit:.1}° ({within} {inside} steps) of {ranges} ({arm} {lo:.1}..{hi:.1}°)"
        );
        match self.kind {
            BreachKind::NotBack => {
                format!("{breach}, and the move does not bring it back inside")
            }
            BreachKind::FurtherOut { start_deg } => format!(
                "{breach}: it starts outside (at {start_deg:.1}°), and a move from outside its range may not go beyond where it starts"
            ),
            BreachKind::Outside | BreachKind::Wraps => breach,
        }
    }
}

/// What verification found about the travel ranges ([`Verifier::range_findings`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RangeFindings {
    /// Every arm with a pose outside its travel range (the first such pose of each), or
    /// whose step count would wrap.
    pub breaches: Vec<Breach>,
    /// `(FPU, arm)` that start outside their range and that the move brings back inside
    /// without going further out: allowed (the way back from beyond a range).
    pub returning: Vec<(usize, usize)>,
}

/// A contact found by verification.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Collision {
    /// FPU indices, `a < b`.
    pub a: usize,
    /// Second FPU.
    pub b: usize,
    /// Segment.
    pub segment: usize,
    /// Fraction of the segment.
    pub at: f64,
}

impl Report {
    /// Whether the move may be executed.
    pub fn ok(&self) -> bool {
        self.collisions.is_empty()
            && self.limits.is_empty()
            && self.rules.is_empty()
            && self.shape.is_none()
            && self.outcomes.is_empty()
    }
}

/// The geometry a verification needs, built once per layout.
pub struct Verifier {
    arms: Vec<Arms>,
    zones: ZoneSet,
    pairs: Vec<(usize, usize)>,
    limits: Limits,
    /// Most segments a move may have.
    pub max_segments: usize,
    /// The positioning tolerance (mm): the layout's `TOLER`.
    tolerance_mm: f64,
    /// Gearbox calibration tables (layout order; empty or `None`: nominal): an FPU
    /// labelled reached is judged where its end counts truly put the fibre.
    tables: Vec<Option<FpuCalibration>>,
}

/// Conventional angles of step counts.
pub use focal_plane::kinematics::angles_of_steps as angles_of;

impl Verifier {
    /// For a layout whose units have `arms` (their travel limits are the ranges a move
    /// must stay inside) and its zones.
    pub fn new(layout: &Layout, arms: Vec<Arms>, zones: ZoneSet, limits: Limits) -> Verifier {
        let neighbours = Neighbours::of(layout);
        let pairs = neighbours.pairs().collect();
        Verifier {
            arms,
            zones,
            pairs,
            limits,
            max_segments: MAX_SEGMENTS,
            tolerance_mm: layout.params.tolerance_um / 1000.0,
            tables: Vec::new(),
        }
    }

    /// The same verifier judging outcomes with the FPUs' gearbox calibration `tables`
    /// (layout order; `None` for an FPU without one).
    pub fn with_tables(mut self, tables: Vec<Option<FpuCalibration>>) -> Verifier {
        self.tables = tables;
        self
    }

    /// FPU `i`'s calibration table, if it has one.
    pub fn table(&self, i: usize) -> Option<&FpuCalibration> {
        self.tables.get(i).and_then(Option::as_ref)
    }

    /// Verifies `mv` from the step counts `start` (one per FPU, layout order).
    pub fn verify(&self, start: &[[i32; 2]], mv: &Move) -> Report {
        let mut report = Report::default();
        let n = mv.segments();
        if n > self.max_segments {
            report.shape = Some(format!(
                "{n} segments: at most {} (the real grid driver cannot upload a 256th, spec §6.2; the firmware holds 256)",
                self.max_segments
            ));
        }
        if mv.waveforms.len() != start.len() || mv.waveforms.iter().any(|w| w.len() != n) {
            report.shape = Some("every FPU of a move needs a waveform of the same length".into());
            return report;
        }
        for (i, w) in mv.waveforms.iter().enumerate() {
            if let Err(v) = rules::check(w, &self.limits) {
                report.rules.push((i, v));
            }
        }
        // Every pose of every FPU: the start and the end of every segment, in 64-bit
        // arithmetic (a step count that leaves i32 is refused, not wrapped).
        let at: Vec<Vec<[i64; 2]>> = start
            .iter()
            .zip(&mv.waveforms)
            .map(|(s, w)| poses(*s, w))
            .collect();
        let ranges = self.findings_of(&at);
        for b in &ranges.breaches {
            let k = match b.pose {
                Pose::Start => 0,
                Pose::After(k) => k,
            };
            match report.limits.last_mut() {
                Some(l) if l.0 == b.fpu => l.1 = l.1.min(k),
                _ => report.limits.push((b.fpu, k)),
            }
        }
        if ranges.breaches.iter().any(|b| b.kind == BreachKind::Wraps) {
            // No counter holds these poses: there is no motion to replay.
            return report;
        }
        // Pairs are independent: checked on every core, collected in pair order.
        let found: Vec<Option<Collision>> = self
            .pairs
            .par_iter()
            .map(|&(a, b)| {
                self.pair(a, b, &at, mv).map(|(segment, t)| Collision {
                    a,
                    b,
                    segment,
                    at: t,
                })
            })
            .collect();
        report.collisions.extend(found.into_iter().flatten());
        report
    }

    /// Verifies `mv` from `start` and checks every FPU's end against its claimed outcome
    /// (one claim per FPU, layout order).
    pub fn verify_claims(&self, start: &[[i32; 2]], mv: &Move, claims: &[Claim]) -> Report {
        let mut report = self.verify(start, mv);
        if report.shape.is_some() && mv.waveforms.len() != start.len() {
            return report;
        }
        if claims.len() != start.len() {
            report.shape = Some(format!(
                "{} outcome labels for {} FPUs",
                claims.len(),
                start.len()
            ));
            return report;
        }
        for (i, claim) in claims.iter().enumerate() {
            let last = poses(start[i], &mv.waveforms[i])
                .last()
                .copied()
                .unwrap_or([start[i][0].into(), start[i][1].into()]);
            // A step count that wraps is refused already (a breach): no end to judge.
            let (Ok(a), Ok(b)) = (i32::try_from(last[0]), i32::try_from(last[1])) else {
                continue;
            };
            let end = [a, b];
            let moved = mv.waveforms[i].iter().any(|s| *s != [0, 0]);
            if let Some(why) = contradiction(
                &self.arms[i],
                self.table(i),
                *claim,
                start[i],
                end,
                moved,
                self.tolerance_mm,
            ) {
                report.outcomes.push((i, why));
            }
        }
        report
    }

    /// Every pose of every FPU of `mv` from `start` checked against the travel ranges:
    /// the first pose outside of each arm (or whose step count would wrap), FPU by FPU,
    /// and the arms on their way back from beyond a range. `verify` counts the same
    /// breaches in [`Report::limits`]; this says which pose, arm, value and limit.
    pub fn range_findings(&self, start: &[[i32; 2]], mv: &Move) -> RangeFindings {
        let at: Vec<Vec<[i64; 2]>> = start
            .iter()
            .zip(&mv.waveforms)
            .map(|(s, w)| poses(*s, w))
            .collect();
        self.findings_of(&at)
    }

    /// [`Verifier::range_findings`] of the poses `at` (per FPU, layout order).
    fn findings_of(&self, at: &[Vec<[i64; 2]>]) -> RangeFindings {
        let mut found = RangeFindings::default();
        for (i, p) in at.iter().enumerate().take(self.arms.len()) {
            for arm in 0..2 {
                match self.arm_poses(i, arm, p) {
                    Ok(true) => found.returning.push((i, arm)),
                    Ok(false) => {}
                    Err(b) => found.breaches.push(b),
                }
            }
        }
        found
    }

    /// Checks every pose `p` of one arm of FPU `i` against its range: `Ok(true)` if it
    /// starts outside and the move brings it back inside without going further out,
    /// `Ok(false)` if every pose is inside, else the first pose refused.
    fn arm_poses(&self, i: usize, arm: usize, p: &[[i64; 2]]) -> Result<bool, Breach> {
        let range = if arm == 0 {
            self.arms[i].alpha_limits
        } else {
            self.arms[i].beta_limits
        };
        let last = p.len().saturating_sub(1);
        let breach = |k: usize, kind: BreachKind| Breach {
            fpu: i,
            pose: if k == 0 {
                Pose::Start
            } else {
                Pose::After(k - 1)
            },
            end: k == last && k > 0,
            arm,
            steps: p[k][arm],
            degrees: degrees_of(arm, p[k][arm]),
            range,
            kind,
        };
        if let Some(k) = p.iter().position(|x| i32::try_from(x[arm]).is_err()) {
            return Err(breach(k, BreachKind::Wraps));
        }
        let deg = |k: usize| degrees_of(arm, p[k][arm]);
        let inside = |x: f64| (range.0..=range.1).contains(&x);
        let from = deg(0);
        if inside(from) {
            return match (0..p.len()).find(|&k| !inside(deg(k))) {
                Some(k) => Err(breach(k, BreachKind::Outside)),
                None => Ok(false),
            };
        }
        // From beyond the range: only the way back, never further out than the start.
        let wider = (range.0.min(from), range.1.max(from));
        if let Some(k) = (1..p.len()).find(|&k| !(wider.0..=wider.1).contains(&deg(k))) {
            return Err(breach(k, BreachKind::FurtherOut { start_deg: from }));
        }
        if !inside(deg(last)) {
            return Err(breach(0, BreachKind::NotBack));
        }
        Ok(true)
    }

    /// How near (mm) a fibre must end to its target to be on it.
    pub fn tolerance_mm(&self) -> f64 {
        self.tolerance_mm
    }

    /// The arms verification checks against (their limits are the allowed ranges).
    pub fn arms(&self) -> &[Arms] {
        &self.arms
    }

    /// First contact of a pair over the whole move.
    // `k` indexes both FPUs' positions and waveforms at once.
    #[allow(clippy::needless_range_loop)]
    fn pair(&self, a: usize, b: usize, at: &[Vec<[i64; 2]>], mv: &Move) -> Option<(usize, f64)> {
        let n = mv.segments();
        for k in 0..n.max(1) {
            let (sa, sb) = (
                mv.waveforms[a].get(k).copied().unwrap_or([0, 0]),
                mv.waveforms[b].get(k).copied().unwrap_or([0, 0]),
            );
            let still = sa == [0, 0] && sb == [0, 0];
            if still && k > 0 {
                continue;
            }
            // Breakpoints: where any of the four arms stops inside the segment.
            let mut cuts = vec![0.0, 1.0];
            for s in [sa, sb] {
                for m in s {
                    let f = self.stop_fraction(m);
                    if f > 0.0 && f < 1.0 {
                        cuts.push(f);
                    }
                }
            }
            cuts.sort_by(f64::total_cmp);
            cuts.dedup();
            let pos = |i: usize, s: [i32; 2], f: f64| -> ArmAngles {
                let p0 = at[i][k];
                let arm = |j: usize| {
                    p0[j] as f64
                        + s[j] as f64
                            * (f / self.stop_fraction(s[j]).max(f64::MIN_POSITIVE)).min(1.0)
                };
                let steps = [arm(0), arm(1)];
                ArmAngles {
                    alpha: steps[0] / kinematics::ALPHA_STEPS_PER_DEGREE
                        + kinematics::ALPHA_DATUM_DEG,
                    beta: steps[1] / kinematics::BETA_STEPS_PER_DEGREE + kinematics::BETA_DATUM_DEG,
                }
            };
            for w in cuts.windows(2) {
                let (f0, f1) = (w[0], w[1]);
                let ma = AngleMove {
                    from: pos(a, sa, f0),
                    to: pos(a, sa, f1),
                };
                let mb = AngleMove {
                    from: pos(b, sb, f0),
                    to: pos(b, sb, f1),
                };
                if let Some(t) =
                    contact::swept_contact(&self.zones, &self.arms[a], ma, &self.arms[b], mb)
                {
                    return Some((k, f0 + t * (f1 - f0)));
                }
            }
        }
        None
    }

    /// Fraction of a segment an arm with `steps` spends moving (the firmware runs short
    /// segments at the minimum rate and stops early).
    fn stop_fraction(&self, steps: i32) -> f64 {
        let m = steps.unsigned_abs();
        if m == 0 {
            0.0
        } else {
            (m as f64 / self.limits.min as f64).min(1.0)
        }
    }
}

/// The poses of one FPU from `start` through `waveform`: the start, then the end of every
/// segment, in 64-bit step counts: `i32` steps from an `i32` start stay far inside `i64`
/// for any move short of billions of segments, and the sums saturate all the same.
pub fn poses(start: [i32; 2], waveform: &[[i32; 2]]) -> Vec<[i64; 2]> {
    let mut p = [i64::from(start[0]), i64::from(start[1])];
    let mut v = Vec::with_capacity(waveform.len() + 1);
    v.push(p);
    for s in waveform {
        p = [
            p[0].saturating_add(s[0].into()),
            p[1].saturating_add(s[1].into()),
        ];
        v.push(p);
    }
    v
}
