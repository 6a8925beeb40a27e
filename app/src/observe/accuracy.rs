//! How far the fibres are from their targets: as the camera saw them, and truly (the
//! in-process simulator keeps the truth).

use focal_plane::Point;
use focal_plane::metrology::Sighting;
use planner::check::pathfile::Outcome;
use planner::{Goal, Plan, Problem};
use serde::Serialize;

/// What the metrology camera saw after the move.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Metrology {
    /// FPUs the plan put on target.
    pub measured: usize,
    /// Of those, within the on-target tolerance.
    pub on_target: usize,
    /// Mean fibre-to-target distance (µm).
    pub mean_um: f64,
    /// Largest fibre-to-target distance (µm).
    pub max_um: f64,
    /// Root mean square of the fibre-to-target distances the camera saw (µm).
    pub rms_um: f64,
    /// The same distances measured against the true fibre positions (in-process
    /// simulator only: it knows the truth).
    pub truth: Option<Accuracy>,
}

/// How far the true fibres are from their targets (µm).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Accuracy {
    /// Root mean square.
    pub rms_um: f64,
    /// 95th percentile.
    pub p95_um: f64,
    /// Largest.
    pub max_um: f64,
}

impl Accuracy {
    /// Of distances in µm (`None` if there are none).
    pub fn of(mut d: Vec<f64>) -> Option<Accuracy> {
        if d.is_empty() {
            return None;
        }
        d.sort_by(f64::total_cmp);
        let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
        let p95 = d[((d.len() as f64 * 0.95).ceil() as usize).clamp(1, d.len()) - 1];
        Some(Accuracy {
            rms_um: rms,
            p95_um: p95,
            max_um: d[d.len() - 1],
        })
    }
}

/// The target of every FPU the plan put on target (by layout index; `None` for the
/// others): what metrology judges and corrections aim at.
pub fn targets_reached(problem: &Problem, plan: &Plan) -> Vec<Option<Point>> {
    problem
        .goals
        .iter()
        .enumerate()
        .map(|(i, g)| match (g, plan.results[i].outcome) {
            (Goal::Target { point, .. }, Outcome::Reached) => Some(*point),
            _ => None,
        })
        .collect()
}

/// How far each fibre with a target in `targets` was seen from it.
pub fn seen_from(
    seen: &[Option<Sighting>],
    targets: &[Option<Point>],
    on_target_mm: f64,
) -> Metrology {
    let mut m = Metrology::default();
    let mut sum = 0.0;
    let mut squares = 0.0;
    for (i, point) in targets.iter().enumerate() {
        let Some(point) = *point else { continue };
        m.measured += 1;
        // A fibre the camera did not see is not on target.
        let Some(at) = seen.get(i).copied().flatten() else {
            continue;
        };
        let d = at.fibre.distance(point) * 1000.0;
        sum += d;
        squares += d * d;
        m.max_um = m.max_um.max(d);
        m.on_target += usize::from(d <= on_target_mm * 1000.0);
    }
    (m.mean_um, m.rms_um) = if m.measured > 0 {
        let k = m.measured as f64;
        (sum / k, (squares / k).sqrt())
    } else {
        (0.0, 0.0)
    };
    m
}

/// How far the true fibres `truth` are from their targets.
pub fn truly_from(truth: &[Point], targets: &[Option<Point>]) -> Option<Accuracy> {
    Accuracy::of(
        targets
            .iter()
            .zip(truth)
            .filter_map(|(t, at)| t.map(|t| at.distance(t) * 1000.0))
            .collect(),
    )
}
