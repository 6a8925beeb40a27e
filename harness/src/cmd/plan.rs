//! `fps plan`: a target file (or a generated field) planned into a verified path file.

use std::path::PathBuf;

use fps_app::observe;
use fps_app::report;

use super::common::Field;

/// `fps plan`'s options.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub field: Field,
    /// Path file to write (checked before planning).
    #[arg(long, default_value = "paths.json")]
    pub out: PathBuf,
    /// Also write an SVG of the end configuration here.
    #[arg(long)]
    pub svg: Option<PathBuf>,
}

/// Runs `fps plan`.
pub fn run(args: Args) -> Result<(), String> {
    let Args { field, out, svg } = args;
    fps_app::report::outputs::check_file(&out, "--out")?;
    if let Some(p) = &svg {
        fps_app::report::outputs::check_file(p, "--svg")?;
    }
    let (inst, set) = field.load(fps_app::observe::MOONS_MARGIN_UM)?;
    observe::nothing_to_move(&inst, &set).map_err(|e| e.to_string())?;
    let planner = field.planner;
    let problem = inst.problem(&set);
    let plan = inst
        .plan(&problem, planner, field.seed)
        .map_err(|e| e.to_string())?;
    let (conflict, beyond_reach) = report::dropped(&problem);
    println!(
        "{planner:?}: {} of {} planned FPUs on target ({} targets: {} dropped in conflict, {} beyond reach), {} segments within {}, planning {:.2} s, verification {:.2} s",
        plan.reached(),
        problem.assigned(),
        set.targets.len(),
        conflict,
        beyond_reach,
        plan.mv.segments(),
        inst.ranges.name(),
        plan.planning.as_secs_f64(),
        plan.verification.as_secs_f64()
    );
    let file = plan.to_path_file(&inst.layout, &problem, &inst.layout.source);
    fps_app::report::outputs::write(&out, &file.to_json())?;
    let mut written = vec![out];
    if let Some(p) = svg {
        let title = report::plan_title(&inst, &problem, &plan, planner);
        fps_app::report::outputs::write(
            &p,
            &report::focal_plane_svg(&inst, &problem, &plan, &title),
        )?;
        written.push(p);
    }
    println!("wrote {}", fps_app::report::outputs::listed(&written));
    Ok(())
}
