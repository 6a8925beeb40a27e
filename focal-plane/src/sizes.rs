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
//! | `SAFETY` | [`MIN_SIZE_MM`] ≤ s ≤ `LENGTH2` / 4 | a padding: the planners' verification counts on it to cover the deviation between checked instants (a zero or negative one covers nothing); a quarter of the beta arm already covers a neighbour's fibre |
//! | `TOLER` | 0 < t ≤ [`MAX_TOLERANCE_UM`] | a fibre placed to zero µm is never reached; beyond a millimetre the fibre misses its object |
//! | `LOW1`, `HIGH1`, `LOW2`, `HIGH2` | −360 ≤ limit ≤ 360 | more than a turn either way is not an arm's travel |
//! | `DEF1`, `DEF2` | within the arm's travel | a default angle the arm cannot take |
//! | `CURVRAD` | farthest centre ≤ R ≤ [`MAX_CURVATURE_MM`] | a sphere cannot hold a plate wider than itself; beyond a kilometre the plate is flat |
//! | `PSCALE` | [`PLATE_SCALE_ARCSEC_PER_MM`] | MOONS is 1.718″/mm; a zero scale makes every density infinite |
//! | `FPDIAM` | 0 < d ≤ 2 · [`MAX_PLATE_RADIUS_MM`] | |
//! | `SLOW1/2`, `FAST1/2` | 0 < slow ≤ fast ≤ [`MAX_RPM`] | speeds, not a stop |
//! | `CHANGE1/2` | 0 < c ≤ [`MAX_SPEED_CHANGE`] | a relative change of zero never accelerates |
//! | `MAXSTEP` | 1 ≤ n ≤ 65535 | the firmware's segment step counts are 16-bit |
//!
//! And the sites (`INS.POSn.*`, `INS.FIBREn.*`, `INS.ACQn.*`), checked as the units are read
//! ([`check_sites`] for the pairs):
//!
//! | keyword | allowed | why |
//! | --- | --- | --- |
//! | `RFOCAL` | 0 ≤ r ≤ [`MAX_PLATE_RADIUS_MM`] | a centre on the plate |
//! | `THFOCAL`, `ORIENT` | −360 ≤ θ ≤ 360 | an angle, not a count of turns |
//! | `COLUMN`, `ROW` | 0 ≤ n ≤ [`MAX_GRID_INDEX`] | exact integers, never wrapped into an `i32` |
//! | `FOV` | 0 < fov ≤ [`MAX_FOV_ARCSEC`] | |
//! | `INS.FIBREn.RFOCAL`, `THFOCAL` | as `RFOCAL`, `THFOCAL` | on the plate (not checked against the arms' reach: the official 6-FPU test-case file has a fibre 30.8 mm from its centre) |
//! | two centres | at least [`MIN_CENTRE_DISTANCE_MM`] apart | two positioners (or a positioner and a camera) cannot share a site |

use std::collections::HashMap;

use crate::geometry::Point;
use crate::layout::Layout;
use crate::paf::{Paf, PafError};
use crate::params::PositionerParams;
use crate::text::number;

/// Largest centre radius accepted (mm): 1500 mm, about 3.5 times the MOONS plate radius
/// (`FPDIAM` 864 mm; the farthest real centre is at 438.4 mm).
pub const MAX_PLATE_RADIUS_MM: f64 = 1500.0;

/// Grid pitch (mm): the distance between neighbouring FPU centres of the hexagonal grid.
pub const PITCH: f64 = 25.0;

/// Closest two centres may be (mm): half the 25 mm grid pitch ([`PITCH`] / 2). The real
/// grid's nearest neighbours are 24.9–25.3 mm apart; two positioners whose centres are
/// closer than half a pitch would overlap their bodies, whatever the grid.
pub const MIN_CENTRE_DISTANCE_MM: f64 = PITCH / 2.0;

/// Largest fibre positioning tolerance accepted (µm): 1 mm, fifty times the real 20 µm.
pub const MAX_TOLERANCE_UM: f64 = 1000.0;

