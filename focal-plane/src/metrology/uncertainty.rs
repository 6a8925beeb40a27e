//! How far a pose solved from a sighting may be from the truth.
//!
//! The camera places each point to about 12 µm, but what that means in degrees depends on
//! the pose: near beta 0 (folded) the fibre and the beta-arm target lie close to the
//! alpha axis, so alpha's lever is short and a few micrometres turn it by a degree.
//! Anything that judges a solved pose (is it within the travel limits? does it agree
//! with the counts?) must allow this much, not a fixed angle.

use super::Sighting;
use crate::geometry::Point;
use crate::kinematics::{ArmAngles, Arms};

/// A sighted point's error that is taken as the worst case: five times the camera's
/// 12 µm repeatability (1σ, per axis).
pub const SIGHTING_ERROR_MM: f64 = 0.06;

/// How far (degrees, alpha and beta) the pose `angles` solved from `sighting` may be
/// from the truth when each coordinate of each sighted point is off by up to `error_mm`
/// independently (`error_mm` being a multiple of the camera's σ, the bound holds to that
/// many σ): with the fibre alone, the error over each arm's lever; with the beta-arm
/// target too, the root sum of squares of each arm's change when one coordinate of one
/// point is moved by `error_mm` and the pose solved again. (Errors of the two points add:
/// the fibre seen one way and the target the other turn the beta arm's direction twice as
/// far as either alone.)
pub fn pose_uncertainty(
    arms: &Arms,
    angles: ArmAngles,
    sighting: &Sighting,
    error_mm: f64,
) -> [f64; 2] {
    let lever = lever_uncertainty(arms, angles, error_mm);
    let Some(target) = sighting.target else {
        return lever;
    };
    let turn = |x: f64| (x + 540.0).rem_euclid(360.0) - 180.0;
    let mut squares = [0.0f64; 2];
    for moved_fibre in [true, false] {
        for (dx, dy) in [(error_mm, 0.0), (0.0, error_mm)] {
            let shift = |p: Point| Point::new(p.x + dx, p.y + dy);
            let (f, t) = if moved_fibre {
                (shift(sighting.fibre), target)
            } else {
                (sighting.fibre, shift(target))
            };
            // (A point moved off every pose leaves the lever's bound.)
            if let Some(a) = arms.from_metrology(f, t) {
                squares[0] += turn(a.alpha - angles.alpha).powi(2);
                squares[1] += turn(a.beta - angles.beta).powi(2);
            }
        }
    }
    [0, 1].map(|k| lever[k].max(squares[k].sqrt()))
}

