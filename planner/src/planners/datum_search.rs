//! The datum search in the model: the way the firmware takes an FPU to its datum switches,
//! and whether that way passes a fixed obstacle.
//!
//! A search steps both arms together, one step per tick each, towards their switches at
//! counts 0, each arm stopping there (it runs a step or two into the switch band and back
//! to the release edge, which the pair test's clearance covers). The firmware watches its
//! collision circuit while it searches, but a contact already made breaks a fibre: the
//! controller checks the way before it sends the search. Working neighbours are SAFE when
//! a datum is allowed, and folded FPUs cannot touch each other; a locked or silent
//! neighbour may stand anywhere.

use crate::model::geometry::Geometry;
use crate::model::safety::{Track, pair_safe};

/// Steps of the modelled path per segment: fine enough that the pair test does not refuse
/// a search that starts a few thousandths of a millimetre from its obstacle.
const SEGMENT_STEPS: i32 = 16;

/// The steps, segment by segment, of a datum search from `at` (true steps).
pub fn search_steps(at: [i32; 2]) -> Vec<[i32; 2]> {
    let mut p = at;
    let mut steps = Vec::new();
    while p != [0, 0] {
        let s = p.map(|v| (-v).clamp(-SEGMENT_STEPS, SEGMENT_STEPS));
        p = [p[0] + s[0], p[1] + s[1]];
        steps.push(s);
    }
    steps
}

/// A datum search that would meet a fixed obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Blocked {
    /// The FPU whose search it is.
    pub fpu: usize,
    /// The fixed neighbour on its way.
    pub obstacle: usize,
}

/// The first of `movers` whose datum search from `at` would come nearer a `fixed`
/// neighbour than the zones allow, with that neighbour.
pub fn first_blocked(
    g: &Geometry,
    at: &[[i32; 2]],
    movers: &[usize],
    fixed: &[bool],
) -> Option<Blocked> {
    movers.iter().find_map(|&fpu| {
        let mut obstacles = g.reach[fpu]
            .iter()
            .copied()
            .filter(|&j| fixed[j])
            .peekable();
        obstacles.peek()?;
        let search = Track::new(g, fpu, at[fpu], &search_steps(at[fpu]));
        obstacles
            .find(|&j| !pair_safe(g, &search, &Track::new(g, j, at[j], &[])))
            .map(|obstacle| Blocked { fpu, obstacle })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::instrument::Instrument;
    use focal_plane::kinematics;

    #[test]
    fn a_search_steps_both_arms_together_and_ends_at_the_datum() {
        let at = [40, -37];
        let steps = search_steps(at);
        assert_eq!(steps, vec![[-16, 16], [-16, 16], [-8, 5]]);
        assert!(search_steps([0, 0]).is_empty());
    }

    /// Separation (mm) of `a` folded at `alpha_deg` from `b` at `pose`.
    fn apart(g: &Geometry, a: usize, alpha_deg: f64, b: usize, pose: [i32; 2]) -> f64 {
        let at_a = [kinematics::alpha_steps(alpha_deg), 0];
        crate::planners::recovery::separation(g, a, at_a, b, pose)
    }

    #[test]
    fn a_search_that_sweeps_into_a_fixed_neighbour_is_blocked_and_one_clear_of_it_is_not() {
        let inst = Instrument::of(focal_plane::grid::moons_like().central(7)).unwrap();
        let g = &inst.geometry;
        let (a, b) = (0, g.reach[0][0]);
        let alphas = |hi: f64| {
            (0..)
                .map(|k| -180.0 + 0.5 * k as f64)
                .take_while(move |&x| x <= hi)
        };
        // A pose of `b` turned out over the circle `a` sweeps folded, and an alpha of `a`
        // clear of it whose search (alpha down to −180°) passes through it.
        let poses = (0..72).flat_map(|k| {
            [150.0, 120.0, 90.0].map(|beta| {
                [
                    kinematics::alpha_steps(-180.0 + 5.0 * k as f64),
                    kinematics::beta_steps(beta),
                ]
            })
        });
        let (pose, blocked_from, clear_from) = poses
            .filter_map(|pose| {
                let touching = alphas(159.0).find(|&x| apart(g, a, x, b, pose) <= 0.0)?;
                let blocked =
                    alphas(159.0).find(|&x| x > touching && apart(g, a, x, b, pose) > 0.5)?;
                let clear = alphas(touching)
                    .take_while(|&x| apart(g, a, x, b, pose) > 0.5)
                    .last()
                    .filter(|&x| x > -175.0)?;
                Some((pose, blocked, clear))
            })
            .next()
            .expect("a neighbour's pose reaching into the folded circle, not at the datum");
        let at = |alpha: f64| {
            let mut at = vec![[0, 0]; g.len()];
            at[a] = [kinematics::alpha_steps(alpha), 0];
            at[b] = pose;
            at
        };
        let mut fixed = vec![false; g.len()];
        fixed[b] = true;
        assert_eq!(
            first_blocked(g, &at(blocked_from), &[a], &fixed),
            Some(Blocked {
                fpu: a,
                obstacle: b
            }),
            "from alpha {blocked_from}° past {pose:?}"
        );
        assert_eq!(first_blocked(g, &at(clear_from), &[a], &fixed), None);
        // The same neighbour working is not an obstacle of the search (it is SAFE when a
        // datum runs, so it never stands there).
        fixed[b] = false;
        assert_eq!(first_blocked(g, &at(blocked_from), &[a], &fixed), None);
    }
}
