//! Bounds on a layout's sizes, checked when the file is read so that a bad number is named
//! by file, line and keyword instead of surfacing later as a degenerate zone polygon, a
//! planner that runs for a minute, or a panic.
//!
//! The bounds are deliberately loose (both real file generations sit well inside them) but
//! physical:
//!
//! | keyword | allowed | why |
//! | --- | --- | --- |
//! | `LENGTH1`, `LENGTH2` | [`MIN_SIZE_MM`] ≤ L ≤ [`MAX_ARM_MM`] | a fibre positioner's arms are millimetres long (8 and 17 mm) |
//! | `WIDTH1`, `WIDTH2`, `MINDIST`, and the zone sizes `B1`, `TB2`, `TB3`, `TW1`, `TW2`, `DL`, `DW`, `D1`, `W4` | [`MIN_SIZE_MM`] ≤ s ≤ reach | a zero (or sub-micron) size makes a degenerate zone polygon; no part of an FPU is longer than both arms stretched (`LENGTH1 + LENGTH2`) |
//! | `B2`, `B3`, `B4`, `D2`, `W3` | 0, or [`MIN_SIZE_MM`] ≤ s ≤ reach | optional pieces (overhang, snag zone, safe part) may be absent, but a piece that is there has a size |
//! | `SAFETY` | 0 ≤ s ≤ `LENGTH2` / 4 | a padding, not a part: a quarter of the beta arm already covers a neighbour's fibre |
//! | `LOW1`, `HIGH1`, `LOW2`, `HIGH2` | −360 ≤ limit ≤ 360 | more than a turn either way is not an arm's travel |

use crate::paf::{Paf, PafError};
use crate::params::PositionerParams;

/// Longest arm accepted (mm).
pub const MAX_ARM_MM: f64 = 100.0;

/// Smallest size of a part that is there (mm): 10 µm, half the fibre positioning tolerance;
/// below it a zone polygon is numerically a line.
pub const MIN_SIZE_MM: f64 = 0.01;

/// Zone sizes that must be positive (when present).
const POSITIVE: [&str; 12] = [
    "WIDTH1", "WIDTH2", "MINDIST", "B1", "TB2", "TB3", "TW1", "TW2", "DL", "DW", "D1", "W4",
];

/// Zone sizes that may be zero (when present).
const NON_NEGATIVE: [&str; 5] = ["B2", "B3", "B4", "D2", "W3"];

/// Checks the parameters read from `paf` against the bounds of the module docs.
pub fn check(paf: &Paf, p: &PositionerParams) -> Result<(), PafError> {
    let key = |k: &str| format!("INS.POS.{k}");
    for (k, v) in [("LENGTH1", p.length1), ("LENGTH2", p.length2)] {
        if !(MIN_SIZE_MM..=MAX_ARM_MM).contains(&v) {
            return Err(paf.error(
                &key(k),
                format!("arm length {v} mm outside {MIN_SIZE_MM} ≤ L ≤ {MAX_ARM_MM} mm"),
            ));
        }
    }
    let reach = p.max_reach();
    for (names, zero_ok) in [(&POSITIVE[..], false), (&NON_NEGATIVE[..], true)] {
        for k in names {
            let Some(&v) = p.all.get(*k) else { continue };
            if !((zero_ok && v == 0.0) || (MIN_SIZE_MM..=reach).contains(&v)) {
                let absent = if zero_ok { "0 (absent) or " } else { "" };
                return Err(paf.error(
                    &key(k),
                    format!(
                        "size {v} mm: must be {absent}{MIN_SIZE_MM} ≤ size ≤ {reach} mm (LENGTH1 + LENGTH2, the reach)"
                    ),
                ));
            }
        }
    }
    let max_pad = p.length2 / 4.0;
    if !(p.safety >= 0.0 && p.safety <= max_pad) {
        return Err(paf.error(
            &key("SAFETY"),
            format!(
                "padding {} mm outside 0 ≤ SAFETY ≤ {max_pad} mm (a quarter of LENGTH2)",
                p.safety
            ),
        ));
    }
    for (k, v) in [
        ("LOW1", p.alpha_limits.0),
        ("HIGH1", p.alpha_limits.1),
        ("LOW2", p.beta_limits.0),
        ("HIGH2", p.beta_limits.1),
    ] {
        if !(-360.0..=360.0).contains(&v) {
            return Err(paf.error(&key(k), format!("travel limit {v}° outside −360..360°")));
        }
    }
    Ok(())
}
