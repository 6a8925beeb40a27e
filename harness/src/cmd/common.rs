//! Option groups several commands share (flattened into their `Args`): where the layout
//! and targets come from ([`Field`]), gateways talked to directly ([`Gateway`]), and a
//! grid on external gateways with its status database ([`External`]).

use std::path::PathBuf;

use fps_app::observe;
use fps_app::session::ops;
use fps_app::setup::{Instrument, Planner};
use gateway_sim::capture::CaptureArgs;
use planner::model::ranges::Ranges;

/// Where the layout and the targets come from, and how to plan.
#[derive(clap::Args)]
pub struct Field {
    /// PAF layout (default: the generated MOONS-like grid).
    #[arg(long)]
    pub layout: Option<PathBuf>,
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
    /// FPUs in the grid (driver ids 0..N; default: the generated MOONS-like grid's).
    #[arg(long, value_parser = fps_app::bounds::parse_fpus)]
    pub fpus: Option<usize>,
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
    /// Only the N positioners nearest the field centre (as `fps sim --fpus`).
    #[arg(long)]
    pub fpus: Option<usize>,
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
        let inst = Instrument::load(self.layout.as_deref())?;
        let inst = match self.fpus {
            Some(n) => Instrument::of(inst.layout.patch(n).map_err(|e| format!("--fpus {e}"))?)?,
            None => inst,
        };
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
        let inst = Instrument::load_with(self.layout.as_deref(), self.ranges.clone())?
            .with_margin(self.margin_um.unwrap_or(default_margin_um) / 1000.0)?;
        let set = inst.targets(self.targets.as_deref(), self.density, self.seed)?;
        Ok((inst, set))
    }
}
