//! Report folders: the observation's JSON summary and SVG pictures of the focal plane;
//! and, in the submodules, the text and files every command writes for people.

pub mod ids; // layout ids for people, driver ids beside them
pub mod outputs; // output files and folders, checked before the work starts
pub mod pathclaims; // what a path file claims about itself (layout, segment duration)
pub mod status_text; // `fps status` as a table for people
pub mod words; // values as people read them: steps, FPS flags, decoded frames

use std::path::{Path, PathBuf};

use focal_plane::svg::{Mark, Picture};
use planner::check::pathfile::Outcome;
use planner::check::verify::angles_of;
use planner::problem::Why;
use planner::{Goal, Plan, Problem};

use crate::observe::Observation;
use crate::setup::Instrument;

/// Colour of an outcome in the pictures.
pub fn colour(o: Outcome) -> &'static str {
    match o {
        Outcome::Reached => "#2a8a2a",
        Outcome::Stopped => "#d02020",
        Outcome::Unreachable => "#e08000",
        Outcome::NotAssigned => "#909090",
        Outcome::Fixed => "#202020",
    }
}

/// What each outcome colour means, for the legends.
const OUTCOMES: [(Outcome, &str); 5] = [
    (Outcome::Reached, "on target"),
    (Outcome::Stopped, "stopped short or dropped in conflict"),
    (Outcome::Unreachable, "target beyond reach"),
    (Outcome::NotAssigned, "no target"),
    (Outcome::Fixed, "locked or broken (fixed)"),
];

/// Targets dropped before planning: in conflict, and beyond reach.
pub fn dropped(problem: &Problem) -> (usize, usize) {
    let count = |w: Why| problem.rejected.iter().filter(|r| **r == Some(w)).count();
    (count(Why::TargetConflict), count(Why::OutOfReach))
}

/// The hover text of FPU `i`: both numbers, the outcome and why.
fn tip(inst: &Instrument, problem: &Problem, plan: &Plan, i: usize) -> String {
    let u = &inst.layout.units[i];
    let why = plan
        .why(&inst.layout, problem, i)
        .unwrap_or_else(|| "on target".into());
    format!("FPU {} (driver {i}): {why}", u.id)
}

/// Legend entries for the outcomes that occur in `plan`.
fn outcome_legend(pic: &mut Picture, plan: &Plan) {
    for (o, meaning) in OUTCOMES {
        if plan.results.iter().any(|r| r.outcome == o) {
            pic.legend(Mark::Swatch, colour(o), &format!("FPU: {meaning}"));
        }
    }
}

/// The layout as a title names it: a file by its name (the folder would crowd the
/// title), the generated grid by its source.
fn layout_name(inst: &Instrument) -> &str {
    let source = inst.layout.source.as_str();
    Path::new(source)
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or(source)
}

/// The title of a plan's picture: what share of the FPUs reached their targets.
pub fn plan_title(
    inst: &Instrument,
    problem: &Problem,
    plan: &Plan,
    planner: crate::setup::Planner,
) -> String {
    format!(
        "{}: {} of {} planned FPUs on target ({planner:?}, end positions)",
        layout_name(inst),
        plan.reached(),
        problem.assigned()
    )
}

/// The focal plane at the end of `plan`: every FPU with its zones, coloured by outcome,
/// and every target given, kept or dropped (black: reached; red: not reached).
pub fn focal_plane_svg(inst: &Instrument, problem: &Problem, plan: &Plan, title: &str) -> String {
    let mut pic = Picture::new(title);
    let net = plan.mv.net();
    for (i, u) in inst.layout.units.iter().enumerate() {
        let end = [
            problem.start[i][0] + net[i][0],
            problem.start[i][1] + net[i][1],
        ];
        let o = plan.results[i].outcome;
        pic.fpu(
            &inst.geometry.arms[i],
            &inst.zones,
            angles_of(end),
            colour(o),
            &u.id.to_string(),
            &tip(inst, problem, plan, i),
        );
    }
    let mut missed = false;
    for i in 0..problem.goals.len() {
        if let Some(point) = problem.target(i) {
            let hit = plan.results[i].outcome == Outcome::Reached;
            missed |= !hit;
            let whose = format!("target of FPU {}", inst.layout.units[i].id);
            pic.point(point, 0.6, if hit { "#000" } else { "#f00" }, &whose);
        }
    }
    outcome_legend(&mut pic, plan);
    pic.legend(Mark::Dot, "#000", "target reached");
    if missed {
        pic.legend(Mark::Dot, "#f00", "target not reached");
    }
    pic.render(2000)
}

