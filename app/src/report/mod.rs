//! Report folders: the observation's JSON summary and SVG pictures of the focal plane;
//! and, in the submodules, the text and files every command writes for people.

pub mod ids; // layout ids for people, driver ids beside them
pub mod outputs; // output files and folders, checked before the work starts
pub mod pathclaims; // what a path file claims about itself (layout, segment duration)
pub mod status_text; // `fps status` as a table for people
pub mod words; // values as people read them: steps, FPS flags, decoded frames

use std::path::{Path, PathBuf};

use focal_plane::Point;
use focal_plane::svg::{Mark, Picture};
use planner::check::pathfile::Outcome;
use planner::check::verify::angles_of;
use planner::problem::Why;
use planner::{Goal, Plan, Problem};

use crate::observe::Observation;
use crate::setup::Instrument;

/// Colour of an outcome in the pictures.
/// (The pictures tell a stop in conflict from a stop short by [`Shown`]; an outcome
/// alone, as a path file has it, takes the colour of its usual kind.)
pub fn colour(o: Outcome) -> &'static str {
    match o {
        Outcome::Reached => Shown::Reached,
        Outcome::Stopped => Shown::StoppedShort,
        Outcome::Unreachable => Shown::Unreachable,
        Outcome::NotAssigned => Shown::NoTarget,
        Outcome::Fixed => Shown::Fixed,
    }
    .colour()
}

/// What a picture shows of an FPU: its outcome, with an FPU that stopped short of its
/// target (a failure of the move) told apart from one whose target was dropped in
/// conflict before planning (the conflict check's choice, many on a dense field).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shown {
    /// On its target.
    Reached,
    /// Planned, but it did not get there.
    StoppedShort,
    /// Its target was dropped in conflict with a neighbour's.
    Conflict,
    /// Its target is beyond its reach.
    Unreachable,
    /// No target given.
    NoTarget,
    /// Locked or broken: a fixed obstacle.
    Fixed,
}

impl Shown {
    /// FPU `i` of `plan`.
    pub fn of(plan: &Plan, i: usize) -> Shown {
        let r = plan.results[i];
        match r.outcome {
            Outcome::Reached => Shown::Reached,
            _ if r.why == Some(Why::TargetConflict) => Shown::Conflict,
            Outcome::Stopped => Shown::StoppedShort,
            Outcome::Unreachable => Shown::Unreachable,
            Outcome::NotAssigned => Shown::NoTarget,
            Outcome::Fixed => Shown::Fixed,
        }
    }

    /// Its colour in the pictures: stopped short is the one red, the conflict check's
    /// drops a muted violet.
    pub fn colour(self) -> &'static str {
        match self {
            Shown::Reached => "#2a8a2a",
            Shown::StoppedShort => "#e0102a",
            Shown::Conflict => "#8c7ab8",
            Shown::Unreachable => "#e08000",
            Shown::NoTarget => "#909090",
            Shown::Fixed => "#202020",
        }
    }

    /// What it means, for the legends.
    pub fn meaning(self) -> &'static str {
        match self {
            Shown::Reached => "on target",
            Shown::StoppedShort => "stopped short of its target",
            Shown::Conflict => "target dropped in conflict",
            Shown::Unreachable => "target beyond reach",
            Shown::NoTarget => "no target",
            Shown::Fixed => "locked or broken (fixed)",
        }
    }

    /// Every kind, in the legends' order.
    pub const ALL: [Shown; 6] = [
        Shown::Reached,
        Shown::StoppedShort,
        Shown::Conflict,
        Shown::Unreachable,
        Shown::NoTarget,
        Shown::Fixed,
    ];
}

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

/// Legend entries for the kinds of FPU that occur in `plan`.
fn outcome_legend(pic: &mut Picture, plan: &Plan) {
    for k in Shown::ALL {
        if (0..plan.results.len()).any(|i| Shown::of(plan, i) == k) {
            pic.legend(Mark::Swatch, k.colour(), &format!("FPU: {}", k.meaning()));
        }
    }
}

/// Colours of the targets: reached, not reached after planning (stopped short), and
/// dropped before planning (conflict, beyond reach).
const TARGET_REACHED: &str = "#000";
const TARGET_MISSED: &str = "#e0102a";
const TARGET_DROPPED: &str = "#8c7ab8";

/// The failure made to stand out among a thousand FPUs: a ring in the stopped-short red
/// just outside the patrol circle of every FPU that stopped short (over the FPUs, under
/// the labels); whether there was one. (What it means goes in the legend.)
fn ring_stopped_short(pic: &mut Picture, inst: &Instrument, plan: &Plan) -> bool {
    let mut any = false;
    for (i, u) in inst.layout.units.iter().enumerate() {
        if Shown::of(plan, i) != Shown::StoppedShort {
            continue;
        }
        any = true;
        let a = &inst.geometry.arms[i];
        let r = a.l1 + a.l2 + RING_GAP_MM;
        let ring: Vec<Point> = (0..=RING_POINTS)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / RING_POINTS as f64;
                Point::new(a.centre.x + r * t.cos(), a.centre.y + r * t.sin())
            })
            .collect();
        let tip = format!("ring: FPU {} stopped short of its target", u.id);
        pic.path(&ring, Shown::StoppedShort.colour(), RING_WIDTH_MM, &tip);
    }
    any
}

