//! The outcome labels of a move checked against where it really ends: an FPU labelled
//! `reached` must end with its fibre within the layout's tolerance (`TOLER`) of its target,
//! and every other label must be true too, so a path file cannot claim what its steps do
//! not do.

use focal_plane::geometry::Point;
use focal_plane::kinematics::angles_of_steps as angles_of;
use focal_plane::kinematics::{Arms, Parity};
use serde::{Deserialize, Serialize};

use crate::model::calibration::{FpuCalibration, counts_reaching};

/// What became of an FPU in a plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// On its target at the end.
    Reached,
    /// Stopped short (deadlock, conflict).
    Stopped,
    /// No target: stays or parks.
    NotAssigned,
    /// Its target cannot be reached.
    Unreachable,
    /// Locked or broken: does not move.
    Fixed,
}

impl Outcome {
    /// Every outcome, in the order above.
    pub const ALL: [Outcome; 5] = [
        Outcome::Reached,
        Outcome::Stopped,
        Outcome::NotAssigned,
        Outcome::Unreachable,
        Outcome::Fixed,
    ];

    /// The word a path file writes for it.
    pub fn word(self) -> &'static str {
        match self {
            Outcome::Reached => "reached",
            Outcome::Stopped => "stopped",
            Outcome::NotAssigned => "not_assigned",
            Outcome::Unreachable => "unreachable",
            Outcome::Fixed => "fixed",
        }
    }
}

/// What a path claims for one FPU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Claim {
    /// The outcome label.
    pub outcome: Outcome,
    /// The fibre target, if any (mm).
    pub target: Option<Point>,
}

/// Why an FPU's label is false, or `None` if it holds. `end` and `start` are step counts;
/// `moved` whether any segment has steps; `tolerance_mm` the positioning tolerance;
/// `table` the FPU's gearbox calibration, if it has one: where its end counts truly put
/// the fibre (a calibrated target's counts differ from the nominal ones by the gearbox
/// error, up to a few tenths of a degree).
pub fn contradiction(
    arms: &Arms,
    table: Option<&FpuCalibration>,
    claim: Claim,
    start: [i32; 2],
    end: [i32; 2],
    moved: bool,
    tolerance_mm: f64,
) -> Option<String> {
    let angles = match table {
        Some(t) => t.true_angles(end),
        None => angles_of(end),
    };
    let miss = |t: Point| arms.fibre(angles).distance(t);
    let um = |d: f64| d * 1000.0;
    match (claim.outcome, claim.target) {
        (Outcome::Reached, None) => Some("labelled reached but has no target".into()),
        (Outcome::Reached, Some(t)) if miss(t) > tolerance_mm => Some(format!(
            "labelled reached but ends {:.1} µm from its target (tolerance {:.1} µm)",
            um(miss(t)),
            um(tolerance_mm)
        )),
        (Outcome::Stopped, None) => {
            Some("labelled stopped short of a target it does not have".into())
        }
        (Outcome::Stopped, Some(t)) if miss(t) <= tolerance_mm => Some(format!(
            "labelled stopped but ends on its target ({:.1} µm)",
            um(miss(t))
        )),
        (Outcome::NotAssigned, Some(_)) => Some("labelled not assigned but has a target".into()),
        (Outcome::Unreachable, None) => Some("labelled unreachable but has no target".into()),
        (Outcome::Unreachable, Some(t)) if reachable(arms, table, t, tolerance_mm) => {
            Some("labelled unreachable but its target is within reach and limits".into())
        }
        (Outcome::Fixed, _) if moved || end != start => Some("labelled fixed but moves".into()),
        _ => None,
    }
}

/// Whether some elbow parity brings the fibre onto `t` inside the arms' limits: with a
/// calibration table, through the counts the table commands ([`counts_reaching`]).
fn reachable(arms: &Arms, table: Option<&FpuCalibration>, t: Point, tolerance_mm: f64) -> bool {
    match table {
        None => [Parity::Right, Parity::Left]
            .iter()
            .any(|&p| arms.inverse(t, p).is_some()),
        Some(tab) => counts_reaching(arms, tab, t, Parity::Right, tolerance_mm).is_some(),
    }
}
