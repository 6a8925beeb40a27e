//! Report folders: the observation's JSON summary and SVG pictures of the focal plane.

use std::path::Path;

use controller::plan::pathfile::Outcome;
use controller::plan::verify::angles_of;
use controller::plan::{Goal, Plan, Problem};
use focal_plane::svg::Picture;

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

/// The focal plane at the end of `plan`: every FPU with its zones, coloured by outcome,
/// and every target (black: reached; red: missed).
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
        );
    }
    for (i, g) in problem.goals.iter().enumerate() {
        if let Goal::Target { point, .. } = g {
            let hit = plan.results[i].outcome == Outcome::Reached;
            pic.point(*point, 0.6, if hit { "#000" } else { "#f00" });
        }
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
            "#c8c8c8",
            &u.id.to_string(),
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
        pic.path(&track, colour(plan.results[i].outcome), 0.25);
    }
    for g in &problem.goals {
        if let Goal::Target { point, .. } = g {
            pic.point(*point, 0.4, "#000");
        }
    }
    pic.render(2000)
}

/// A collision snapshot: the FPUs at `at` (steps), those named drawn red with their
/// zones, their neighbours orange, everyone else grey.
pub fn snapshot_svg(inst: &Instrument, at: &[[i32; 2]], named: &[usize], title: &str) -> String {
    let mut pic = Picture::new(title);
    let near: Vec<usize> = named
        .iter()
        .flat_map(|&f| inst.neighbours.nearest[f].iter().copied())
        .collect();
    for (i, u) in inst.layout.units.iter().enumerate() {
        let c = if named.contains(&i) {
            "#d02020"
        } else if near.contains(&i) {
            "#e08000"
        } else {
            "#b0b0b0"
        };
        pic.fpu(
            &inst.geometry.arms[i],
            &inst.zones,
            angles_of(at[i]),
            c,
            &u.id.to_string(),
        );
    }
    pic.render(2000)
}

/// Writes `summary.json`, `paths.json`, `focal-plane.svg` and `paths.svg` into `dir`.
pub fn write(
    dir: &Path,
    inst: &Instrument,
    obs: &Observation,
    problem: &Problem,
    plan: &Plan,
) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let put = |name: &str, text: String| {
        let p = dir.join(name);
        std::fs::write(&p, text).map_err(|e| format!("{}: {e}", p.display()))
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
    let title = format!(
        "{}: {} of {} planned FPUs on target ({:?})",
        inst.layout.source, obs.reached, obs.planned, obs.planner
    );
    put(
        "focal-plane.svg",
        focal_plane_svg(inst, problem, plan, &title),
    )?;
    put(
        "paths.svg",
        paths_svg(
            inst,
            problem,
            plan,
            &format!("{}: planned fibre paths", inst.layout.source),
        ),
    )
}
