//! Sync-timing campaigns: many SYNC-triggered starts of every FPU, each FPU's first step
//! pulse timed by the simulator's logic analyser (exact virtual time), the spread per run,
//! a histogram, and runs flagged over a threshold — or with FPUs that never started, which
//! is how a broken trigger line shows.

use controller::driver::{Driver, DriverConfig, GridState};
use fpu_firmware::wire::Request;
use gateway_sim::{Grid, GridConfig};
use serde::Serialize;

use crate::observe::ObserveError;
use crate::session::link::run_until_idle;
use crate::setup::Instrument;

/// Simulator ticks per microsecond.
const TICKS_PER_US: f64 = 10.0;

/// Options of a campaign.
#[derive(Debug, Clone)]
pub struct SyncOptions {
    /// SYNC-triggered starts.
    pub runs: usize,
    /// A run whose spread exceeds this is flagged (µs).
    pub threshold_us: f64,
    /// Break the trigger line to this gateway (1 or 2; gateway 0 fires its own buses).
    pub broken_line: Option<usize>,
    /// Seed of the simulator (trigger jitter, gateway latencies).
    pub seed: u64,
    /// Capture files for every CAN frame of the campaign.
    pub capture: gateway_sim::capture::CaptureArgs,
}

impl Default for SyncOptions {
    fn default() -> Self {
        SyncOptions {
            runs: 300,
            threshold_us: 1000.0,
            broken_line: None,
            seed: 1,
            capture: Default::default(),
        }
    }
}

/// One start.
#[derive(Debug, Clone, Serialize)]
pub struct SyncRun {
    /// Run number (from 0).
    pub run: usize,
    /// Latest minus earliest first step (µs) among the FPUs that started.
    pub spread_us: f64,
    /// FPUs that started.
    pub started: usize,
    /// FPUs that did not start.
    pub missing: usize,
    /// Over the threshold, or FPUs missing.
    pub flagged: bool,
}

impl SyncRun {
    /// A run where `started` of `fpus` FPUs started within `spread_us`.
    fn of(run: usize, spread_us: f64, started: usize, fpus: usize, threshold_us: f64) -> SyncRun {
        let missing = fpus - started;
        SyncRun {
            run,
            spread_us,
            started,
            missing,
            flagged: spread_us > threshold_us || missing > 0,
        }
    }
}

/// A whole campaign.
#[derive(Debug, Clone, Serialize)]
pub struct Campaign {
    /// FPUs in the grid.
    pub fpus: usize,
    /// Threshold (µs).
    pub threshold_us: f64,
    /// Every run.
    pub runs: Vec<SyncRun>,
    /// Worst spread (µs).
    pub worst_us: f64,
    /// Mean spread (µs).
    pub mean_us: f64,
    /// Median spread (µs).
    pub median_us: f64,
    /// Runs flagged.
    pub flagged: usize,
    /// Histogram of the spreads: bin width (µs) and counts from 0.
    pub bin_us: f64,
    /// Counts per bin.
    pub histogram: Vec<usize>,
}

/// Runs a campaign on a simulated grid of `inst`'s layout.
pub fn campaign(inst: &Instrument, o: &SyncOptions) -> Result<Campaign, ObserveError> {
    let n = inst.layout.units.len();
    let mut g = Grid::new(inst.layout.clone(), grid_config(o)?)
        .map_err(|e| ObserveError::new(e.to_string()))?;
    g.capture = o
        .capture
        .open(g.buses.len(), 0)
        .map_err(ObserveError::new)?;
    let mut d = Driver::new(DriverConfig::new(n));
    d.connect();
    for f in 0..n {
        d.send(f, Request::PingFpu);
        d.send(f, Request::FindDatum(Default::default()));
    }
    run_until_idle(&mut d, &mut g, 60_000);
    if d.summary() != GridState::AtDatum {
        return Err(ObserveError::new(format!(
            "initialise: the grid is {:?}, expected AtDatum",
            d.summary()
        )));
    }
    // The same short alpha move everywhere (every FPU at the same angles: no contact).
    let one: &[[i32; 2]] = &[[62, 0]];
    let table: Vec<(usize, &[[i32; 2]])> = (0..n).map(|f| (f, one)).collect();
    d.upload(&table)
        .map_err(|e| ObserveError::new(crate::report::words::oversized_step(e)))?;
    run_until_idle(&mut d, &mut g, 10_000);
    let mut runs = Vec::with_capacity(o.runs);
    for run in 0..o.runs {
        g.first_steps.iter_mut().for_each(|t| *t = None);
        d.sync(1);
        run_until_idle(&mut d, &mut g, 2_000);
        let times: Vec<u64> = g.first_steps.iter().flatten().copied().collect();
        let spread = match (times.iter().min(), times.iter().max()) {
            (Some(lo), Some(hi)) => (hi - lo) as f64 / TICKS_PER_US,
            _ => 0.0,
        };
        runs.push(SyncRun::of(run, spread, times.len(), n, o.threshold_us));
        for f in 0..n {
            d.send(f, Request::RepeatMotion);
        }
        run_until_idle(&mut d, &mut g, 2_000);
    }
    finish_capture(g.capture.take(), o)?;
    Ok(summarise(n, o.threshold_us, runs))
}

