//! Arm angles from a camera sighting (inverse kinematics).
//!
//! A sighting can fit more than one pose: where a travel range spans a full turn both of
//! its ends are the same pose (alpha −180° and +180° on the generated grid), and with
//! the fibre alone the elbow may be on either side. The position last known (the status
//! database's tracked interval) decides; where it cannot, the answer says so rather
//! than guess, because a wrong guess would let a planner drive the FPU into its
//! neighbours.

use super::Sighting;
use super::uncertainty::{SIGHTING_ERROR_MM, pose_uncertainty};
use crate::geometry::Point;
use crate::kinematics::{ArmAngles, Arms, Parity};

/// Angles an arm may always be seen beyond its travel limit (camera noise at a hard stop).
const LIMIT_SLACK_DEG: f64 = 1.0;
/// A fibre seen this far outside the patrol annulus is still read at its edge.
const REACH_SLACK_MM: f64 = 0.5;
/// Poses closer than this are one pose.
const SAME_POSE_DEG: f64 = 0.01;

/// Where an FPU is believed to be (degrees): the tracked interval of both arms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Believed {
    /// Alpha, low..high.
    pub alpha: (f64, f64),
    /// Beta, low..high.
    pub beta: (f64, f64),
}

impl Believed {
    /// A single position.
    pub fn at(a: ArmAngles) -> Believed {
        Believed {
            alpha: (a.alpha, a.alpha),
            beta: (a.beta, a.beta),
        }
    }

    /// How far (degrees, the larger of both arms) `a` lies outside.
    pub fn distance(&self, a: ArmAngles) -> f64 {
        let out = |v: f64, (lo, hi): (f64, f64)| (lo - v).max(v - hi).max(0.0);
        out(a.alpha, self.alpha).max(out(a.beta, self.beta))
    }

    /// How far (degrees, both arms added) `a` lies outside: poses that differ in one
    /// arm only (the two ends of a full alpha turn) are told apart by that arm even when
    /// the other lies far outside.
    pub fn total_distance(&self, a: ArmAngles) -> f64 {
        let out = |v: f64, (lo, hi): (f64, f64)| (lo - v).max(v - hi).max(0.0);
        out(a.alpha, self.alpha) + out(a.beta, self.beta)
    }
}

/// What a sighting says about an FPU.
#[derive(Debug, Clone, PartialEq)]
pub enum Solution {
    /// One pose: the sighting and what was known before agree on it.
    Unique(ArmAngles),
    /// Several poses fit and what was known before does not decide between them.
    Ambiguous(Vec<ArmAngles>),
    /// No pose of this FPU explains the sighting (out of its reach).
    Unexplained,
}

/// How far (degrees, alpha and beta) a pose solved from `s` may lie beyond a travel
/// limit and still be the FPU at that limit: the pose's own uncertainty for twice the
/// worst error of a sighted point, at least [`LIMIT_SLACK_DEG`]. A folded arm's alpha is
/// seen a degree off at five σ; generous, because dropping the true pose leaves only its
/// twin a full turn away, and a plan would drive the FPU through that turn. A pose kept
/// in error only makes the choice between poses harder.
pub fn limit_slack(arms: &Arms, angles: ArmAngles, s: &Sighting) -> [f64; 2] {
    pose_uncertainty(arms, angles, s, 2.0 * SIGHTING_ERROR_MM).map(|d| d.max(LIMIT_SLACK_DEG))
}

