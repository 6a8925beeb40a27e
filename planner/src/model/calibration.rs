//! Gearbox calibration tables (seed §5.2: the test rig "produced a gearbox calibration
//! lookup table per FPU that the software uses for the final adjustments").
//!
//! A table holds, per FPU and arm, the arm's angle error (degrees, *true − nominal*) as a
//! function of the *nominal* (commanded) arm angle: the angle the step counts say,
//! [`kinematics::alpha_deg`] / [`kinematics::beta_deg`]. Between knots the error is
//! interpolated linearly; beyond the first and last knot it is held flat.
//!
//! [`fit`] builds a table from samples (nominal, measured) by least squares over the knot
//! values (each sample weighs on the two knots around it with its hat-function weights),
//! with a small penalty on the second differences of the knot values
//! ([`SMOOTHNESS`] per knot spacing, relative to one sample's weight): knots no sample
//! reaches are filled in smoothly instead of left free, and the camera's noise is not
//! followed into wiggles. The normal equations are solved by Cholesky (a few dozen knots).
//!
//! [`ArmTable::commanded_for`] inverts the table: the nominal angle whose true angle is
//! the one wanted, `n + e(n) = t`, by fixed-point iteration `n ← t − e(n)` (the error is a
//! fraction of a degree and changes slowly with the angle, so it contracts at once).
//! [`calibrated_steps`] and [`calibrated_within`] turn target step counts into the counts
//! to command; [`counts_reaching`] turns a target point into them, either elbow parity,
//! and says when none reaches it (the planners and the verifier both ask it).
//!
//! Pure: no I/O. The controller measures and stores the tables (its status database).

use serde::{Deserialize, Serialize};

use focal_plane::kinematics;

/// Weight of the second-difference penalty of [`fit`], relative to one sample.
pub const SMOOTHNESS: f64 = 1e-3;

/// Fixed-point iterations of [`ArmTable::commanded_for`] at most.
pub const INVERT_ITERATIONS: usize = 50;

/// One arm's table: the error (deg, true − nominal) at each knot (nominal deg).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmTable {
    /// Nominal arm angles (conventional degrees), strictly increasing.
    pub knots: Vec<f64>,
    /// The error at each knot (degrees, true − nominal).
    pub values: Vec<f64>,
}

/// One FPU's tables: alpha, beta.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FpuCalibration {
    /// Alpha's table, then beta's.
    pub arms: [ArmTable; 2],
}

impl ArmTable {
    /// A table of zero error at `knots`.
    pub fn zero(knots: Vec<f64>) -> ArmTable {
        let values = vec![0.0; knots.len()];
        ArmTable { knots, values }
    }

    /// `n` knots evenly spaced from `lo` to `hi` (both included; at least 2).
    pub fn knots_over(lo: f64, hi: f64, n: usize) -> Vec<f64> {
        let n = n.max(2);
        (0..n)
            .map(|k| lo + (hi - lo) * k as f64 / (n - 1) as f64)
            .collect()
    }

    /// The error (deg) at nominal angle `nominal_deg`: linear between knots, flat beyond
    /// the ends; zero for a table without knots.
    pub fn error(&self, nominal_deg: f64) -> f64 {
        let (k, v) = (&self.knots, &self.values);
        match k.len() {
            0 => 0.0,
            _ if nominal_deg <= k[0] => v[0],
            n if nominal_deg >= k[n - 1] => v[n - 1],
            _ => {
                let i = k.partition_point(|&x| x <= nominal_deg) - 1;
                let t = (nominal_deg - k[i]) / (k[i + 1] - k[i]);
                v[i] + t * (v[i + 1] - v[i])
            }
        }
    }

    /// The true angle of nominal angle `nominal_deg`.
    pub fn true_of(&self, nominal_deg: f64) -> f64 {
        nominal_deg + self.error(nominal_deg)
    }

