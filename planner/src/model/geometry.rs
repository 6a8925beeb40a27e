//! The geometry the planners share: every FPU's arms within its travel ranges, the zones,
//! who can touch whom, the speed ladder and the separation test the engine's safety bound
//! is built on.

use std::sync::atomic::{AtomicU64, Ordering};

use focal_plane::contact::{self, Placed};
use focal_plane::kinematics::{self, ArmAngles, Arms};
use focal_plane::layout::Layout;
use focal_plane::neighbours::Neighbours;
use focal_plane::zones::ZoneSet;

use crate::model::calibration::{self, FpuCalibration};
use crate::model::motion::Ladder;
use crate::model::ranges::inside_count;
use crate::model::rules::Limits;

/// The geometry the planners share, built once per layout.
pub struct Geometry {
    /// Per FPU, in layout order.
    pub arms: Vec<Arms>,
    /// The avoidance zones.
    pub zones: ZoneSet,
    /// FPUs that can touch each one.
    pub reach: Vec<Vec<usize>>,
    /// FPUs grouped so that no two of a group can touch.
    pub colours: Vec<Vec<usize>>,
    /// The speed ladder.
    pub ladder: Ladder,
    /// Motor limits.
    pub limits: Limits,
    /// Per FPU, the travel limits as step counts: `[[alpha low, high], [beta low, high]]`.
    pub travel: Vec<[[i32; 2]; 2]>,
    /// Gearbox calibration tables (layout order; empty or `None`: nominal): where a
    /// planner turns a target into counts itself (the other beta parity, a recovery's
    /// parking place) it goes through [`Geometry::commanded`] and
    /// [`Geometry::true_fibre`], as the problem's own targets do.
    pub tables: Vec<Option<FpuCalibration>>,
    /// Unique to this geometry: measurements kept between searches are kept by it.
    id: u64,
}

impl Geometry {
    /// For a layout whose units have `arms` (their travel limits are the ranges plans
    /// stay inside).
    pub fn new(layout: &Layout, arms: Vec<Arms>, zones: ZoneSet, limits: Limits) -> Geometry {
        let reach = Neighbours::of(layout).reach;
        let colours = colour(&reach);
        // The verifier's counts inside each limit (not a rounding of our own).
        let travel = arms
            .iter()
            .map(|a| {
                let steps = |arm: usize, (lo, hi): (f64, f64)| {
                    [inside_count(arm, lo, true), inside_count(arm, hi, false)]
                        .map(|c| c.clamp(i32::MIN.into(), i32::MAX.into()) as i32)
                };
                [steps(0, a.alpha_limits), steps(1, a.beta_limits)]
            })
            .collect();
        static GEOMETRIES: AtomicU64 = AtomicU64::new(0);
        Geometry {
            id: GEOMETRIES.fetch_add(1, Ordering::Relaxed),
            arms,
            travel,
            zones,
            reach,
            colours,
            ladder: Ladder::new(&limits),
            limits,
            tables: Vec::new(),
        }
    }

    /// The same geometry with the FPUs' calibration `tables`.
    pub fn with_tables(mut self, tables: Vec<Option<FpuCalibration>>) -> Geometry {
        self.tables = tables;
        self
    }

    /// The counts to command for FPU `i` to be truly at `angles` (its table's, inside
    /// its travel ranges; nominal without a table).
    pub fn commanded(&self, i: usize, angles: ArmAngles) -> [i32; 2] {
        let nominal = crate::problem::steps_of(angles);
        match self.tables.get(i).and_then(Option::as_ref) {
            None => nominal,
            Some(t) => {
                let a = &self.arms[i];
                calibration::calibrated_within(t, nominal, [a.alpha_limits, a.beta_limits])
            }
        }
    }

    /// Where FPU `i`'s fibre truly is at counts `steps` (its table's; nominal without).
    pub fn true_fibre(&self, i: usize, steps: [i32; 2]) -> focal_plane::Point {
        let angles = match self.tables.get(i).and_then(Option::as_ref) {
            None => kinematics::angles_of_steps(steps),
            Some(t) => t.true_angles(steps),
        };
        self.arms[i].fibre(angles)
    }

    /// Tells this geometry from every other built in this process (caches of
    /// measurements key by it, so that one layout's clearances never answer for another's).
    pub fn id(&self) -> u64 {
        self.id
    }

    /// Number of FPUs.
    pub fn len(&self) -> usize {
        self.arms.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.arms.is_empty()
    }

    /// Bound on how far (mm) any zone point moves when the arms run `steps`.
    pub fn displacement(&self, steps: [f64; 2]) -> f64 {
        let da = (steps[0].abs() / kinematics::ALPHA_STEPS_PER_DEGREE).to_radians();
        let db = (steps[1].abs() / kinematics::BETA_STEPS_PER_DEGREE).to_radians();
        self.zones.extent_from_centre * da + self.zones.beta_extent_from_elbow * db
    }

    /// FPU `i` placed at (possibly fractional) step counts.
    pub fn placed(&self, i: usize, steps: [f64; 2]) -> Placed {
        Placed::new(&self.arms[i], angles(steps))
    }

    /// Like-zone separation (mm) of two placed FPUs as far as `need` decides: exact below
    /// `need`, else some lower bound at least `need` (the cheapest that tells).
    pub fn separation(&self, a: &Placed, b: &Placed, need: f64) -> f64 {
        let coarse = contact::bound(&self.zones, a, b);
        if coarse >= need {
            return coarse;
        }
        contact::vertex_distance_above(&self.zones, a, b, need)
    }

    /// The exact like-zone separation (mm) of two placed FPUs, or `cap` where it is at
    /// least that: for measuring room rather than deciding a test.
    pub fn distance_up_to(&self, a: &Placed, b: &Placed, cap: f64) -> f64 {
        self.separation(a, b, cap).min(cap)
    }
}

/// Conventional angles of fractional step counts.
pub fn angles(steps: [f64; 2]) -> ArmAngles {
    ArmAngles {
        alpha: steps[0] / kinematics::ALPHA_STEPS_PER_DEGREE + kinematics::ALPHA_DATUM_DEG,
        beta: steps[1] / kinematics::BETA_STEPS_PER_DEGREE + kinematics::BETA_DATUM_DEG,
    }
}

/// Greedy colouring of the touch graph, in index order.
fn colour(reach: &[Vec<usize>]) -> Vec<Vec<usize>> {
    let mut of = vec![usize::MAX; reach.len()];
    let mut colours: Vec<Vec<usize>> = Vec::new();
    for i in 0..reach.len() {
        let used: Vec<usize> = reach[i]
            .iter()
            .map(|&j| of[j])
            .filter(|&c| c != usize::MAX)
            .collect();
        let c = (0..)
            .find(|c| !used.contains(c))
            .expect("some colour is free");
        if c == colours.len() {
            colours.push(Vec::new());
        }
        colours[c].push(i);
        of[i] = c;
    }
    colours
}
