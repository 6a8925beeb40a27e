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
