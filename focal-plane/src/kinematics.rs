//! Arm kinematics (seed eq. 1) and unit conversions (spec §6.1).
//!
//! Angles are the driver's conventional degrees: alpha −180° at its datum (step 0), beta
//! 0° at its datum with the beta arm folded back over the alpha arm, so the fibre sits
//! |L2 − L1| = 9 mm from the centre.
//!
//! Orientation in the layout's focal-plane frame, fixed by the real data rather than
//! assumed:
//! - the alpha arm points along `ALPHA_ZERO_DIRECTION + orientation − alpha` and the beta
//!   arm along the alpha arm's direction + 180° − beta: both angles turn *clockwise* in
//!   the layout frame (positive steps are anti-clockwise seen from the motors' side, the
//!   layout is seen from the other side);
//! - `ALPHA_ZERO_DIRECTION` = 90°: the layout's default fibre positions (alpha 0°, beta
//!   0°) all lie 9 mm from their centres at −90°;
//! - right-armed (the target files' `R`) is beta > 0. Under this model the real fields'
//!   parities are all reachable — no `R` target needs beta beyond the +150° limit while
//!   77 `L` targets of field 1 need beta below −150° — and give 2–3× fewer zone overlaps
//!   than the opposite elbow side. The counter-clockwise model fits neither.

use crate::geometry::Point;
use crate::layout::PositionerParams;

/// Focal-plane direction of an alpha arm at conventional 0° with orientation 0.
pub const ALPHA_ZERO_DIRECTION: f64 = 90.0;
/// Alpha motor steps per degree (gear ratio 2050.175633, 20 steps per turn).
pub const ALPHA_STEPS_PER_DEGREE: f64 = 20.0 * 2050.175633 / 360.0;
/// Beta motor steps per degree (gear ratio 1517.662482).
pub const BETA_STEPS_PER_DEGREE: f64 = 20.0 * 1517.662482 / 360.0;
/// Conventional alpha angle at step count 0.
pub const ALPHA_DATUM_DEG: f64 = -180.0;
/// Conventional beta angle at step count 0.
pub const BETA_DATUM_DEG: f64 = 0.0;
/// SAFE: |beta| at most this (seed §2.4).
pub const SAFE_BETA_DEG: f64 = 20.0;

/// Conventional alpha degrees of a step count.
pub fn alpha_deg(steps: i32) -> f64 {
    steps as f64 / ALPHA_STEPS_PER_DEGREE + ALPHA_DATUM_DEG
}

/// Conventional beta degrees of a step count.
pub fn beta_deg(steps: i32) -> f64 {
    steps as f64 / BETA_STEPS_PER_DEGREE + BETA_DATUM_DEG
}

/// Conventional angles of step counts (alpha, beta).
pub fn angles_of_steps(steps: [i32; 2]) -> ArmAngles {
    ArmAngles {
        alpha: alpha_deg(steps[0]),
        beta: beta_deg(steps[1]),
    }
}

/// A turn of both arms (degrees) in motor steps, e.g. for a calibration move.
pub fn turn_steps(alpha_deg: f64, beta_deg: f64) -> [i32; 2] {
    [
        (alpha_deg * ALPHA_STEPS_PER_DEGREE).round() as i32,
        (beta_deg * BETA_STEPS_PER_DEGREE).round() as i32,
    ]
}

/// Nearest alpha step count of an angle.
pub fn alpha_steps(deg: f64) -> i32 {
    ((deg - ALPHA_DATUM_DEG) * ALPHA_STEPS_PER_DEGREE).round() as i32
}

/// Nearest beta step count of an angle.
pub fn beta_steps(deg: f64) -> i32 {
    ((deg - BETA_DATUM_DEG) * BETA_STEPS_PER_DEGREE).round() as i32
}

/// Which side the elbow is on for a target: the two inverse-kinematics solutions, named
/// as in the MOONS target files (see the module docs for how the sign was settled).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Parity {
    /// Beta angle negative.
    Left,
    /// Beta angle positive.
    Right,
}

impl Parity {
    /// The other parity.
    pub fn other(self) -> Parity {
        match self {
            Parity::Left => Parity::Right,
            Parity::Right => Parity::Left,
        }
    }
}

