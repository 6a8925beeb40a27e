//! Option groups several commands share (flattened into their `Args`): how many FPUs
//! the grid has ([`GridSize`], `--fpus`), where the layout and targets come from
//! ([`Field`]), gateways talked to directly ([`Gateway`]), and a grid on external
//! gateways with its status database ([`External`]).

use std::path::{Path, PathBuf};

use focal_plane::layout::Layout;

use fps_app::observe;
use fps_app::session::ops;
use fps_app::setup::{Instrument, Planner};
use gateway_sim::capture::CaptureArgs;
use planner::model::ranges::Ranges;

/// `--fpus N`: the grid is the N FPUs nearest the layout's centre, as `fps sim --fpus N`
/// serves it. Every command that talks to a grid takes it.
#[derive(clap::Args, Clone, Copy, Debug, Default)]
pub struct GridSize {
    /// FPUs in the grid: the N nearest the layout's centre, driver ids 0..N (what `fps sim
    /// --fpus N` serves; give both the same N). Default: every FPU of the layout.
    #[arg(long, value_name = "N", value_parser = fps_app::bounds::parse_fpus)]
    pub fpus: Option<usize>,
}

impl GridSize {
    /// The layout, or its `--fpus` central FPUs.
    pub fn layout(&self, layout: Layout) -> Result<Layout, String> {
        match self.fpus {
            Some(n) => layout.patch(n).map_err(|e| format!("--fpus {e}")),
            None => Ok(layout),
        }
    }

    /// `path`'s layout (default: the generated grid), or its `--fpus` central FPUs.
    pub fn load(&self, path: Option<&Path>) -> Result<Layout, String> {
        let layout = match path {
            None => focal_plane::grid::moons_like(),
            Some(p) => Layout::read(p).map_err(|e| format!("{}: {e}", p.display()))?,
        };
        self.layout(layout)
    }

    /// `e`, with the hint when it says that only some FPUs of a grid of `fpus` answer
    /// ("start: 1042 FPUs do not answer (first FPU 21)", or a camera that "sees 20 FPUs,
    /// the grid has 1062"): a grid served with fewer FPUs needs the same `--fpus`.
    pub fn explain(e: String, fpus: usize) -> String {
        if e.contains("give --fpus") || e.contains("give `--fpus") {
            return e; // (said already where the error was made)
        }
        let number_before = |at: usize| {
            e[..at]
                .rsplit(|c: char| !c.is_ascii_digit())
                .next()
                .and_then(|n| n.parse::<usize>().ok())
        };
        let silent = e.find(" FPUs do not answer").and_then(number_before);
        if let Some(hint) = silent.and_then(|k| fps_app::session::way_out::smaller_grid(fpus, k)) {
            return format!("{e}: {hint}");
        }
        match e.find(" FPUs, the grid has ").and_then(number_before) {
            Some(seen) if e.contains("it sees ") && 0 < seen && seen < fpus => format!(
                "{e}: the camera sees {seen} of the layout's {fpus} FPUs: if the grid is that small (`fps sim --fpus {seen}`), give `--fpus {seen}`"
            ),
            _ => e,
        }
    }
}

/// Where the layout and the targets come from, and how to plan.
#[derive(clap::Args)]
pub struct Field {
    /// PAF layout (default: the generated MOONS-like grid).
    #[arg(long)]
    pub layout: Option<PathBuf>,
    /// The grid's size (`--fpus N`).
    #[command(flatten)]
    pub size: GridSize,
    /// Target file (default: a generated STARE field).
    #[arg(long)]
    pub targets: Option<PathBuf>,
    /// Density of the generated field (targets per arcmin², 0 < D ≤ 100).
    #[arg(long, default_value_t = 5.0, allow_negative_numbers = true, value_parser = fps_app::bounds::parse_density)]
    pub density: f64,
    /// Planner: scrooge or dnf.
    #[arg(long, default_value_t = Planner::Scrooge)]
    pub planner: Planner,
    /// Seed of the field, the simulator and the planner.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Travel ranges plans keep to: `driver` (the MOONS grid driver's default safe
    /// ranges, spec §6.1: alpha −180.2..159°, beta −179.3..141°, within the layout's
    /// limits) or `mechanical` (the layout's limits; the real driver refuses such paths).
    /// With a status database, its per-FPU limits replace the driver's defaults.
    #[arg(long, default_value = "driver")]
    pub ranges: Ranges,
    /// Room the planners keep between zones on top of the layout's SAFETY for the blind
    /// move's positioning error (µm per zone, 0 to 1000). Default: 100, what uncalibrated
    /// MOONS-like FPUs need (`fps observe --errors none`: 0).
    #[arg(long, value_name = "UM", value_parser = fps_app::bounds::parse_margin_um)]
    pub margin_um: Option<f64>,
}

