//! `fps verify`: the independent check of a path file.

use std::path::PathBuf;

use fps_app::setup::Instrument;
use planner::check::pathfile::{Outcome, PathFile};
use planner::model::ranges::Ranges;

/// `fps verify`'s options.
#[derive(clap::Args)]
pub struct Args {
    /// The path file.
    pub paths: PathBuf,
    /// PAF layout it was planned for (default: the layout the path file names, the
    /// generated grid or a layout file found at that path).
    #[arg(long)]
    pub layout: Option<PathBuf>,
    /// Travel ranges the paths must keep to: `driver` (default) or `mechanical`.
    #[arg(long, default_value = "driver")]
    pub ranges: Ranges,
}

/// Runs `fps verify`.
pub fn run(args: Args) -> Result<(), String> {
    let Args {
        paths,
        layout,
        ranges,
    } = args;
    let text = std::fs::read_to_string(&paths).map_err(|e| format!("{}: {e}", paths.display()))?;
    let file = PathFile::from_json(&text).map_err(|e| format!("{}: {e}", paths.display()))?;
    let (layout, said) = match layout {
        Some(p) => {
            let said = format!("layout {} (--layout)", p.display());
            (Some(p), said)
        }
        None => fps_app::report::pathclaims::named_layout(&file)
            .map_err(|e| format!("{}: {e}", paths.display()))?,
    };
    println!("{said}");
    let inst = Instrument::load_with(layout.as_deref(), ranges)?;
    fps_app::report::pathclaims::check(&file, &inst.layout)
        .map_err(|e| format!("{}: {e}", paths.display()))?;
    let (start, mv) = file
        .to_move(&inst.layout)
        .map_err(|e| format!("{}: {e}", paths.display()))?;
    let claims = file.claims(&inst.layout);
    let report = inst.verifier.verify_claims(&start, &mv, &claims);
    let id = |i: usize| inst.layout.units[i].id;
    for (i, why) in &report.outcomes {
        println!("outcome: FPU {} {why}", id(*i));
    }
    for c in &report.collisions {
        println!(
            "collision: FPUs {} and {} in segment {} at {:.2}",
            id(c.a),
            id(c.b),
            c.segment,
            c.at
        );
    }
    for (i, k) in &report.limits {
        let arms = &inst.verifier.arms()[*i];
        println!(
            "limit breach: FPU {} leaves {} (alpha {:.1}..{:.1}°, beta {:.1}..{:.1}°) after segment {k}",
            id(*i),
            inst.ranges.name(),
            arms.alpha_limits.0,
            arms.alpha_limits.1,
            arms.beta_limits.0,
            arms.beta_limits.1
        );
    }
    for (i, v) in &report.rules {
        println!(
            "motor rule {:?}: FPU {} segment {} {}",
            v.rule,
            id(*i),
            v.segment,
            if v.arm == 0 { "alpha" } else { "beta" }
        );
    }
    if let Some(s) = &report.shape {
        println!("shape: {s}");
    }
    if report.ok() {
        println!(
            "{}: {} FPUs, {} segments: verified, no contact, within {}, both rule sets hold, every outcome label true ({} on target within {} µm)",
            paths.display(),
            mv.waveforms.len(),
            mv.segments(),
            inst.ranges.name(),
            claims
                .iter()
                .filter(|c| c.outcome == Outcome::Reached)
                .count(),
            inst.layout.params.tolerance_um
        );
        Ok(())
    } else {
        Err(format!("{}: verification failed", paths.display()))
    }
}
