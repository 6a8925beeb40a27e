//! `fps verify`: the independent check of a path file.

use std::path::PathBuf;

use focal_plane::kinematics;
use fps_app::setup::Instrument;
use planner::check::pathfile::{Outcome, PathFile};
use planner::check::verify::ARM_NAMES;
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
    /// With `--layout`: its central N FPUs (a file planned with `--fpus N`; without
    /// `--layout`, a name ending `(central N)` says so itself).
    #[command(flatten)]
    pub size: super::common::GridSize,
    /// Travel ranges the paths must keep to: `driver` (default) or `mechanical`.
    #[arg(long, default_value = "driver")]
    pub ranges: Ranges,
}

/// Runs `fps verify`.
pub fn run(args: Args) -> Result<(), String> {
    let Args {
        paths,
        layout,
        size,
        ranges,
    } = args;
    let text = std::fs::read_to_string(&paths).map_err(|e| format!("{}: {e}", paths.display()))?;
    let file = PathFile::from_json(focal_plane::text::strip_bom(&text))
        .map_err(|e| format!("{}: {e}", paths.display()))?;
    let (layout, said) = match layout {
        Some(p) => {
            let said = format!("layout {} (--layout)", p.display());
            (size.load(Some(&p))?, said)
        }
        None if size.fpus.is_some() => {
            return Err(
                "--fpus goes with --layout: without it the path file names its grid".into(),
            );
        }
        None => fps_app::report::pathclaims::named_layout(&file)
            .map_err(|e| format!("{}: {e}", paths.display()))?,
    };
    println!("{said}");
    let inst = Instrument::with_ranges(layout, ranges)?;
    fps_app::report::pathclaims::check(&file, &inst.layout)
        .map_err(|e| format!("{}: {e}", paths.display()))?;
    let (start, mv) = file
        .to_move(&inst.layout)
        .map_err(|e| format!("{}: {e}", paths.display()))?;
    let claims = file.claims(&inst.layout);
    let report = inst.verifier.verify_claims(&start, &mv, &claims);
    // Which pose, arm, value and limit of every breach the report counts.
    let ranges = inst.verifier.range_findings(&start, &mv);
    let id = |i: usize| inst.layout.units[i].id;
    let ranges_name = inst.ranges.name();
    // Every finding, FPUs by layout id, what makes the move unsafe first; printed, and the
    // first named in the error.
    let mut findings = Vec::new();
    if let Some(s) = &report.shape {
        findings.push(format!("shape: {s}"));
    }
    for b in &ranges.breaches {
        findings.push(format!(
            "limit breach: {}",
            b.describe(id(b.fpu), ranges_name)
        ));
    }
    for c in &report.collisions {
        findings.push(format!(
            "collision: FPUs {} and {} in segment {} at {:.2}",
            id(c.a),
            id(c.b),
            c.segment,
            c.at
        ));
    }
    for (i, v) in &report.rules {
        findings.push(format!(
            "motor rule {:?}: FPU {} segment {} {}",
            v.rule,
            id(*i),
            v.segment,
            ARM_NAMES[v.arm.min(1)]
        ));
    }
    for (i, why) in &report.outcomes {
        findings.push(format!("outcome: FPU {} {why}", id(*i)));
    }
    for f in &findings {
        println!("{f}");
    }
    for &(i, arm) in &ranges.returning {
        let a = &inst.verifier.arms()[i];
        let (lo, hi) = if arm == 0 {
            a.alpha_limits
        } else {
            a.beta_limits
        };
        println!(
            "way back: FPU {} starts with {} {:.1}° ({} steps), outside {ranges_name} ({lo:.1}..{hi:.1}°), and the move brings it back inside",
            id(i),
            ARM_NAMES[arm],
            if arm == 0 {
                kinematics::alpha_deg(start[i][0])
            } else {
                kinematics::beta_deg(start[i][1])
            },
            start[i][arm]
        );
    }
    if report.ok() {
        println!(
            "{}: {} FPUs, {} segments: verified, no contact, within {}{}, both rule sets hold, every outcome label true ({} on target within {} µm)",
            paths.display(),
            mv.waveforms.len(),
            mv.segments(),
            ranges_name,
            if ranges.returning.is_empty() {
                String::new()
            } else {
                format!(
                    " (but for {} arm(s) that start outside them and are brought back inside)",
                    ranges.returning.len()
                )
            },
            claims
                .iter()
                .filter(|c| c.outcome == Outcome::Reached)
                .count(),
            inst.layout.params.tolerance_um
        );
        Ok(())
    } else {
        Err(format!(
            "{}: verification failed: {}{}",
            paths.display(),
            findings.first().map_or("", String::as_str),
            match findings.len() {
                0 | 1 => String::new(),
                n => format!(" (and {} more, listed above)", n - 1),
            }
        ))
    }
}
