//! Motor rules a waveform must obey, checked per arm over its per-segment step counts.
//!
//! Two rule sets, and generated waveforms must pass both:
//! - the seed's (MOONS paper §2.3): 500–2000 steps/s, start and stop at ≤ 550 steps/s, a
//!   speed change of ≤ ±400 steps/s between 125 ms elements except the jump from rest over
//!   the resonance band, and short first/last elements;
//! - the real driver's rule set 5 (spec §6.4), which it applies before sending anything.

use serde::{Deserialize, Serialize};

/// Segment duration the rules are written for (s).
pub const SEGMENT_S: f64 = 0.125;

/// Step limits per 125 ms segment derived from the frequencies (spec §6.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Limits {
    /// floor(500 Hz × 0.125 s): the slowest steady speed.
    pub min: u32,
    /// ceil(2000 Hz × 0.125 s): the fastest.
    pub max: u32,
    /// ceil(550 Hz × 0.125 s): the fastest start or stop (rule set 5's START).
    pub start: u32,
    /// Rule set 5: largest change between segments once both are ≥ MIN.
    pub max_change: u32,
    /// Rule set 5: below this, direction reversals are allowed.
    pub small_step: u32,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            min: 62,
            max: 250,
            start: 69,
            max_change: 100,
            small_step: 120,
        }
    }
}

/// Seed-rule limits per segment: start/stop ≤ floor(550 × 0.125) = 68 (strictly at most
/// 550 steps/s), change ≤ 400 steps/s × 0.125 s = 50 steps.
pub const SEED_START: u32 = 68;
/// Seed-rule change between consecutive moving elements.
pub const SEED_CHANGE: u32 = 50;

/// Why a waveform breaks a rule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Violation {
    /// Segment index.
    pub segment: usize,
    /// 0 alpha, 1 beta.
    pub arm: usize,
    /// Which rule.
    pub rule: Rule,
}

/// The rules, named as the driver's error codes where one exists.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Rule {
    /// More than MAX + 1 steps in a segment (DE_INVALID_WAVEFORM_STEPCOUNT_TOO_LARGE).
    StepCountTooLarge,
    /// A transition no rule allows (DE_INVALID_WAVEFORM_CHANGE).
    Change,
    /// The last moving segment is faster than START (DE_INVALID_WAVEFORM_TAIL).
    Tail,
    /// Seed: faster than 2000 steps/s.
    SeedTooFast,
    /// Seed: a steady element slower than 500 steps/s (resonance).
    SeedResonance,
    /// Seed: starting or stopping faster than 550 steps/s.
    SeedStartStop,
    /// Seed: speed changed by more than 400 steps/s between elements.
    SeedChange,
}

/// The driver's rule set 5 on one arm's signed step counts (spec §6.4).
pub fn ruleset5(steps: &[i32], l: &Limits) -> Result<(), (usize, Rule)> {
    let (mut prev, mut prev_sign) = (0u32, 0i32);
    for (k, &s) in steps.iter().enumerate() {
        let cur = s.unsigned_abs();
        let sign = s.signum();
        let next = steps.get(k + 1).map_or(0, |n| n.unsigned_abs());
        if cur > l.max + 1 {
            return Err((k, Rule::StepCountTooLarge));
        }
        let (lo, hi) = (prev.min(cur), prev.max(cur));
        // 0 counts as either sign.
        let same_sign = sign == 0 || prev_sign == 0 || sign == prev_sign;
        let legal = (same_sign
            && ((cur < l.min && prev <= l.start) || (lo >= l.min && hi <= lo + l.max_change)))
            || (cur == 0 && prev < l.start)
            || (cur <= l.small_step && prev <= l.small_step)
            || (cur <= l.start && prev == 0 && next == 0)
            || (lo == 0 && hi <= l.start)
            || (lo == 0 && hi == 0);
        if !legal {
            return Err((k, Rule::Change));
        }
        prev = cur;
        prev_sign = if cur == 0 { 0 } else { sign };
    }
    if prev > l.start {
        return Err((steps.len().saturating_sub(1), Rule::Tail));
    }
    Ok(())
}

/// The seed's rules on one arm's signed step counts.
///
/// A "move" is a run of non-zero segments of one sign. Its first and last elements may be
/// short (the firmware runs them at minimum speed for part of the element) but at most
/// [`SEED_START`]; the elements in between are steady, ≥ MIN and ≤ MAX, and consecutive
/// elements differ by at most [`SEED_CHANGE`] — except the first step up from a start
/// element, which may jump over the resonance band to MIN.
pub fn seed_rules(steps: &[i32], l: &Limits) -> Result<(), (usize, Rule)> {
    let mut k = 0;
    while k < steps.len() {
        if steps[k] == 0 {
            k += 1;
            continue;
        }
        let sign = steps[k].signum();
        let end = (k..steps.len())
            .find(|&j| steps[j].signum() != sign)
            .unwrap_or(steps.len());
        let run: Vec<u32> = steps[k..end].iter().map(|s| s.unsigned_abs()).collect();
        // A reversal without a stop is a stop and a start at once: both ends must be slow.
        for (j, &m) in run.iter().enumerate() {
            let seg = k + j;
            if m > l.max {
                return Err((seg, Rule::SeedTooFast));
            }
            let edge = j == 0 || j + 1 == run.len();
            if edge {
                if m > SEED_START {
                    return Err((seg, Rule::SeedStartStop));
                }
            } else if m < l.min {
                return Err((seg, Rule::SeedResonance));
            }
            if j > 0 {
                let (a, b) = (run[j - 1], m);
                // Leaving or reaching a short edge element jumps over the resonance band.
                let over_band = (j == 1 && a < l.min && b <= l.min.max(a + SEED_CHANGE))
                    || (j + 1 == run.len() && b < l.min && a <= l.min.max(b + SEED_CHANGE));
                if a.abs_diff(b) > SEED_CHANGE && !over_band {
                    return Err((seg, Rule::SeedChange));
                }
            }
        }
        k = end;
    }
    Ok(())
}

/// Both rule sets on both arms of a waveform.
pub fn check(segments: &[[i32; 2]], l: &Limits) -> Result<(), Violation> {
    for arm in 0..2 {
        let steps: Vec<i32> = segments.iter().map(|s| s[arm]).collect();
        for rules in [ruleset5, seed_rules] {
            if let Err((segment, rule)) = rules(&steps, l) {
                return Err(Violation { segment, arm, rule });
            }
        }
    }
    Ok(())
}
