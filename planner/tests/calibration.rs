//! Gearbox calibration tables: the fit recovers a smooth harmonic error curve, the
//! inversion inverts, a zero table changes nothing, calibrated counts are clamped into the
//! ranges, and a target is reached by the other parity when the range cuts the first short.

use focal_plane::kinematics;
use planner::model::calibration::{self, ArmTable, FpuCalibration};
use proptest::prelude::*;

/// A smooth gearbox-like error (deg) over a beta-like range: three harmonics of the
/// output turn and a constant scale error, zero at the datum (0°).
fn curve(a: [f64; 3], phase: [f64; 3], scale: f64) -> impl Fn(f64) -> f64 {
    move |x: f64| {
        let th = x.to_radians();
        let e = |t: f64| {
            scale * t
                + (0..3)
                    .map(|k| a[k] * ((k as f64 + 1.0) * t + phase[k]).sin())
                    .sum::<f64>()
        };
        e(th) - e(0.0)
    }
}

fn zero_table() -> FpuCalibration {
    FpuCalibration {
        arms: [
            ArmTable::zero(ArmTable::knots_over(-180.0, 159.0, 12)),
            ArmTable::zero(ArmTable::knots_over(-179.0, 141.0, 12)),
        ],
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn the_fit_recovers_a_smooth_harmonic_curve(
        a0 in -0.1f64..0.1, a1 in -0.05f64..0.05, a2 in -0.025f64..0.025,
        p0 in 0.0f64..6.3, p1 in 0.0f64..6.3, p2 in 0.0f64..6.3,
        scale in -1e-4f64..1e-4,
    ) {
        let e = curve([a0, a1, a2], [p0, p1, p2], scale);
        // 40 noise-free samples over the range, a table of 24 knots.
        let samples: Vec<(f64, f64)> = (0..40)
            .map(|k| -179.0 + 320.0 * k as f64 / 39.0)
            .map(|x| (x, x + e(x)))
            .collect();
        let knots = ArmTable::knots_over(-179.0, 141.0, 24);
        let (t, rms) = calibration::fit(&samples, &knots);
        prop_assert!(rms < 2e-3, "residual {rms}°");
        // Between the samples too: the curve within 0.004° (a 0.1° curve, 14° knots).
        for k in 0..200 {
            let x = -179.0 + 320.0 * k as f64 / 199.0;
            prop_assert!((t.error(x) - e(x)).abs() < 4e-3, "at {x}: {} vs {}", t.error(x), e(x));
        }
    }

    #[test]
    fn commanded_for_inverts_the_table(
        a0 in -0.2f64..0.2, a1 in -0.1f64..0.1, p0 in 0.0f64..6.3, p1 in 0.0f64..6.3,
        wanted in -179.0f64..141.0,
    ) {
        let e = curve([a0, a1, 0.0], [p0, p1, 0.0], 0.0);
        let knots = ArmTable::knots_over(-179.0, 141.0, 16);
        let values = knots.iter().map(|&x| e(x)).collect();
        let t = ArmTable { knots, values };
        let n = t.commanded_for(wanted);
        prop_assert!((t.true_of(n) - wanted).abs() < 1e-9, "{} vs {wanted}", t.true_of(n));
    }

    #[test]
    fn a_zero_table_leaves_steps_as_they_are(
        alpha in 0i32..((339.0 * kinematics::ALPHA_STEPS_PER_DEGREE) as i32),
        beta in -((179.0 * kinematics::BETA_STEPS_PER_DEGREE) as i32)..((141.0 * kinematics::BETA_STEPS_PER_DEGREE) as i32),
    ) {
        prop_assert_eq!(calibration::calibrated_steps(&zero_table(), [alpha, beta]), [alpha, beta]);
    }
}

#[test]
fn noisy_samples_fit_to_about_their_noise() {
    let e = curve([0.067, 0.036, 0.018], [0.3, 2.0, 4.0], 2.7e-5);
    // A deterministic ±0.005° "noise".
    let noise = |k: usize| 0.005 * (((k * 7919) % 101) as f64 / 50.0 - 1.0);
    let samples: Vec<(f64, f64)> = (0..60)
        .map(|k| {
            let x = -179.0 + 320.0 * k as f64 / 59.0;
            (x, x + e(x) + noise(k))
        })
        .collect();
    let (t, rms) = calibration::fit(&samples, &ArmTable::knots_over(-179.0, 141.0, 16));
    assert!(rms < 0.005, "residual {rms}°");
    let worst = (0..100)
        .map(|k| -179.0 + 320.0 * k as f64 / 99.0)
        .map(|x| (t.error(x) - e(x)).abs())
        .fold(0.0, f64::max);
    assert!(worst < 0.01, "worst {worst}°");
}

#[test]
fn the_table_is_flat_beyond_its_ends_and_linear_between_knots() {
    let t = ArmTable {
        knots: vec![0.0, 10.0, 20.0],
        values: vec![0.1, -0.1, 0.3],
    };
    assert_eq!(t.error(-5.0), 0.1);
    assert_eq!(t.error(25.0), 0.3);
    assert!((t.error(5.0) - 0.0).abs() < 1e-12);
    assert!((t.error(15.0) - 0.1).abs() < 1e-12);
    // No samples: a zero table.
    let (z, rms) = calibration::fit(&[], &[0.0, 1.0]);
    assert_eq!((z.values, rms), (vec![0.0, 0.0], 0.0));
}

#[test]
fn calibrated_counts_shift_by_the_table_and_clamp_into_the_ranges() {
    // A table that says alpha runs 0.1° ahead and beta 0.1° behind everywhere.
    let ahead = FpuCalibration {
        arms: [
            ArmTable {
                knots: vec![-180.0, 159.0],
                values: vec![0.1, 0.1],
            },
            ArmTable {
                knots: vec![-179.3, 141.0],
                values: vec![-0.1, -0.1],
            },
        ],
    };
    let p = |deg: [f64; 2]| {
        [
            kinematics::alpha_steps(deg[0]),
            kinematics::beta_steps(deg[1]),
        ]
    };
    let ranges = [(-180.0, 159.0), (-179.3, 141.0)];
    // (Within a step: the target's own counts were rounded once already.)
    let (got, want) = (
        calibration::calibrated_within(&ahead, p([0.0, 30.0]), ranges),
        p([-0.1, 30.1]),
    );
    assert!(
        (got[0] - want[0]).abs() <= 1 && (got[1] - want[1]).abs() <= 1,
        "{got:?} {want:?}"
    );
    // Beta 141.1° is beyond the driver's 141°: clamped to the last count inside.
    let b = calibration::calibrated_within(&ahead, p([0.0, 141.0]), ranges)[1];
    assert!(
        kinematics::beta_deg(b) <= 141.0 && kinematics::beta_deg(b + 1) > 141.0,
        "{b}"
    );
    // A zero table: unchanged.
    assert_eq!(
        calibration::calibrated_within(&zero_table(), p([10.0, 10.0]), ranges),
        p([10.0, 10.0])
    );
}

/// A target at the end of beta's range on one elbow parity, on an FPU whose beta runs
/// behind: the counts that would truly put it there lie past the range, so the clamp
/// leaves it short — but the other parity reaches it. [`calibration::counts_reaching`]
/// (which both the planners' targets and the verifier's "out of reach" use) takes the
/// other parity, and a target no parity reaches is `None`. (Issue 30: the two once
/// disagreed, and a full-grid observation with measured tables failed verification.)
#[test]
fn counts_reaching_takes_the_other_parity_when_the_range_cuts_the_first_short() {
    use focal_plane::kinematics::{ArmAngles, Parity};
    let inst =
        planner::instrument::Instrument::of(focal_plane::grid::moons_like().central(7)).unwrap();
    let arms = &inst.geometry.arms[0];
    let tol = inst.verifier.tolerance_mm();
    // Beta truly 0.5° behind its counts everywhere.
    let behind = FpuCalibration {
        arms: [
            ArmTable::zero(vec![-180.0, 159.0]),
            ArmTable {
                knots: vec![-179.3, 141.0],
                values: vec![-0.5, -0.5],
            },
        ],
    };
    let edge = ArmAngles {
        alpha: -60.0,
        beta: arms.beta_limits.1 - 0.05,
    };
    let t = arms.fibre(edge);
    // Nominal: the chosen parity (beta positive) reaches it.
    let flat = zero_table();
    let c = calibration::counts_reaching(arms, &flat, t, Parity::Right, tol).unwrap();
    assert!(kinematics::beta_deg(c[1]) > 0.0, "{c:?}");
    // Behind: the clamp would leave beta 0.45° short, the other parity brings it.
    let c = calibration::counts_reaching(arms, &behind, t, Parity::Right, tol).unwrap();
    assert!(kinematics::beta_deg(c[1]) < 0.0, "{c:?}");
    assert!(arms.fibre(behind.true_angles(c)).distance(t) <= tol);
    let short = calibration::calibrated_within(
        &behind,
        planner::problem::steps_of(edge),
        [arms.alpha_limits, arms.beta_limits],
    );
    assert!(arms.fibre(behind.true_angles(short)).distance(t) > tol);
    // Beyond the arms' reach: no parity.
    let far = arms.centre + focal_plane::Point::new(100.0, 0.0);
    assert_eq!(
        calibration::counts_reaching(arms, &behind, far, Parity::Right, tol),
        None
    );
}
