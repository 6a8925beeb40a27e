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

/// Writes `summary.json`, `paths.json` and `focal-plane.svg` into `dir`.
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
    )
}