    /// The nominal angle to command for the arm to be truly at `true_deg`: solves
    /// `n + e(n) = t` by fixed-point iteration from `n = t` (at most
    /// [`INVERT_ITERATIONS`], until it moves less than 10⁻¹⁰°).
    pub fn commanded_for(&self, true_deg: f64) -> f64 {
        let mut n = true_deg;
        for _ in 0..INVERT_ITERATIONS {
            let next = true_deg - self.error(n);
            let done = (next - n).abs() < 1e-10;
            n = next;
            if done {
                break;
            }
        }
        n
    }

    /// Largest |error| of the table (deg).
    pub fn max_abs(&self) -> f64 {
        self.values.iter().fold(0.0, |m, v| m.max(v.abs()))
    }
}

impl FpuCalibration {
    /// The true arm angles of the step counts `steps` (each arm's [`ArmTable::true_of`]
    /// of its nominal angle).
    pub fn true_angles(&self, steps: [i32; 2]) -> kinematics::ArmAngles {
        let nominal = kinematics::angles_of_steps(steps);
        kinematics::ArmAngles {
            alpha: self.arms[0].true_of(nominal.alpha),
            beta: self.arms[1].true_of(nominal.beta),
        }
    }
}

/// Fits a table at `knots` (nominal deg, strictly increasing, at least 2) to `samples`
/// `(nominal_deg, measured_deg)`: least squares over the knot values with the
/// [`SMOOTHNESS`] penalty (see the module docs). Returns the table and the rms residual
/// (deg) of the samples about it; with no samples, a zero table and a residual of 0.
///
/// # Panics
/// If `knots` has fewer than 2 entries or is not strictly increasing.
pub fn fit(samples: &[(f64, f64)], knots: &[f64]) -> (ArmTable, f64) {
    assert!(knots.len() >= 2, "a table needs at least 2 knots");
    assert!(
        knots.windows(2).all(|w| w[0] < w[1]),
        "knots must be strictly increasing"
    );
    let n = knots.len();
    if samples.is_empty() {
        return (ArmTable::zero(knots.to_vec()), 0.0);
    }
    let zero = ArmTable::zero(knots.to_vec());
    // Normal equations A x = b of Σ (Σ w_k x_k − y)² + λ Σ (x_{k-1} − 2x_k + x_{k+1})².
    let mut a = vec![vec![0.0; n]; n];
    let mut b = vec![0.0; n];
    for &(x, measured) in samples {
        let y = measured - x;
        for (i, wi) in hat_weights(&zero, x) {
            b[i] += wi * y;
            for (j, wj) in hat_weights(&zero, x) {
                a[i][j] += wi * wj;
            }
        }
    }
    let lambda = SMOOTHNESS * samples.len() as f64 / n as f64;
    for k in 1..n.saturating_sub(1) {
        let d = [(k - 1, 1.0), (k, -2.0), (k + 1, 1.0)];
        for &(i, ci) in &d {
            for &(j, cj) in &d {
                a[i][j] += lambda * ci * cj;
            }
        }
    }
    // A tiny ridge keeps the system definite with samples at one place only.
    for (i, row) in a.iter_mut().enumerate() {
        row[i] += 1e-12 * (1.0 + row[i]);
    }
    let values = cholesky_solve(a, b);
    let table = ArmTable {
        knots: knots.to_vec(),
        values,
    };
    let ss: f64 = samples
        .iter()
        .map(|&(x, m)| (table.true_of(x) - m).powi(2))
        .sum();
    let rms = (ss / samples.len() as f64).sqrt();
    (table, rms)
}

/// The knots a nominal angle weighs on and their weights (one or two, summing to 1).
fn hat_weights(t: &ArmTable, x: f64) -> Vec<(usize, f64)> {
    let k = &t.knots;
    let n = k.len();
    if x <= k[0] {
        return vec![(0, 1.0)];
    }
    if x >= k[n - 1] {
        return vec![(n - 1, 1.0)];
    }
    let i = k.partition_point(|&v| v <= x) - 1;
    let f = (x - k[i]) / (k[i + 1] - k[i]);
    vec![(i, 1.0 - f), (i + 1, f)]
}

