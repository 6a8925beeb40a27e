//! The allowed ranges of numeric inputs, for command-line options (as clap value parsers)
//! and scenario files alike: a number outside them is refused with the range, before
//! anything is planned or moved. NaN and infinities are never accepted.
//!
//! | input | allowed | why |
//! | --- | --- | --- |
//! | target density | 0 < d ≤ [`MAX_DENSITY`] per arcmin² | the real fields are 1–20; 100 already gives ~100 candidate targets per FPU, and much more only makes the field generator and conflict check run for ever |
//! | turn angles | −[`MAX_TURN_DEG`] ≤ a ≤ [`MAX_TURN_DEG`] | an arm's travel is less than one turn; more cannot be a valid move, and a huge one is a waveform of billions of segments |
//! | counts (runs) | 1 ≤ n ≤ [`MAX_RUNS`] | a campaign of more runs does not finish in a working day |
//! | thresholds (ms) | 0 < t ≤ [`MAX_THRESHOLD_MS`] | a SYNC spread is a fraction of a millisecond |
//! | trace times (s) | 0 ≤ t ≤ [`MAX_SECONDS`] | seconds since the first frame, or a Unix time before 2200 |
//! | positioning margin | 0 ≤ m ≤ 1000 µm per zone | beyond a millimetre neighbours' targets conflict nearly everywhere |
//! | soak observations | 1 ≤ n ≤ [`MAX_OBSERVATIONS`] | a night has a few dozen; at ~5 s each on the full grid, more than this is over half a day |

/// Densest generated field (targets per arcmin²).
pub const MAX_DENSITY: f64 = 100.0;
/// Largest turn of one arm (degrees).
pub const MAX_TURN_DEG: f64 = 360.0;
/// Most sync-test runs.
pub const MAX_RUNS: usize = 100_000;
/// Largest sync-spread threshold (ms).
pub const MAX_THRESHOLD_MS: f64 = 1000.0;

/// A finite number in `lo..=hi` (with `lo` itself excluded when `open_low`); the error
/// gives the range.
pub fn number_in(v: f64, lo: f64, hi: f64, open_low: bool) -> Result<f64, String> {
    let low_ok = if open_low { v > lo } else { v >= lo };
    if v.is_finite() && low_ok && v <= hi {
        Ok(v)
    } else {
        let op = if open_low { "<" } else { "≤" };
        Err(format!("{v} is outside {lo} {op} x ≤ {hi}"))
    }
}

fn float(s: &str) -> Result<f64, String> {
    s.trim()
        .parse::<f64>()
        .map_err(|_| format!("`{s}` is not a number"))
}

/// A target density (targets per arcmin²).
pub fn density(v: f64) -> Result<f64, String> {
    number_in(v, 0.0, MAX_DENSITY, true).map_err(|e| format!("{e} targets per arcmin²"))
}

/// A turn of one arm (degrees).
pub fn turn_deg(v: f64) -> Result<f64, String> {
    number_in(v, -MAX_TURN_DEG, MAX_TURN_DEG, false).map_err(|e| format!("{e} degrees"))
}

/// `--margin-um`: the planners' positioning margin (µm per zone).
pub fn parse_margin_um(s: &str) -> Result<f64, String> {
    number_in(
        float(s)?,
        0.0,
        planner::instrument::MAX_MARGIN_MM * 1000.0,
        false,
    )
}

/// clap parser for a density.
pub fn parse_density(s: &str) -> Result<f64, String> {
    density(float(s)?)
}

/// clap parser for a turn angle.
pub fn parse_turn_deg(s: &str) -> Result<f64, String> {
    turn_deg(float(s)?)
}

/// clap parser for a sync-spread threshold (ms).
pub fn parse_threshold_ms(s: &str) -> Result<f64, String> {
    number_in(float(s)?, 0.0, MAX_THRESHOLD_MS, true).map_err(|e| format!("{e} ms"))
}

/// A count from 1 to `max`.
fn count_in(s: &str, max: usize) -> Result<usize, String> {
    let n: usize = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a count"))?;
    if (1..=max).contains(&n) {
        Ok(n)
    } else {
        Err(format!("{n} is outside 1..={max}"))
    }
}

/// clap parser for a number of runs.
pub fn parse_runs(s: &str) -> Result<usize, String> {
    count_in(s, MAX_RUNS)
}

/// clap parser for a number of FPUs given to the driver.
pub fn parse_fpus(s: &str) -> Result<usize, String> {
    count_in(s, focal_plane::canmap::MAX_FPUS)
}

/// Most observations of one soak.
pub const MAX_OBSERVATIONS: usize = 10_000;

/// clap parser for a number of soak observations.
pub fn parse_observations(s: &str) -> Result<usize, String> {
    count_in(s, MAX_OBSERVATIONS)
}

/// Most health-log entries kept per FPU.
pub const MAX_KEEP: usize = 1_000_000;

/// clap parser for a health-log retention (entries per FPU).
pub fn parse_keep(s: &str) -> Result<usize, String> {
    count_in(s, MAX_KEEP)
}

/// clap parser for a trigger line to break: gateway 1 or 2 (gateway 0 drives the lines).
pub fn parse_broken_line(s: &str) -> Result<usize, String> {
    match s.trim() {
        "1" => Ok(1),
        "2" => Ok(2),
        _ => Err(format!("`{s}`: the trigger lines go to gateways 1 and 2")),
    }
}

/// Latest time `fps trace --from/--to` take (seconds): the year 2200 as a Unix time.
pub const MAX_SECONDS: f64 = 7_258_118_400.0;

/// clap parser for a trace time (seconds, relative or Unix).
pub fn parse_seconds(s: &str) -> Result<f64, String> {
    number_in(float(s)?, 0.0, MAX_SECONDS, false).map_err(|e| format!("{e} s"))
}