/// The real-time variant: the simulator served in real time over pipes to the async
/// driver, and each FPU's start timed by the wall clock at the moment the simulator
/// processed it — the spread the process itself achieves (its scheduling included), not
/// the modelled hardware's. Runs inside a tokio runtime on the wall clock.
pub async fn campaign_real_time(
    inst: &Instrument,
    o: &SyncOptions,
) -> Result<Campaign, ObserveError> {
    use controller::driver::{DatumOptions, Dispatch, UploadOptions};
    use std::sync::{Arc, Mutex};
    let n = inst.layout.units.len();
    let mut grid = Grid::new(inst.layout.clone(), grid_config(o)?)
        .map_err(|e| ObserveError::new(e.to_string()))?;
    grid.capture = o
        .capture
        .open(grid.buses.len(), gateway_sim::capture::wall_epoch_ns())
        .map_err(ObserveError::new)?;
    let grid = Arc::new(Mutex::new(grid));
    let fail = |e: controller::driver::DriverError| ObserveError::new(e.to_string());
    let (mut d, _stop) = crate::session::link::connect_simulated(&grid)
        .await
        .map_err(fail)?;
    d.ping(&[]).await.map_err(fail)?;
    d.find_datum(&DatumOptions::default(), &[])
        .await
        .map_err(fail)?;
    let table: Vec<(usize, Vec<[i32; 2]>)> = (0..n).map(|f| (f, vec![[62, 0]])).collect();
    d.config_motion(&table, UploadOptions::default())
        .await
        .map_err(fail)?;
    let mut runs = Vec::with_capacity(o.runs);
    for run in 0..o.runs {
        grid.lock()
            .expect("grid")
            .first_steps_wall
            .iter_mut()
            .for_each(|t| *t = None);
        // A broken line leaves FPUs that never start: their motions time out, which is
        // what the run then reports.
        let _ = d.execute(Dispatch::Sync, &[]).await;
        let times: Vec<std::time::Instant> = grid
            .lock()
            .expect("grid")
            .first_steps_wall
            .iter()
            .flatten()
            .copied()
            .collect();
        let spread = match (times.iter().min(), times.iter().max()) {
            (Some(lo), Some(hi)) => hi.duration_since(*lo).as_secs_f64() * 1e6,
            _ => 0.0,
        };
        runs.push(SyncRun::of(run, spread, times.len(), n, o.threshold_us));
        let _ = d.repeat(&[]).await;
    }
    let sink = grid.lock().expect("grid").capture.take();
    finish_capture(sink, o)?;
    Ok(summarise(n, o.threshold_us, runs))
}

fn finish_capture(
    sink: Option<Box<dyn gateway_sim::capture::FrameSink>>,
    o: &SyncOptions,
) -> Result<(), ObserveError> {
    match sink {
        Some(mut s) => s
            .finish()
            .map_err(|e| ObserveError::new(format!("capture {}: {e}", o.capture.describe()))),
        None => Ok(()),
    }
}

fn grid_config(o: &SyncOptions) -> Result<GridConfig, ObserveError> {
    let mut config = GridConfig {
        seed: o.seed,
        ..GridConfig::default()
    };
    if let Some(g) = o.broken_line {
        if !(1..=2).contains(&g) {
            return Err(ObserveError::new(format!(
                "--broken-line {g}: only the lines to gateways 1 and 2 exist (gateway 0 fires its own buses)"
            )));
        }
        config.broken_line[g] = true;
    }
    Ok(config)
}

fn summarise(fpus: usize, threshold_us: f64, runs: Vec<SyncRun>) -> Campaign {
    let mut s: Vec<f64> = runs.iter().map(|r| r.spread_us).collect();
    s.sort_by(f64::total_cmp);
    let worst = s.last().copied().unwrap_or(0.0);
    let mean = s.iter().sum::<f64>() / s.len().max(1) as f64;
    let median = s.get(s.len() / 2).copied().unwrap_or(0.0);
    let bin = (worst.max(threshold_us) / 20.0).max(1.0);
    let mut histogram = vec![0; 21];
    for v in &s {
        histogram[((v / bin) as usize).min(20)] += 1;
    }
    Campaign {
        fpus,
        threshold_us,
        flagged: runs.iter().filter(|r| r.flagged).count(),
        runs,
        worst_us: worst,
        mean_us: mean,
        median_us: median,
        bin_us: bin,
        histogram,
    }
}

/// The histogram as text, one bin a line.
pub fn histogram_text(c: &Campaign) -> String {
    let top = c.histogram.iter().copied().max().unwrap_or(1).max(1);
    let mut out = String::new();
    for (k, &count) in c.histogram.iter().enumerate() {
        if count == 0 {
            continue;
        }
        let bar = "#".repeat((count * 50).div_ceil(top));
        out.push_str(&format!(
            "{:>8.1}–{:<8.1} µs {count:>5} {bar}\n",
            k as f64 * c.bin_us,
            (k + 1) as f64 * c.bin_us
        ));
    }
    out
}
