//! Which travel ranges plans stay inside: the real MOONS grid driver refuses any path that
//! leaves an FPU's safe range (spec §6.1), and those are narrower than the layout's
//! mechanical limits, so plans keep to the driver's ranges unless told otherwise.

use focal_plane::kinematics::{self, Arms};
use focal_plane::layout::Layout;

/// The driver's default alpha safe range (conventional degrees, spec §6.1).
pub const DRIVER_ALPHA: (f64, f64) = (-180.2, 159.0);
/// The driver's default beta safe range (conventional degrees, spec §6.1).
pub const DRIVER_BETA: (f64, f64) = (-179.3, 141.0);

/// One FPU's allowed ranges (degrees): alpha, beta.
pub type ArmRanges = [(f64, f64); 2];

/// Where planned and verified paths may go.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Ranges {
    /// The driver's default safe ranges within the layout's limits (the default).
    #[default]
    Driver,
    /// The layout's mechanical limits only (explicit request: the real driver refuses
    /// such paths unless its per-FPU limits were widened).
    Mechanical,
    /// Per FPU (layout order), e.g. the limits of the status database, within the
    /// layout's limits.
    PerFpu(Vec<ArmRanges>),
}

impl std::str::FromStr for Ranges {
    type Err = String;
    fn from_str(s: &str) -> Result<Ranges, String> {
        match s {
            "driver" => Ok(Ranges::Driver),
            "mechanical" => Ok(Ranges::Mechanical),
            other => Err(format!(
                "unknown travel ranges `{other}` (driver or mechanical)"
            )),
        }
    }
}

impl Ranges {
    /// The arms of every unit of `layout`, limited to these ranges.
    pub fn arms(&self, layout: &Layout) -> Result<Vec<Arms>, String> {
        let arms = Arms::of_layout(layout);
        let per: Vec<ArmRanges> = match self {
            Ranges::Mechanical => return Ok(arms),
            Ranges::Driver => vec![[DRIVER_ALPHA, DRIVER_BETA]; arms.len()],
            Ranges::PerFpu(v) if v.len() == arms.len() => v.clone(),
            Ranges::PerFpu(v) => {
                return Err(format!(
                    "travel ranges for {} FPUs, the layout has {}",
                    v.len(),
                    arms.len()
                ));
            }
        };
        arms.into_iter()
            .zip(per)
            .zip(&layout.units)
            .map(|((a, [al, be]), u)| {
                let ok = |r: (f64, f64)| r.0.is_finite() && r.1.is_finite() && r.0 < r.1;
                if !ok(al) || !ok(be) {
                    return Err(format!(
                        "FPU {}: travel ranges alpha {al:?}, beta {be:?} are not intervals",
                        u.id
                    ));
                }
                let r = a.restricted(al, be);
                if r.alpha_limits.0 >= r.alpha_limits.1 || r.beta_limits.0 >= r.beta_limits.1 {
                    return Err(format!(
                        "FPU {}: travel ranges alpha {al:?}, beta {be:?} leave nothing of the layout's limits",
                        u.id
                    ));
                }
                Ok(r)
            })
            .collect()
    }

    /// A short name for reports.
    pub fn name(&self) -> &'static str {
        match self {
            Ranges::Driver => "the driver's default safe ranges",
            Ranges::Mechanical => "the layout's mechanical limits",
            Ranges::PerFpu(_) => "per-FPU ranges",
        }
    }
}

/// Degrees of `arm` at step count `steps`.
pub fn degrees_of(arm: usize, steps: i64) -> f64 {
    if arm == 0 {
        steps as f64 / kinematics::ALPHA_STEPS_PER_DEGREE + kinematics::ALPHA_DATUM_DEG
    } else {
        steps as f64 / kinematics::BETA_STEPS_PER_DEGREE + kinematics::BETA_DATUM_DEG
    }
}

/// The step count nearest `limit` (degrees) on the inside: the lowest inside a lower
/// limit, the highest inside an upper one. The planners' step ranges
/// ([`crate::planners::engine::Geometry::travel`]) and the verifier's judgement both come
/// from here, so a plan never ends a step beyond what the verifier allows.
pub fn inside_count(arm: usize, limit: f64, lower: bool) -> i64 {
    let (per, datum) = if arm == 0 {
        (
            kinematics::ALPHA_STEPS_PER_DEGREE,
            kinematics::ALPHA_DATUM_DEG,
        )
    } else {
        (
            kinematics::BETA_STEPS_PER_DEGREE,
            kinematics::BETA_DATUM_DEG,
        )
    };
    let x = (limit - datum) * per;
    let mut c = if lower { x.ceil() } else { x.floor() } as i64;
    // Rounding of the product: step to the inside if the count itself falls outside.
    if lower && degrees_of(arm, c) < limit {
        c += 1;
    } else if !lower && degrees_of(arm, c) > limit {
        c -= 1;
    }
    c
}

/// `steps` moved into `arms`' limits by the rounding they may have suffered: an angle
/// inside a limit can round to the count just beyond it (a target on the limit itself).
/// A count further out is left as it is (that is an error the verifier names, not a
/// rounding).
pub fn counts_inside(arms: &Arms, steps: [i32; 2]) -> [i32; 2] {
    let mut c = steps;
    for (arm, (lo, hi)) in [(0, arms.alpha_limits), (1, arms.beta_limits)] {
        let (lo, hi) = (inside_count(arm, lo, true), inside_count(arm, hi, false));
        let v = i64::from(c[arm]);
        if v == lo - 1 || v == hi + 1 {
            c[arm] = v.clamp(lo, hi) as i32;
        }
    }
    c
}