/// Arm angles in conventional degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmAngles {
    /// Alpha (deg).
    pub alpha: f64,
    /// Beta (deg).
    pub beta: f64,
}

/// The geometry of one FPU: where it is and how it is built.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arms {
    /// Centre (mm).
    pub centre: Point,
    /// As-assembled orientation (deg).
    pub orientation: f64,
    /// Alpha arm length (mm).
    pub l1: f64,
    /// Beta arm length (mm).
    pub l2: f64,
    /// Alpha limits (deg).
    pub alpha_limits: (f64, f64),
    /// Beta limits (deg).
    pub beta_limits: (f64, f64),
}

fn unit_vector(deg: f64) -> Point {
    let r = deg.to_radians();
    Point::new(r.cos(), r.sin())
}

impl Arms {
    /// The arms of a unit with the layout's common parameters.
    pub fn new(params: &PositionerParams, centre: Point, orientation: f64) -> Arms {
        Arms {
            centre,
            orientation,
            l1: params.length1,
            l2: params.length2,
            alpha_limits: params.alpha_limits,
            beta_limits: params.beta_limits,
        }
    }

    /// The arms of every unit of a layout, in layout order.
    pub fn of_layout(layout: &crate::layout::Layout) -> Vec<Arms> {
        layout
            .units
            .iter()
            .map(|u| Arms::new(&layout.params, u.centre, u.orientation))
            .collect()
    }

    /// Focal-plane direction of the alpha arm (deg).
    pub fn alpha_direction(&self, alpha: f64) -> f64 {
        ALPHA_ZERO_DIRECTION + self.orientation - alpha
    }

    /// Focal-plane direction of the beta arm, elbow to fibre (deg).
    pub fn beta_direction(&self, a: ArmAngles) -> f64 {
        self.alpha_direction(a.alpha) + 180.0 - a.beta
    }

    /// The elbow (end of the alpha arm).
    pub fn elbow(&self, a: ArmAngles) -> Point {
        self.centre + unit_vector(self.alpha_direction(a.alpha)) * self.l1
    }

    /// The fibre (end of the beta arm), seed eq. 1.
    pub fn fibre(&self, a: ArmAngles) -> Point {
        self.elbow(a) + unit_vector(self.beta_direction(a)) * self.l2
    }

    /// The same arms with their limits narrowed to the given ranges (degrees).
    pub fn restricted(self, alpha: (f64, f64), beta: (f64, f64)) -> Arms {
        let cut = |a: (f64, f64), b: (f64, f64)| (a.0.max(b.0), a.1.min(b.1));
        Arms {
            alpha_limits: cut(self.alpha_limits, alpha),
            beta_limits: cut(self.beta_limits, beta),
            ..self
        }
    }

    /// Whether angles are inside the travel limits.
    pub fn within_limits(&self, a: ArmAngles) -> bool {
        let (alo, ahi) = self.alpha_limits;
        let (blo, bhi) = self.beta_limits;
        (alo..=ahi).contains(&a.alpha) && (blo..=bhi).contains(&a.beta)
    }

    /// Whether a point lies in the patrol annulus.
    pub fn reaches(&self, target: Point) -> bool {
        let d = target.distance(self.centre);
        let tol = 1e-9;
        d >= (self.l2 - self.l1).abs() - tol && d <= self.l1 + self.l2 + tol
    }

    /// Arm angles that put the fibre on `target` with the given parity, inside the travel
    /// limits; `None` if unreachable.
    pub fn inverse(&self, target: Point, parity: Parity) -> Option<ArmAngles> {
        if !self.reaches(target) {
            return None;
        }
        let f = target - self.centre;
        let d2 = f.x * f.x + f.y * f.y;
        let cos_b = ((self.l1 * self.l1 + self.l2 * self.l2 - d2) / (2.0 * self.l1 * self.l2))
            .clamp(-1.0, 1.0);
        let b = cos_b.acos().to_degrees();
        let beta = match parity {
            Parity::Right => b,
            Parity::Left => -b,
        };
        // f = l1·u(A) + l2·u(A + 180° − β) = u(A) · (l1 − l2·e^{−iβ}),
        // so A = arg f − arg(l1 − l2·e^{−iβ}).
        let br = beta.to_radians();
        let k = Point::new(self.l1 - self.l2 * br.cos(), self.l2 * br.sin());
        let direction = f.angle_deg() - k.angle_deg();
        let alpha = wrap_into(
            ALPHA_ZERO_DIRECTION + self.orientation - direction,
            self.alpha_limits.0,
        );
        let a = ArmAngles { alpha, beta };
        self.within_limits(a).then_some(a)
    }
}

