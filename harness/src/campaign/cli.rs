//! `fps campaign`: its options, progress lines and summary.

use std::path::PathBuf;
use std::time::Duration;

use super::generate::Space;
use super::{Options, campaign, summary};

/// Randomised fault campaign: runs generated from seeds (grid, operations, faults at
/// random times), each judged by the invariants; failing runs shrunk and written as
/// scenarios.
#[derive(Debug, clap::Args)]
pub struct CampaignArgs {
    /// Runs (1..=100000); run k has seed SEED + k.
    #[arg(long, default_value_t = 100, value_parser = fps_app::bounds::parse_runs)]
    pub runs: usize,
    /// Seed of run 0.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Runs at once (1..=64; default: the machine's cores).
    #[arg(long, value_parser = parse_jobs)]
    pub jobs: Option<usize>,
    /// Smallest grid drawn (7..=1062 FPUs; e.g. 381 for grids of two gateways, where
    /// trigger faults happen; at most --max-fpus).
    #[arg(long, default_value_t = 7, value_parser = parse_max_fpus)]
    pub min_fpus: usize,
    /// Largest grid drawn (7..=1062 FPUs of the generated MOONS-like grid).
    #[arg(long, default_value_t = 1062, value_parser = parse_max_fpus)]
    pub max_fpus: usize,
    /// Most faults in one run (0..=20).
    #[arg(long, default_value_t = 4, value_parser = parse_max_faults)]
    pub max_faults: usize,
    /// Most operations after the move (0..=10).
    #[arg(long, default_value_t = 3, value_parser = parse_max_steps)]
    pub max_steps: usize,
    /// Folder for the shrunk failing runs (scenario TOML).
    #[arg(long, default_value = "campaign-failures")]
    pub out: PathBuf,
    /// Runs the shrinker may spend on each failure (0: no shrinking).
    #[arg(long, default_value_t = 200)]
    pub shrink_budget: usize,
    /// Every run's result as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// No line per run.
    #[arg(long)]
    pub quiet: bool,
}

fn ranged(s: &str, lo: usize, hi: usize, what: &str) -> Result<usize, String> {
    let n: usize = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a whole number of {what}"))?;
    if (lo..=hi).contains(&n) {
        Ok(n)
    } else {
        Err(format!("{n} {what} is outside {lo}..={hi}"))
    }
}

fn parse_jobs(s: &str) -> Result<usize, String> {
    ranged(s, 1, 64, "jobs")
}

fn parse_max_fpus(s: &str) -> Result<usize, String> {
    ranged(s, 7, 1062, "FPUs")
}

fn parse_max_faults(s: &str) -> Result<usize, String> {
    ranged(s, 0, 20, "faults")
}

fn parse_max_steps(s: &str) -> Result<usize, String> {
    ranged(s, 0, 10, "operations")
}

/// Runs `fps campaign`; an error if any invariant failed.
pub fn run(a: CampaignArgs) -> Result<(), String> {
    if a.min_fpus > a.max_fpus {
        return Err(format!(
            "--min-fpus {} is more than --max-fpus {}",
            a.min_fpus, a.max_fpus
        ));
    }
    super::last_seed(a.seed, a.runs)?;
    fps_app::report::outputs::check_dir(&a.out, "--out")?;
    if let Some(j) = &a.json {
        fps_app::report::outputs::check_file(j, "--json")?;
    }
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let o = Options {
        runs: a.runs,
        seed: a.seed,
        jobs,
        space: Space {
            layout: focal_plane::grid::moons_like(),
            min_fpus: a.min_fpus,
            max_fpus: a.max_fpus,
            max_faults: a.max_faults,
            max_steps: a.max_steps,
        },
        out: Some(a.out.clone()),
        shrink_budget: a.shrink_budget,
        deadline: Duration::from_secs(4 * 3600),
        wall_limit: Duration::from_secs(900),
    };
    let quiet = a.quiet;
    let c = campaign(&o, |done, of, r| {
        let bad = !r.violations.is_empty();
        if !quiet || bad {
            println!(
                "[{done}/{of}] seed {}: {} FPUs, faults [{}], then [{}]: move {}{}",
                r.seed,
                r.fpus,
                r.faults.join(" "),
                r.operations.join(" "),
                r.result,
                if bad {
                    format!(" — INVARIANT FAILED: {}", r.violations[0])
                } else {
                    String::new()
                }
            );
        } else if done % 100 == 0 {
            println!("[{done}/{of}] …");
        }
    });
    print!("{}", summary::text(&c));
    if let Some(j) = &a.json {
        let text = serde_json::to_string_pretty(&c).map_err(|e| e.to_string())?;
        fps_app::report::outputs::write(j, &text)?;
    }
    let failed = c.failing().count();
    if failed > 0 {
        return Err(format!(
            "{failed} of {} runs broke an invariant",
            c.runs.len()
        ));
    }
    Ok(())
}
