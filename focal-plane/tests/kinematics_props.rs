//! Inverse kinematics round-trips for both parities over the whole patrol annulus.

use focal_plane::kinematics::{Arms, Parity};
use focal_plane::{Point, grid};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: 5000, ..ProptestConfig::default() })]

    #[test]
    fn inverse_then_forward_lands_on_the_target(
        r in 9.0f64..25.0,
        theta in -180.0f64..180.0,
        orientation in -10.0f64..10.0,
        cx in -400.0f64..400.0,
        cy in -400.0f64..400.0,
    ) {
        let centre = Point::new(cx, cy);
        let arms = Arms::new(&grid::published_params(), centre, orientation);
        let target = centre + Point::from_polar(r, theta);
        let mut found = 0;
        for parity in [Parity::Left, Parity::Right] {
            if let Some(a) = arms.inverse(target, parity) {
                found += 1;
                prop_assert!(arms.within_limits(a));
                prop_assert!(arms.fibre(a).distance(target) < 1e-9, "{parity:?} {a:?}");
                prop_assert_eq!(a.beta > 0.0, parity == Parity::Right);
            }
        }
        // Beta ≤ 150° limits the right-armed solutions near full stretch only.
        prop_assert!(found >= 1);
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 2000,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x5EED_0010),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// Metrology of the fibre and the beta-arm target gives both angles back, exactly
    /// without noise and within 0.5° with 12 µm of noise on each point — also at the
    /// folded position, where the fibre alone cannot tell beta apart.
    #[test]
    fn metrology_of_two_points_gives_both_angles(
        // A travel range of a full turn is ambiguous at its ends: within 0.5° of the top
        // the datum end is taken.
        alpha in -180.0f64..179.5,
        beta in -180.0f64..150.0,
        orientation in -10.0f64..10.0,
        noise in proptest::array::uniform4(-0.012f64..0.012),
    ) {
        let arms = Arms::new(&grid::published_params(), Point::new(12.0, -40.0), orientation);
        let a = focal_plane::kinematics::ArmAngles { alpha, beta };
        let (f, t) = (arms.fibre(a), arms.metrology_target(a));
        let exact = arms.from_metrology(f, t).unwrap();
        prop_assert!((exact.alpha - alpha).abs() < 1e-6 && (exact.beta - beta).abs() < 1e-6, "{exact:?}");
        let noisy = arms
            .from_metrology(f + Point::new(noise[0], noise[1]), t + Point::new(noise[2], noise[3]))
            .unwrap();
        prop_assert!((noisy.alpha - alpha).abs() < 0.5 && (noisy.beta - beta).abs() < 0.5, "{noisy:?} vs {a:?}");
    }
}