/// The ring's distance outside the patrol circle, width (mm) and points.
const RING_GAP_MM: f64 = 1.5;
const RING_WIDTH_MM: f64 = 1.6;
const RING_POINTS: usize = 96;

/// Its legend entry.
pub const RING_MEANING: &str = "ring: an FPU that stopped short (the move's failure)";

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

/// The focal plane at the end of `plan`: every FPU with its zones, coloured by what
/// became of it ([`Shown`]), those that stopped short ringed, and every target given,
/// kept or dropped (black: reached; red: not reached; violet: dropped before planning).
pub fn focal_plane_svg(inst: &Instrument, problem: &Problem, plan: &Plan, title: &str) -> String {
    let mut pic = Picture::new(title);
    let net = plan.mv.net();
    for (i, u) in inst.layout.units.iter().enumerate() {
        let end = [
            problem.start[i][0] + net[i][0],
            problem.start[i][1] + net[i][1],
        ];
        pic.fpu(
            &inst.geometry.arms[i],
            &inst.zones,
            angles_of(end),
            Shown::of(plan, i).colour(),
            &u.id.to_string(),
            &tip(inst, problem, plan, i),
        );
    }
    let (mut missed, mut dropped) = (false, false);
    for i in 0..problem.goals.len() {
        if let Some(point) = problem.target(i) {
            let colour = match Shown::of(plan, i) {
                Shown::Reached => TARGET_REACHED,
                Shown::Conflict | Shown::Unreachable => {
                    dropped = true;
                    TARGET_DROPPED
                }
                _ => {
                    missed = true;
                    TARGET_MISSED
                }
            };
            let whose = format!("target of FPU {}", inst.layout.units[i].id);
            pic.point(point, 0.6, colour, &whose);
        }
    }
    let ringed = ring_stopped_short(&mut pic, inst, plan);
    outcome_legend(&mut pic, plan);
    if ringed {
        pic.legend(Mark::Line, Shown::StoppedShort.colour(), RING_MEANING);
    }
    pic.legend(Mark::Dot, TARGET_REACHED, "target reached");
    if missed {
        pic.legend(Mark::Dot, TARGET_MISSED, "target not reached");
    }
    if dropped {
        pic.legend(Mark::Dot, TARGET_DROPPED, "target dropped before planning");
    }
    pic.render(2000)
}

/// The planned paths: every FPU's fibre track over the move, coloured by what became of
/// the FPU, on the FPUs drawn faintly at their start (those that stopped short in their
/// own colour and ringed, with or without a track), with the targets.
pub fn paths_svg(inst: &Instrument, problem: &Problem, plan: &Plan, title: &str) -> String {
    let mut pic = Picture::new(title);
    let mut short = false;
    for (i, u) in inst.layout.units.iter().enumerate() {
        let fill = if Shown::of(plan, i) == Shown::StoppedShort {
            short = true;
            Shown::StoppedShort.colour()
        } else {
            START
        };
        pic.fpu(
            &inst.geometry.arms[i],
            &inst.zones,
            angles_of(problem.start[i]),
            fill,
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
        pic.path(&track, Shown::of(plan, i).colour(), 0.25, &whose);
    }
    ring_stopped_short(&mut pic, inst, plan);
    for (i, g) in problem.goals.iter().enumerate() {
        if let Goal::Target { point, .. } = g {
            let whose = format!("target of FPU {}", inst.layout.units[i].id);
            let colour = if Shown::of(plan, i) == Shown::StoppedShort {
                TARGET_MISSED
            } else {
                TARGET_REACHED
            };
            pic.point(*point, 0.4, colour, &whose);
        }
    }
    pic.legend(Mark::Swatch, START, "FPU at the start of the move");
    if short {
        pic.legend(
            Mark::Swatch,
            Shown::StoppedShort.colour(),
            "FPU that stopped short (at its start)",
        );
        pic.legend(Mark::Line, Shown::StoppedShort.colour(), RING_MEANING);
    }
    for k in Shown::ALL {
        let moved = |i: usize| plan.mv.waveforms[i].iter().any(|s| *s != [0, 0]);
        if (0..plan.results.len()).any(|i| Shown::of(plan, i) == k && moved(i)) {
            pic.legend(
                Mark::Line,
                k.colour(),
                &format!("fibre track: {}", k.meaning()),
            );
        }
    }
    pic.legend(Mark::Dot, TARGET_REACHED, "planned target");
    if short {
        pic.legend(Mark::Dot, TARGET_MISSED, "target not reached");
    }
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