/// Solves the symmetric positive definite `a x = b`.
#[allow(clippy::needless_range_loop)]
fn cholesky_solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for j in 0..n {
        let mut d = a[j][j];
        for k in 0..j {
            d -= a[j][k] * a[j][k];
        }
        let d = d.max(1e-300).sqrt();
        a[j][j] = d;
        for i in j + 1..n {
            let mut s = a[i][j];
            for k in 0..j {
                s -= a[i][k] * a[j][k];
            }
            a[i][j] = s / d;
        }
    }
    for i in 0..n {
        for k in 0..i {
            b[i] -= a[i][k] * b[k];
        }
        b[i] /= a[i][i];
    }
    for i in (0..n).rev() {
        for k in i + 1..n {
            b[i] -= a[k][i] * b[k];
        }
        b[i] /= a[i][i];
    }
    b
}

/// The step counts to command for an FPU to be truly at the angles `steps` name
/// (nominally): each arm's [`ArmTable::commanded_for`], rounded to the nearest step.
pub fn calibrated_steps(table: &FpuCalibration, steps: [i32; 2]) -> [i32; 2] {
    let alpha = table.arms[0].commanded_for(kinematics::alpha_deg(steps[0]));
    let beta = table.arms[1].commanded_for(kinematics::beta_deg(steps[1]));
    [kinematics::alpha_steps(alpha), kinematics::beta_steps(beta)]
}

/// [`calibrated_steps`] **clamped** into `ranges` (alpha, beta, degrees: the ranges the
/// planning keeps to): a target within a fraction of a degree of a range end whose
/// correction would leave the range is commanded to the end instead, so no calibration
/// ever sends an arm where plans may not go (it then lands that fraction short;
/// [`counts_reaching`] judges whether that is still within the tolerance).
pub fn calibrated_within(
    table: &FpuCalibration,
    steps: [i32; 2],
    ranges: [(f64, f64); 2],
) -> [i32; 2] {
    let c = calibrated_steps(table, steps);
    [
        clamp_steps(
            c[0],
            ranges[0],
            kinematics::alpha_steps,
            kinematics::alpha_deg,
        ),
        clamp_steps(
            c[1],
            ranges[1],
            kinematics::beta_steps,
            kinematics::beta_deg,
        ),
    ]
}

/// The counts, of either elbow parity (`first` tried first), that truly put the fibre of
/// an FPU with `arms` and `table` within `tolerance_mm` of `t`, clamped into the arms'
/// limits; `None` when no parity does. The planners' targets ([`crate::Instrument`]) and
/// the verifier's judgement of "out of reach" both come from here, so they cannot
/// disagree about which targets a calibrated FPU can reach.
pub fn counts_reaching(
    arms: &kinematics::Arms,
    table: &FpuCalibration,
    t: focal_plane::Point,
    first: kinematics::Parity,
    tolerance_mm: f64,
) -> Option<[i32; 2]> {
    [first, first.other()].into_iter().find_map(|p| {
        let a = arms.inverse(t, p)?;
        let nominal = [
            kinematics::alpha_steps(a.alpha),
            kinematics::beta_steps(a.beta),
        ];
        let c = calibrated_within(table, nominal, [arms.alpha_limits, arms.beta_limits]);
        (arms.fibre(table.true_angles(c)).distance(t) <= tolerance_mm).then_some(c)
    })
}

/// `v` clamped to the step counts whose angles lie inside `range` (rounding can put the
/// nearest count of an end a step outside it); `v` unchanged if no count is inside.
fn clamp_steps(v: i32, range: (f64, f64), steps: fn(f64) -> i32, deg: fn(i32) -> f64) -> i32 {
    let (mut lo, mut hi) = (steps(range.0), steps(range.1));
    if deg(lo) < range.0 {
        lo += 1;
    }
    if deg(hi) > range.1 {
        hi -= 1;
    }
    if lo > hi { v } else { v.clamp(lo, hi) }
}