/// Every pose within the travel limits (with [`limit_slack`]) that explains the
/// sighting.
pub fn poses(arms: &Arms, s: &Sighting) -> Vec<ArmAngles> {
    let base: Vec<ArmAngles> = match s.target {
        Some(t) => arms.from_metrology(s.fibre, t).into_iter().collect(),
        None => {
            let fibre = into_reach(arms, s.fibre);
            let wide = Arms {
                alpha_limits: (-720.0, 720.0),
                beta_limits: (-720.0, 720.0),
                ..*arms
            };
            [Parity::Left, Parity::Right]
                .into_iter()
                .filter_map(|p| wide.inverse(fibre, p))
                .collect()
        }
    };
    let turns = [-720.0, -360.0, 0.0, 360.0, 720.0];
    let near = |v: f64, (lo, hi): (f64, f64), slack: f64| v >= lo - slack && v <= hi + slack;
    let mut out: Vec<ArmAngles> = Vec::new();
    for a in base {
        // (Whole turns of either arm are the same pose: one slack for all.)
        let [alpha_slack, beta_slack] = limit_slack(arms, a, s);
        for da in turns {
            for db in turns {
                let p = ArmAngles {
                    alpha: a.alpha + da,
                    beta: a.beta + db,
                };
                let fresh = out.iter().all(|q| {
                    (q.alpha - p.alpha).abs() > SAME_POSE_DEG
                        || (q.beta - p.beta).abs() > SAME_POSE_DEG
                });
                if near(p.alpha, arms.alpha_limits, alpha_slack)
                    && near(p.beta, arms.beta_limits, beta_slack)
                    && fresh
                {
                    out.push(p);
                }
            }
        }
    }
    out
}

/// The fibre moved onto the patrol annulus if it lies less than [`REACH_SLACK_MM`]
/// outside it (noise at full extension or fully folded).
fn into_reach(arms: &Arms, fibre: Point) -> Point {
    let v = fibre - arms.centre;
    let d = v.norm();
    let (inner, outer) = ((arms.l2 - arms.l1).abs(), arms.l1 + arms.l2);
    let r = if d < inner && d > inner - REACH_SLACK_MM {
        inner
    } else if d > outer && d < outer + REACH_SLACK_MM {
        outer
    } else {
        return fibre;
    };
    if d < 1e-9 {
        return fibre;
    }
    arms.centre + v * (r / d)
}