/// Distance (mm) from the fibre, towards the elbow, of the metrology target on the beta
/// arm: with the fibre it gives the arm's direction, hence both angles unambiguously.
pub const METROLOGY_BASELINE_MM: f64 = 8.0;

impl Arms {
    /// The metrology target on the beta arm.
    pub fn metrology_target(&self, a: ArmAngles) -> Point {
        self.fibre(a) - unit_vector(self.beta_direction(a)) * METROLOGY_BASELINE_MM
    }

    /// Arm angles from a metrology measurement of the fibre and the metrology target:
    /// the two points give the beta arm's direction, hence the elbow and both angles;
    /// a few Gauss–Newton steps then fit both points at once. `None` if the measurement
    /// is no configuration of this FPU (more than 0.5 mm off). Where a travel range spans
    /// a full turn, angles within 0.5° beyond its low end are read at that end.
    pub fn from_metrology(&self, fibre: Point, target: Point) -> Option<ArmAngles> {
        let axis = fibre - target;
        if axis.norm() < 1e-6 {
            return None;
        }
        let beta_dir = axis.angle_deg();
        let elbow = fibre - unit_vector(beta_dir) * self.l2;
        let alpha_dir = (elbow - self.centre).angle_deg();
        // Angles wrap into their travel range, the unreachable gap split evenly on both
        // sides (noise can put an arm at a limit a hair beyond it).
        let low = |(lo, hi): (f64, f64)| lo - ((360.0 - (hi - lo)) / 2.0).max(0.5);
        let mut a = ArmAngles {
            alpha: wrap_into(
                ALPHA_ZERO_DIRECTION + self.orientation - alpha_dir,
                low(self.alpha_limits),
            ),
            beta: wrap_into(alpha_dir + 180.0 - beta_dir, low(self.beta_limits)),
        };
        let residual = |a: ArmAngles| {
            let (f, t) = (self.fibre(a) - fibre, self.metrology_target(a) - target);
            [f.x, f.y, t.x, t.y]
        };
        for _ in 0..6 {
            let r = residual(a);
            let h = 1e-4;
            let ja = residual(ArmAngles {
                alpha: a.alpha + h,
                ..a
            });
            let jb = residual(ArmAngles {
                beta: a.beta + h,
                ..a
            });
            let (mut aa, mut ab, mut bb, mut ar, mut br) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for k in 0..4 {
                let (da, db) = ((ja[k] - r[k]) / h, (jb[k] - r[k]) / h);
                aa += da * da;
                ab += da * db;
                bb += db * db;
                ar += da * r[k];
                br += db * r[k];
            }
            let det = aa * bb - ab * ab;
            if det.abs() < 1e-12 {
                break;
            }
            a.alpha -= (bb * ar - ab * br) / det;
            a.beta -= (aa * br - ab * ar) / det;
        }
        let r = residual(a);
        if r.iter().map(|v| v * v).sum::<f64>().sqrt() > 0.5 {
            return None;
        }
        Some(a)
    }
}

/// `deg` shifted by whole turns into `[low, low + 360)`.
fn wrap_into(deg: f64, low: f64) -> f64 {
    low + (deg - low).rem_euclid(360.0)
}

/// Outer radius of the local patrol area (mm, seed §2.1): inside it an FPU cannot touch a
/// neighbour that is inside its own.
pub const LOCAL_PATROL_RADIUS: f64 = 12.5;

impl Arms {
    /// Whether the fibre is inside the local patrol area (|L2 − L1| .. 12.5 mm).
    pub fn in_local_patrol_area(&self, a: ArmAngles) -> bool {
        self.fibre(a).distance(self.centre) <= LOCAL_PATROL_RADIUS + 1e-9
    }
}

/// SAFE (seed §2.4): beta within ±20° of its datum.
pub fn is_safe(a: ArmAngles) -> bool {
    a.beta.abs() <= SAFE_BETA_DEG
}