/// Largest focal-plane radius of curvature accepted (mm): 1 km (the real ones are 4.1 and
/// 4.2 m); a flatter plate is flat.
pub const MAX_CURVATURE_MM: f64 = 1e6;

/// Plate scales accepted (arcsec/mm).
pub const PLATE_SCALE_ARCSEC_PER_MM: std::ops::RangeInclusive<f64> = 0.01..=1000.0;

/// Fastest arm speed accepted (RPM); the real limits are 2.78 and 3.75.
pub const MAX_RPM: f64 = 1000.0;

/// Largest relative speed change accepted (the real one is 0.4).
pub const MAX_SPEED_CHANGE: f64 = 10.0;

/// Largest grid column or row accepted (the real grid's go to 38).
pub const MAX_GRID_INDEX: i32 = 1000;

/// Widest acquisition-camera field accepted (arcsec): a degree (the real ones are 40″).
pub const MAX_FOV_ARCSEC: f64 = 3600.0;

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
                format!(
                    "arm length {v} mm outside {MIN_SIZE_MM} ≤ L ≤ {MAX_ARM_MM} mm",
                    v = number(v)
                ),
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
                        "size {v} mm: must be {absent}{MIN_SIZE_MM} ≤ size ≤ {reach} mm (LENGTH1 + LENGTH2, the reach)",
                        v = number(v)
                    ),
                ));
            }
        }
    }
    let max_pad = p.length2 / 4.0;
    if !(MIN_SIZE_MM..=max_pad).contains(&p.safety) {
        return Err(paf.error(
            &key("SAFETY"),
            format!(
                "padding {} mm outside {MIN_SIZE_MM} ≤ SAFETY ≤ {max_pad} mm (a quarter of LENGTH2): a zero or negative padding leaves the planners' checks uncovered",
                number(p.safety)
            ),
        ));
    }
    if !(p.tolerance_um > 0.0 && p.tolerance_um <= MAX_TOLERANCE_UM) {
        return Err(paf.error(
            &key("TOLER"),
            format!(
                "tolerance {} µm outside 0 < TOLER ≤ {MAX_TOLERANCE_UM} µm: a fibre is placed to a positive tolerance",
                number(p.tolerance_um)
            ),
        ));
    }
    if !(p.curvature_radius > 0.0 && p.curvature_radius <= MAX_CURVATURE_MM) {
        return Err(paf.error(
            &key("CURVRAD"),
            format!(
                "radius of curvature {} mm outside 0 < CURVRAD ≤ {MAX_CURVATURE_MM} mm",
                number(p.curvature_radius)
            ),
        ));
    }
    if let Some(v) = p.plate_scale
        && !PLATE_SCALE_ARCSEC_PER_MM.contains(&v)
    {
        return Err(paf.error(
            &key("PSCALE"),
            format!(
                "plate scale {v}″/mm outside {}..={}″/mm",
                PLATE_SCALE_ARCSEC_PER_MM.start(),
                PLATE_SCALE_ARCSEC_PER_MM.end(),
                v = number(v)
            ),
        ));
    }
    if let Some(v) = p.fp_diameter
        && !(v > 0.0 && v <= 2.0 * MAX_PLATE_RADIUS_MM)
    {
        return Err(paf.error(
            &key("FPDIAM"),
            format!(
                "focal-plane diameter {v} mm outside 0 < FPDIAM ≤ {} mm",
                2.0 * MAX_PLATE_RADIUS_MM,
                v = number(v)
            ),
        ));
    }
    for (i, &(slow, fast, change)) in p.speed_limits.iter().flatten().enumerate() {
        let arm = i + 1;
        if !(slow > 0.0 && slow <= fast) {
            return Err(paf.error(
                &key(&format!("SLOW{arm}")),
                format!(
                    "speed {slow} RPM outside 0 < SLOW{arm} ≤ FAST{arm} ({fast} RPM)",
                    slow = number(slow),
                    fast = number(fast)
                ),
            ));
        }
        if fast > MAX_RPM {
            return Err(paf.error(
                &key(&format!("FAST{arm}")),
                format!(
                    "speed {fast} RPM outside FAST{arm} ≤ {MAX_RPM} RPM",
                    fast = number(fast)
                ),
            ));
        }
        if !(change > 0.0 && change <= MAX_SPEED_CHANGE) {
            return Err(paf.error(
                &key(&format!("CHANGE{arm}")),
                format!(
                    "relative change {change} outside 0 < CHANGE{arm} ≤ {MAX_SPEED_CHANGE}",
                    change = number(change)
                ),
            ));
        }
    }
    for (k, v) in [
        ("LOW1", p.alpha_limits.0),
        ("HIGH1", p.alpha_limits.1),
        ("LOW2", p.beta_limits.0),
        ("HIGH2", p.beta_limits.1),
    ] {
        if !(-360.0..=360.0).contains(&v) {
            return Err(paf.error(
                &key(k),
                format!("travel limit {v}° outside −360..360°", v = number(v)),
            ));
        }
    }
    if let Some((d1, d2)) = p.default_angles {
        for (k, v, (lo, hi)) in [("DEF1", d1, p.alpha_limits), ("DEF2", d2, p.beta_limits)] {
            if !(lo..=hi).contains(&v) {
                return Err(paf.error(
                    &key(k),
                    format!(
                        "default angle {v}° outside the arm's travel {lo}..{hi}°",
                        v = number(v)
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// One centre of a layout, for the messages of [`check_sites`].
struct Site {
    what: &'static str,
    id: u32,
    key: String,
    centre: Point,
}

/// Checks what the units and cameras of a layout read from `paf` say together: no two
/// centres (of FPUs or acquisition cameras) closer than [`MIN_CENTRE_DISTANCE_MM`], and a
/// radius of curvature (`CURVRAD`) no smaller than the farthest centre. The error names
/// both sites by layout id and line.
pub fn check_sites(paf: &Paf, layout: &Layout) -> Result<(), PafError> {
    let sites = layout
        .units
        .iter()
        .map(|u| Site {
            what: "FPU",
            id: u.id,
            key: format!("INS.POS{}.RFOCAL", u.id),
            centre: u.centre,
        })
        .chain(layout.acquisition.iter().map(|a| Site {
            what: "acquisition camera",
            id: a.id,
            key: format!("INS.ACQ{}.RFOCAL", a.id),
            centre: a.centre,
        }));
    let line = |key: &str| paf.get(key).map_or(0, |e| e.line);
    // Cells of the minimum distance: a pair too close lies in neighbouring cells, and a
    // cell holds at most a few centres before one pair is refused, so this is linear.
    let cell = MIN_CENTRE_DISTANCE_MM;
    let cell_of = |p: Point| ((p.x / cell).floor() as i64, (p.y / cell).floor() as i64);
    let mut cells: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    let mut seen: Vec<Site> = Vec::new();
    for site in sites {
        let (cx, cy) = cell_of(site.centre);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for &j in cells.get(&(cx + dx, cy + dy)).into_iter().flatten() {
                    let other = &seen[j];
                    let d = other.centre.distance(site.centre);
                    if d < MIN_CENTRE_DISTANCE_MM {
                        return Err(paf.error(
                            &site.key,
                            format!(
                                "{} {} (line {}) and {} {} (line {}) have centres {d:.3} mm apart; centres closer than {MIN_CENTRE_DISTANCE_MM} mm (half the {PITCH} mm grid pitch) cannot both hold a unit",
                                other.what,
                                other.id,
                                line(&other.key),
                                site.what,
                                site.id,
                                line(&site.key),
                            ),
                        ));
                    }
                }
            }
        }
        cells.entry((cx, cy)).or_default().push(seen.len());
        seen.push(site);
    }
    if let Some(far) = seen
        .iter()
        .max_by(|a, b| a.centre.norm().total_cmp(&b.centre.norm()))
        && far.centre.norm() > layout.params.curvature_radius
    {
        return Err(paf.error(
            "INS.POS.CURVRAD",
            format!(
                "radius of curvature {} mm is smaller than the farthest centre, {} {} at {:.3} mm (line {}): no sphere that small holds the plate",
                number(layout.params.curvature_radius),
                far.what,
                far.id,
                far.centre.norm(),
                line(&far.key)
            ),
        ));
    }
    Ok(())
}