/// Gateways to talk to directly (no status database).
#[derive(clap::Args)]
pub struct Gateway {
    /// Gateways, comma-separated HOST:PORT in gateway order (HOST an address or a name).
    #[arg(long, value_delimiter = ',', required = true, value_parser = fps_app::address::parse_gateway)]
    pub gateways: Vec<std::net::SocketAddr>,
    /// FPUs in the grid (`--fpus N`; default: the generated MOONS-like grid's).
    #[command(flatten)]
    pub size: GridSize,
    /// Captures of every CAN frame on the TCP streams to the gateways.
    #[command(flatten)]
    pub capture: CaptureArgs,
}

/// A runtime, a driver on the gateways and the captures of its streams.
pub type Connected = (
    tokio::runtime::Runtime,
    controller::driver::GridDriver,
    fps_app::session::tap::Tap,
);

impl Gateway {
    /// Connects a driver (no controller) in real time.
    pub fn connect(&self) -> Result<Connected, String> {
        let n = self
            .size
            .fpus
            .unwrap_or_else(|| focal_plane::grid::moons_like().units.len());
        let rt = observe::real_time_runtime().map_err(|e| e.to_string())?;
        let (d, tap) = rt.block_on(fps_app::session::tap::connect_tcp(
            &self.gateways,
            controller::driver::DriverConfig::new(n),
            &self.capture,
        ))?;
        Ok((rt, d, tap))
    }
}

/// A grid on external gateways, and the controller's status database.
#[derive(clap::Args)]
pub struct External {
    /// Gateways, comma-separated HOST:PORT in gateway order (HOST an address or a name).
    #[arg(long, value_delimiter = ',', required = true, value_parser = fps_app::address::parse_gateway)]
    pub gateways: Vec<std::net::SocketAddr>,
    /// Status database directory.
    #[arg(long)]
    pub db: PathBuf,
    /// PAF layout (default: the generated MOONS-like grid).
    #[arg(long)]
    pub layout: Option<PathBuf>,
    /// The grid's size (`--fpus N`).
    #[command(flatten)]
    pub size: GridSize,
    /// Log level of the controller's journal (error, warn, info, debug, trace).
    #[arg(long, default_value = "info")]
    pub log_level: tracing::Level,
    /// Health-log entries kept per FPU in the status database (the oldest go first).
    #[arg(long, default_value_t = controller::db::HEALTH_KEEP, value_parser = fps_app::bounds::parse_keep)]
    pub health_keep: usize,
}

impl External {
    /// The status database named.
    pub fn db(&self) -> ops::Db {
        ops::Db {
            dir: self.db.clone(),
            health_keep: self.health_keep,
        }
    }

    /// Starts the journal's logging and loads the layout (its central `--fpus` only).
    pub fn instrument(&self) -> Result<std::sync::Arc<Instrument>, String> {
        gateway_sim::cli::init_logging(self.log_level);
        let inst = Instrument::of(self.size.load(self.layout.as_deref())?)?;
        Ok(std::sync::Arc::new(inst))
    }

    /// Runs `f` on a real-time runtime.
    pub fn block_on<T>(
        &self,
        f: impl std::future::Future<Output = Result<T, String>>,
    ) -> Result<T, String> {
        observe::real_time_runtime()
            .map_err(|e| e.to_string())?
            .block_on(f)
    }
}

impl Field {
    /// The instrument (with `--margin-um`, else `default_margin_um`) and the target set.
    pub fn load(
        &self,
        default_margin_um: f64,
    ) -> Result<(Instrument, focal_plane::targets::TargetSet), String> {
        let layout = self.size.load(self.layout.as_deref())?;
        let inst = Instrument::with_ranges(layout, self.ranges.clone())?
            .with_margin(self.margin_um.unwrap_or(default_margin_um) / 1000.0)?;
        let set = inst.targets(self.targets.as_deref(), self.density, self.seed)?;
        Ok((inst, set))
    }
}
