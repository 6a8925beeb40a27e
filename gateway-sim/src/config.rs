//! How a simulated grid is built: its seed, clocks, firmware and trigger lines. Apart from
//! `grid` so that what faults change in it does not tie them to the grid itself.

use focal_plane::kinematics::ArmAngles;
use fpu_firmware::{FirmwareConfig, Ticks};

use crate::gateway::GatewayTiming;
use crate::mechanics::ErrorModel;
use crate::node::SwitchGeometry;

/// How the grid is built.
#[derive(Debug, Clone)]
pub struct GridConfig {
    /// Seed of every random draw.
    pub seed: u64,
    /// World tick: busy firmware is polled and contacts looked at this often.
    pub world_tick: Ticks,
    /// Gateway timing.
    pub timing: GatewayTiming,
    /// Switch positions.
    pub switches: SwitchGeometry,
    /// Firmware build parameters of every FPU.
    pub firmware: FirmwareConfig,
    /// Physical arm angles at power-on.
    pub start: ArmAngles,
    /// Trigger line to gateway g broken (index 0 unused: the master fires its own buses).
    pub broken_line: [bool; 3],
    /// Extra trigger-line delay to each gateway (ticks).
    pub extra_line_delay: [Ticks; 3],
    /// Gateways that listen, however few FPUs there are (default 3, as on the instrument):
    /// the real grid driver connects to all of them and configures SYNC on each, so a
    /// small grid still serves three, the ones beyond its FPUs with empty buses. Raised to
    /// what the FPUs need if lower.
    pub gateways: usize,
    /// The positioning error model (default: none, the mechanics exact).
    pub errors: ErrorModel,
}

impl Default for GridConfig {
    fn default() -> Self {
        GridConfig {
            seed: 1,
            world_tick: 10_000,
            timing: GatewayTiming::default(),
            switches: SwitchGeometry::default(),
            firmware: FirmwareConfig::default(),
            start: ArmAngles {
                alpha: -180.0,
                beta: 0.0,
            },
            broken_line: [false; 3],
            extra_line_delay: [0; 3],
            gateways: focal_plane::canmap::MAX_GATEWAYS,
            errors: ErrorModel::default(),
        }
    }
}