/// The pose of a sighting, chosen by what was believed before (`None`: nothing is
/// known). A pose inside the believed interval (within `tolerance_deg`) wins if it is
/// the only one there; with none there, the nearest (both arms' distances added) wins if
/// it is less than half as far as the next; otherwise the sighting stays ambiguous.
pub fn resolve(
    arms: &Arms,
    s: &Sighting,
    believed: Option<Believed>,
    tolerance_deg: f64,
) -> Solution {
    let all = poses(arms, s);
    match (all.len(), believed) {
        (0, _) => Solution::Unexplained,
        (1, _) => Solution::Unique(all[0]),
        (_, None) => Solution::Ambiguous(all),
        (_, Some(b)) => {
            let mut by: Vec<(f64, ArmAngles)> =
                all.iter().map(|&a| (b.total_distance(a), a)).collect();
            by.sort_by(|x, y| x.0.total_cmp(&y.0));
            let inside: Vec<ArmAngles> = by
                .iter()
                .filter(|(_, a)| b.distance(*a) <= tolerance_deg)
                .map(|(_, a)| *a)
                .collect();
            match inside.len() {
                1 => Solution::Unique(inside[0]),
                0 if by[0].0 < by[1].0 / 2.0 => Solution::Unique(by[0].1),
                0 => Solution::Ambiguous(all),
                _ => Solution::Ambiguous(inside),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arms() -> Arms {
        let params = crate::grid::moons_like().params;
        Arms::new(&params, Point::new(10.0, -4.0), 30.0)
    }

    fn seen(a: &Arms, p: ArmAngles, target: bool) -> Sighting {
        Sighting {
            fibre: a.fibre(p),
            target: target.then(|| a.metrology_target(p)),
        }
    }

    #[test]
    fn both_points_give_one_pose_away_from_the_full_turn() {
        let a = arms();
        let p = ArmAngles {
            alpha: -20.0,
            beta: 35.0,
        };
        match resolve(&a, &seen(&a, p, true), None, 0.5) {
            Solution::Unique(q) => {
                assert!((q.alpha - p.alpha).abs() < 1e-6 && (q.beta - p.beta).abs() < 1e-6)
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_ends_of_a_full_turn_are_told_apart_by_the_interval_or_reported() {
        let a = arms();
        assert_eq!(
            a.alpha_limits,
            (-180.0, 180.0),
            "the generated grid's range"
        );
        let p = ArmAngles {
            alpha: -179.8,
            beta: 2.0,
        };
        let s = seen(&a, p, true);
        assert_eq!(poses(&a, &s).len(), 2, "{:?}", poses(&a, &s));
        assert!(matches!(resolve(&a, &s, None, 0.5), Solution::Ambiguous(v) if v.len() == 2));
        let low = Believed {
            alpha: (-180.0, -60.0),
            beta: (0.0, 10.0),
        };
        match resolve(&a, &s, Some(low), 0.5) {
            Solution::Unique(q) => assert!((q.alpha - p.alpha).abs() < 1e-6, "{q:?}"),
            other => panic!("{other:?}"),
        }
        let high = Believed {
            alpha: (170.0, 180.0),
            beta: (0.0, 10.0),
        };
        match resolve(&a, &s, Some(high), 0.5) {
            Solution::Unique(q) => assert!((q.alpha - 180.2).abs() < 1e-6, "{q:?}"),
            other => panic!("{other:?}"),
        }
        // Halfway between both ends: nothing decides.
        let middle = Believed::at(ArmAngles {
            alpha: 0.0,
            beta: 2.0,
        });
        assert!(matches!(
            resolve(&a, &s, Some(middle), 0.5),
            Solution::Ambiguous(_)
        ));
        // Beta far from what was believed (a damaged frame moved it) says nothing of
        // which end alpha is at: the alpha interval still decides (campaign seed 300439).
        let beta_off = Believed {
            alpha: (-180.0, -100.0),
            beta: (-180.0, -170.0),
        };
        match resolve(&a, &s, Some(beta_off), 0.5) {
            Solution::Unique(q) => assert!((q.alpha - p.alpha).abs() < 1e-6, "{q:?}"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_folded_arm_seen_beyond_its_datum_keeps_the_pose_at_the_datum() {
        // Campaign seed 400072: an FPU at its datum (alpha −180°, beta 0°) was seen at
        // alpha −181.05°, beta 0.44° (five σ of camera noise, alpha's lever being short
        // when folded). A fixed degree of slack dropped that pose, and only its twin a
        // full turn away (+178.95°) was left to choose.
        let a = arms();
        let seen_at = ArmAngles {
            alpha: -181.05,
            beta: 0.44,
        };
        let s = seen(&a, seen_at, true);
        let all = poses(&a, &s);
        assert!(
            all.iter().any(|q| (q.alpha - seen_at.alpha).abs() < 1e-6),
            "{all:?}"
        );
        let counts_at_datum = Believed::at(ArmAngles {
            alpha: -180.0,
            beta: 0.0,
        });
        match resolve(&a, &s, Some(counts_at_datum), 0.5) {
            Solution::Unique(q) => assert!((q.alpha - seen_at.alpha).abs() < 1e-6, "{q:?}"),
            other => panic!("{other:?}"),
        }
        // An open arm is seen sharply: the same degree beyond the limit is no pose.
        let open = ArmAngles {
            alpha: -183.0,
            beta: 150.0,
        };
        let s = seen(&a, open, true);
        assert!(
            poses(&a, &s).iter().all(|q| q.alpha > -180.0),
            "{:?}",
            poses(&a, &s)
        );
    }

    #[test]
    fn the_fibre_alone_fits_both_elbow_sides_and_the_interval_chooses() {
        let a = arms();
        let p = ArmAngles {
            alpha: -40.0,
            beta: 60.0,
        };
        let s = seen(&a, p, false);
        let all = poses(&a, &s);
        assert!(
            all.iter().any(|q| q.beta < 0.0) && all.iter().any(|q| q.beta > 0.0),
            "{all:?}"
        );
        let near = Believed {
            alpha: (-50.0, -30.0),
            beta: (50.0, 70.0),
        };
        match resolve(&a, &s, Some(near), 0.5) {
            Solution::Unique(q) => {
                assert!(
                    (q.alpha - p.alpha).abs() < 1e-6 && (q.beta - p.beta).abs() < 1e-6,
                    "{q:?}"
                )
            }
            other => panic!("{other:?}"),
        }
        assert!(matches!(resolve(&a, &s, None, 0.5), Solution::Ambiguous(_)));
    }

    #[test]
    fn a_sighting_out_of_reach_is_unexplained() {
        let a = arms();
        let s = Sighting {
            fibre: a.centre + Point::new(40.0, 0.0),
            target: None,
        };
        assert_eq!(resolve(&a, &s, None, 0.5), Solution::Unexplained);
    }
}
