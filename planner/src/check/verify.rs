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

use focal_plane::contact::{self, AngleMove};
use focal_plane::kinematics::{self, ArmAngles, Arms};
use focal_plane::layout::Layout;
use focal_plane::neighbours::Neighbours;
use focal_plane::zones::ZoneSet;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::check::outcomes::{Claim, contradiction};
use crate::model::rules::{self, Limits, Violation};
use crate::model::waveform::{MAX_SEGMENTS, Move};

/// What verification found.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Pairs that touch, with the segment and the fraction of it where they first do.
    pub collisions: Vec<Collision>,
    /// FPUs that leave their travel limits, with the segment where they end outside.
    pub limits: Vec<(usize, usize)>,
    /// Waveforms that break a motor rule.
    pub rules: Vec<(usize, Violation)>,
    /// Waveforms of the wrong length, or too many segments.
    pub shape: Option<String>,
    /// FPUs whose end contradicts their outcome label (e.g. "reached" but off target).
    #[serde(default)]
    pub outcomes: Vec<(usize, String)>,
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
        }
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
        // Positions at every segment boundary.
        let mut at: Vec<Vec<[i32; 2]>> = Vec::with_capacity(start.len());
        for (i, w) in mv.waveforms.iter().enumerate() {
            let mut p = start[i];
            let mut v = Vec::with_capacity(n + 1);
            v.push(p);
            for (k, s) in w.iter().enumerate() {
                p = [p[0] + s[0], p[1] + s[1]];
                v.push(p);
                if !self.within_limits(i, start[i], p) && !report.limits.iter().any(|l| l.0 == i) {
                    report.limits.push((i, k));
                }
            }
            at.push(v);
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
        let net = mv.net();
        for (i, claim) in claims.iter().enumerate() {
            let end = [start[i][0] + net[i][0], start[i][1] + net[i][1]];
            let moved = mv.waveforms[i].iter().any(|s| *s != [0, 0]);
            if let Some(why) = contradiction(
                &self.arms[i],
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

    /// Whether FPU `i` at `p` is inside its ranges, or no further outside than it started
    /// (a move back from beyond a range must be possible).
    fn within_limits(&self, i: usize, start: [i32; 2], p: [i32; 2]) -> bool {
        let (a, s) = (angles_of(p), angles_of(start));
        let inside =
            |x: f64, from: f64, (lo, hi): (f64, f64)| (lo.min(from)..=hi.max(from)).contains(&x);
        inside(a.alpha, s.alpha, self.arms[i].alpha_limits)
            && inside(a.beta, s.beta, self.arms[i].beta_limits)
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
    fn pair(&self, a: usize, b: usize, at: &[Vec<[i32; 2]>], mv: &Move) -> Option<(usize, f64)> {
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
