//! `fps sync-test`: the sync-timing campaign: the spread of SYNC-triggered starts, a histogram.

use std::path::PathBuf;

use fps_app::observe;
use fps_app::setup::Instrument;
use fps_app::sync;
use gateway_sim::capture::CaptureArgs;

/// `fps sync-test`'s options.
#[derive(clap::Args)]
pub struct Args {
    /// SYNC-triggered starts (1..=100000).
    #[arg(long, default_value_t = 300, value_parser = fps_app::bounds::parse_runs)]
    pub runs: usize,
    /// Flag runs whose spread exceeds this (ms, 0 < T ≤ 1000).
    #[arg(long, default_value_t = 1.0, value_parser = fps_app::bounds::parse_threshold_ms)]
    pub threshold_ms: f64,
    /// Break the trigger line to gateway 1 or 2.
    #[arg(long, value_parser = fps_app::bounds::parse_broken_line)]
    pub broken_line: Option<usize>,
    /// PAF layout (default: the generated MOONS-like grid).
    #[arg(long)]
    pub layout: Option<PathBuf>,
    /// Seed of the simulator.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Report folder (sync.json, sync-histogram.svg).
    #[arg(long, default_value = "fps-report")]
    pub report: PathBuf,
    /// Run the simulator in real time and time each start by the wall clock when the
    /// process handled it: the spread of this process itself, scheduling included.
    #[arg(long)]
    pub real_time: bool,
    /// Captures of every CAN frame of the campaign.
    #[command(flatten)]
    pub capture: CaptureArgs,
}

/// Runs `fps sync-test`.
pub fn run(args: Args) -> Result<(), String> {
    let Args {
        runs,
        threshold_ms,
        broken_line,
        layout,
        seed,
        report: dir,
        real_time,
        capture,
    } = args;
    fps_app::report::outputs::check_dir(&dir, "--report")?;
    capture.check()?;
    let inst = Instrument::load(layout.as_deref())?;
    let options = sync::SyncOptions {
        runs,
        threshold_us: threshold_ms * 1000.0,
        broken_line,
        seed,
        capture: capture.clone(),
    };
    let c = if real_time {
        observe::real_time_runtime()
            .map_err(|e| e.to_string())?
            .block_on(sync::campaign_real_time(&inst, &options))
    } else {
        sync::campaign(&inst, &options)
    }
    .map_err(|e| e.to_string())?;
    for r in c.runs.iter().filter(|r| r.flagged).take(20) {
        println!(
            "run {}: spread {:.1} µs, {} started, {} did not start",
            r.run, r.spread_us, r.started, r.missing
        );
    }
    println!(
        "{} runs of {} FPUs: worst spread {:.1} µs, median {:.1} µs, mean {:.1} µs; {} runs flagged (over {threshold_ms} ms or FPUs not started)",
        c.runs.len(),
        c.fpus,
        c.worst_us,
        c.median_us,
        c.mean_us,
        c.flagged
    );
    print!("{}", sync::histogram_text(&c));
    if capture.wanted() {
        println!("capture written ({})", capture.describe());
    }
    let json = dir.join("sync.json");
    let svg = dir.join("sync-histogram.svg");
    fps_app::report::outputs::write(
        &json,
        &serde_json::to_string_pretty(&c).map_err(|e| e.to_string())?,
    )?;
    fps_app::report::outputs::write(&svg, &crate::sync_svg::histogram(&c))?;
    println!("wrote {}", fps_app::report::outputs::listed(&[json, svg]));
    if c.flagged > 0 {
        return Err(format!("{} of {} runs flagged", c.flagged, c.runs.len()));
    }
    Ok(())
}