/// The planned paths: every FPU's fibre track over the move, coloured by outcome, on the
/// FPUs drawn faintly at their start, with the targets.
pub fn paths_svg(inst: &Instrument, problem: &Problem, plan: &Plan, title: &str) -> String {
    let mut pic = Picture::new(title);
    for (i, u) in inst.layout.units.iter().enumerate() {
        pic.fpu(
            &inst.geometry.arms[i],
            &inst.zones,
            angles_of(problem.start[i]),
            START,
            &u.id.to_string(),
            &tip(inst, problem, plan, i),
        );
    }
    for (i, w) in plan.mv.waveforms.iter().enumerate() {
        if w.iter().all(|s| *s == [0, 0]) {
            continue;
        }
        let mut at = problem.start[i];
        let arms = &inst.geometry.arms[i];
        let mut track = vec![arms.fibre(angles_of(at))];
        for s in w {
            at = [at[0] + s[0], at[1] + s[1]];
            track.push(arms.fibre(angles_of(at)));
        }
        let whose = format!("fibre track of FPU {}", inst.layout.units[i].id);
        pic.path(&track, colour(plan.results[i].outcome), 0.25, &whose);
    }
    for (i, g) in problem.goals.iter().enumerate() {
        if let Goal::Target { point, .. } = g {
            let whose = format!("target of FPU {}", inst.layout.units[i].id);
            pic.point(*point, 0.4, "#000", &whose);
        }
    }
    pic.legend(Mark::Swatch, START, "FPU at the start of the move");
    for (o, meaning) in OUTCOMES {
        let moved = |i: usize| plan.mv.waveforms[i].iter().any(|s| *s != [0, 0]);
        if (0..plan.results.len()).any(|i| plan.results[i].outcome == o && moved(i)) {
            pic.legend(Mark::Line, colour(o), &format!("fibre track: {meaning}"));
        }
    }
    pic.legend(Mark::Dot, "#000", "planned target");
    pic.render(2000)
}

/// Grey of FPUs drawn where a move starts.
const START: &str = "#c8c8c8";

/// Colours of the collision snapshot.
const NAMED: &str = "#d02020";
const NEAR: &str = "#e08000";
const OTHER: &str = "#b0b0b0";

/// A collision snapshot: the FPUs at `at` (steps), those named (driver ids) drawn red
/// with their zones, their neighbours orange, everyone else grey.
pub fn snapshot_svg(inst: &Instrument, at: &[[i32; 2]], named: &[usize], title: &str) -> String {
    let mut pic = Picture::new(title);
    let near: Vec<usize> = named
        .iter()
        .flat_map(|&f| inst.neighbours.nearest[f].iter().copied())
        .collect();
    for (i, u) in inst.layout.units.iter().enumerate() {
        let (c, role) = if named.contains(&i) {
            (NAMED, "named by the error")
        } else if near.contains(&i) {
            (NEAR, "neighbour of a named FPU")
        } else {
            (OTHER, "elsewhere")
        };
        let Some(&steps) = at.get(i) else { continue };
        pic.fpu(
            &inst.geometry.arms[i],
            &inst.zones,
            angles_of(steps),
            c,
            &u.id.to_string(),
            &format!(
                "FPU {} (driver {i}): {role}; {}",
                u.id,
                crate::report::words::steps(steps)
            ),
        );
    }
    pic.legend(Mark::Swatch, NAMED, "FPU named by the error");
    pic.legend(Mark::Swatch, NEAR, "its neighbours");
    pic.legend(Mark::Swatch, OTHER, "other FPUs (labels: layout ids)");
    pic.render(2000)
}

/// Writes `summary.json`, `paths.json`, `focal-plane.svg` and `paths.svg` into `dir`;
/// returns the files written.
pub fn write(
    dir: &Path,
    inst: &Instrument,
    obs: &Observation,
    problem: &Problem,
    plan: &Plan,
) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut written = Vec::new();
    let mut put = |name: &str, text: String| {
        let p = dir.join(name);
        crate::report::outputs::write(&p, &text)?;
        written.push(p);
        Ok::<(), String>(())
    };
    put(
        "summary.json",
        serde_json::to_string_pretty(obs).map_err(|e| e.to_string())?,
    )?;
    put(
        "paths.json",
        plan.to_path_file(&inst.layout, problem, &inst.layout.source)
            .to_json(),
    )?;
    put(
        "focal-plane.svg",
        focal_plane_svg(
            inst,
            problem,
            plan,
            &plan_title(inst, problem, plan, obs.planner),
        ),
    )?;
    put(
        "paths.svg",
        paths_svg(
            inst,
            problem,
            plan,
            &format!(
                "{}: planned fibre tracks of {} FPUs ({:?}, {} segments)",
                layout_name(inst),
                problem.assigned(),
                obs.planner,
                plan.mv.segments()
            ),
        ),
    )?;
    Ok(written)
}
