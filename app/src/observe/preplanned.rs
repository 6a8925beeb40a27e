//! A path file planned earlier (seed §4.1: paths are prepared with the observation and
//! received from the observation database), taken as the plan of an observation: it must
//! be for this layout, start where the grid is, keep fixed FPUs still, and pass the
//! verifier of the controller's instrument (its per-FPU ranges) — all before anything
//! moves. The controller's gate verifies it once more as it uploads.

use std::time::Instant;

use focal_plane::kinematics;
use planner::check::outcomes::Claim;
use planner::check::pathfile::{Outcome, PathFile};
use planner::problem::{FpuResult, Why};
use planner::{Goal, Plan, Problem};

use crate::setup::Instrument;

/// At most this many disagreeing FPUs are named in a refusal.
const NAMED: usize = 5;

/// The problem `file` states and its plan, checked against the grid: FPUs at `at` (steps,
/// by layout index), `fixed` ones staying where they are.
pub fn against(
    file: &PathFile,
    inst: &Instrument,
    at: &[[i32; 2]],
    fixed: &[bool],
) -> Result<(Problem, Plan), String> {
    crate::report::pathclaims::check(file, &inst.layout)?;
    let (start, mv) = file.to_move(&inst.layout).map_err(|e| e.to_string())?;
    starts_where_the_grid_is(inst, &start, at)?;
    let id = |f: usize| inst.layout.units[f].id;
    let moving_fixed: Vec<String> = (0..start.len())
        .filter(|&f| fixed.get(f) == Some(&true) && mv.waveforms[f].iter().any(|s| *s != [0, 0]))
        .map(|f| id(f).to_string())
        .collect();
    if !moving_fixed.is_empty() {
        return Err(format!(
            "it moves FPUs the controller holds fixed (broken, locked or silent): {}; plan again with them as obstacles",
            moving_fixed.join(", ")
        ));
    }
    let claims = file.claims(&inst.layout);
    let t = Instant::now();
    let report = inst.verifier.verify_claims(&start, &mv, &claims);
    let verification = t.elapsed();
    if !report.ok() {
        return Err(format!(
            "it fails verification on this grid ({}): `fps verify` names every finding",
            first_finding(&report, inst)
        ));
    }
    let problem = stated_problem(&claims, &start, &mv.net(), fixed);
    let results = claims
        .iter()
        .map(|c| FpuResult {
            outcome: c.outcome,
            why: (c.outcome != Outcome::Reached).then_some(if c.target.is_some() {
                Why::TargetConflict
            } else {
                Why::NoTarget
            }),
        })
        .collect();
    Ok((
        problem,
        Plan {
            mv,
            results,
            report,
            planning: std::time::Duration::ZERO,
            verification,
        },
    ))
}

/// Refuses a file whose start is not where the grid is, naming the first FPUs that
/// differ with both places in steps and degrees.
fn starts_where_the_grid_is(
    inst: &Instrument,
    start: &[[i32; 2]],
    at: &[[i32; 2]],
) -> Result<(), String> {
    let off: Vec<usize> = (0..start.len()).filter(|&f| start[f] != at[f]).collect();
    if off.is_empty() {
        return Ok(());
    }
    let named: Vec<String> = off
        .iter()
        .take(NAMED)
        .map(|&f| {
            format!(
                "FPU {} starts at {} but is at {}",
                inst.layout.units[f].id,
                pose(start[f]),
                pose(at[f])
            )
        })
        .collect();
    Err(format!(
        "it does not start where the grid is ({} of {} FPUs differ: {}{}); plan again from the grid's positions",
        off.len(),
        start.len(),
        named.join("; "),
        if off.len() > NAMED { "; …" } else { "" }
    ))
}

/// The first thing the verifier found, in words.
fn first_finding(report: &planner::check::verify::Report, inst: &Instrument) -> String {
    let id = |f: usize| inst.layout.units[f].id;
    if let Some(s) = &report.shape {
        return s.clone();
    }
    if let Some(c) = report.collisions.first() {
        return format!(
            "FPUs {} and {} touch in segment {}",
            id(c.a),
            id(c.b),
            c.segment
        );
    }
    if let Some((f, k)) = report.limits.first() {
        return format!(
            "FPU {} leaves {} after segment {k}",
            id(*f),
            inst.ranges.name()
        );
    }
    if let Some((f, v)) = report.rules.first() {
        return format!(
            "FPU {} breaks motor rule {:?} in segment {}",
            id(*f),
            v.rule,
            v.segment
        );
    }
    match report.outcomes.first() {
        Some((f, why)) => format!("FPU {} {why}", id(*f)),
        None => "no finding named".into(),
    }
}

fn pose(steps: [i32; 2]) -> String {
    format!(
        "[{}, {}] steps (alpha {:.2}°, beta {:.2}°)",
        steps[0],
        steps[1],
        kinematics::alpha_deg(steps[0]),
        kinematics::beta_deg(steps[1])
    )
}

/// The problem a path file states: every FPU's claim, from `start`, ending `net` later.
fn stated_problem(
    claims: &[Claim],
    start: &[[i32; 2]],
    net: &[[i32; 2]],
    fixed: &[bool],
) -> Problem {
    let goals = claims
        .iter()
        .enumerate()
        .map(|(f, c)| match (c.outcome, c.target) {
            _ if fixed.get(f) == Some(&true) => Goal::Fixed,
            (Outcome::Reached, Some(point)) => Goal::Target {
                steps: [start[f][0] + net[f][0], start[f][1] + net[f][1]],
                point,
            },
            _ => Goal::Stay,
        })
        .collect();
    Problem {
        start: start.to_vec(),
        goals,
        rejected: vec![None; claims.len()],
        wanted: claims.iter().map(|c| c.target).collect(),
        conflict_with: vec![None; claims.len()],
    }
}