/// The error over each arm's lever at the fibre (degrees): how far each arm turns to move
/// the fibre by `error_mm`.
fn lever_uncertainty(arms: &Arms, angles: ArmAngles, error_mm: f64) -> [f64; 2] {
    const H: f64 = 0.01;
    let here = arms.fibre(angles);
    let mm_per_deg = |da: f64, db: f64| {
        arms.fibre(ArmAngles {
            alpha: angles.alpha + da,
            beta: angles.beta + db,
        })
        .distance(here)
            / H
    };
    // (The alpha arm's lever is never shorter than l2 − l1; the floor keeps a degenerate
    // arm finite.)
    [mm_per_deg(H, 0.0), mm_per_deg(0.0, H)].map(|per_deg| error_mm / per_deg.max(1e-3))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arms() -> Arms {
        let params = crate::grid::moons_like().params;
        Arms::new(&params, Point::new(10.0, -4.0), 30.0)
    }

    fn seen(a: &Arms, p: ArmAngles) -> Sighting {
        Sighting {
            fibre: a.fibre(p),
            target: Some(a.metrology_target(p)),
        }
    }

    #[test]
    fn a_folded_arm_is_less_certain_in_alpha_than_an_open_one() {
        let a = arms();
        let folded = ArmAngles {
            alpha: -180.0,
            beta: 0.0,
        };
        let open = ArmAngles {
            alpha: -20.0,
            beta: 150.0,
        };
        let u_folded = pose_uncertainty(&a, folded, &seen(&a, folded), SIGHTING_ERROR_MM);
        let u_open = pose_uncertainty(&a, open, &seen(&a, open), SIGHTING_ERROR_MM);
        // About a degree at the datum (five σ): a sighting a degree beyond the alpha
        // limit is noise there (campaign seed 400072).
        assert!(u_folded[0] > 0.9, "folded {u_folded:?}");
        assert!(u_folded[0] > 1.5 * u_open[0], "{u_folded:?} vs {u_open:?}");
    }

    #[test]
    fn every_shifted_solution_lies_within_the_uncertainty() {
        let a = arms();
        for (alpha, beta) in [(-180.0, 0.0), (-90.0, 30.0), (45.0, 120.0), (170.0, 5.0)] {
            let p = ArmAngles { alpha, beta };
            let s = seen(&a, p);
            let u = pose_uncertainty(&a, p, &s, SIGHTING_ERROR_MM);
            // Both points off by the error at once, in opposite directions (the
            // worst case for the beta arm's direction), each coordinate within it.
            let e = SIGHTING_ERROR_MM * std::f64::consts::FRAC_1_SQRT_2;
            let moved = Sighting {
                fibre: s.fibre + Point::new(e, -e),
                target: s.target.map(|t| t - Point::new(e, -e)),
            };
            let q = a
                .from_metrology(moved.fibre, moved.target.unwrap())
                .unwrap();
            let turn = |x: f64| ((x + 540.0).rem_euclid(360.0) - 180.0).abs();
            assert!(turn(q.alpha - p.alpha) <= u[0] + 1e-9, "{p:?}: {q:?} {u:?}");
            assert!(turn(q.beta - p.beta) <= u[1] + 1e-9, "{p:?}: {q:?} {u:?}");
        }
    }

    /// The camera's noise, simulated: Gaussian, `sigma` per axis of each point.
    fn noisy(rng: &mut rand_chacha::ChaCha8Rng, p: Point, sigma: f64) -> Point {
        use rand::RngExt;
        let (u1, u2): (f64, f64) = (rng.random::<f64>().max(f64::MIN_POSITIVE), rng.random());
        let r = sigma * (-2.0 * u1.ln()).sqrt();
        let t = std::f64::consts::TAU * u2;
        Point::new(p.x + r * t.cos(), p.y + r * t.sin())
    }

    #[test]
    fn at_three_sigma_the_bound_holds_as_often_as_a_gaussian_says() {
        // Each arm's error is one Gaussian (a sum over four noisy coordinates): within
        // its 3σ bound 99.73 % of the time. A bound from one coordinate at a time (the
        // largest shift, as before seed 400072) is exceeded several times as often.
        use rand::SeedableRng;
        let a = arms();
        let sigma = 0.012;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(400072);
        let (mut samples, mut beyond) = (0usize, [0usize; 2]);
        for (alpha, beta) in [(-180.0, 0.0), (-90.0, 10.0), (0.0, 60.0), (120.0, 140.0)] {
            let p = ArmAngles { alpha, beta };
            let exact = seen(&a, p);
            let bound = pose_uncertainty(&a, p, &exact, 3.0 * sigma);
            for _ in 0..5_000 {
                let s = Sighting {
                    fibre: noisy(&mut rng, exact.fibre, sigma),
                    target: exact.target.map(|t| noisy(&mut rng, t, sigma)),
                };
                let q = a.from_metrology(s.fibre, s.target.unwrap()).unwrap();
                let turn = |x: f64| ((x + 540.0).rem_euclid(360.0) - 180.0).abs();
                samples += 1;
                beyond[0] += usize::from(turn(q.alpha - p.alpha) > bound[0]);
                beyond[1] += usize::from(turn(q.beta - p.beta) > bound[1]);
            }
        }
        for (arm, n) in ["alpha", "beta"].iter().zip(beyond) {
            let share = n as f64 / samples as f64;
            assert!(share < 0.006, "{arm}: {n} of {samples} beyond the 3σ bound");
        }
    }

    #[test]
    fn without_the_target_only_the_levers_count() {
        let a = arms();
        let p = ArmAngles {
            alpha: 10.0,
            beta: 90.0,
        };
        let s = Sighting {
            fibre: a.fibre(p),
            target: None,
        };
        let u = pose_uncertainty(&a, p, &s, SIGHTING_ERROR_MM);
        assert_eq!(u, lever_uncertainty(&a, p, SIGHTING_ERROR_MM));
        assert!(u.iter().all(|d| d.is_finite() && *d > 0.0), "{u:?}");
    }
}
