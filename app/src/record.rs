//! Recordings: a run's simulator inputs (client bytes with their times, faults, seed) and
//! every CAN frame it delivered; `replay` re-runs the inputs on a fresh simulator and
//! reports the first frame that differs, so a collision seen once is reproduced exactly.

use std::path::PathBuf;

use gateway_sim::{Grid, Recording};
use serde::{Deserialize, Serialize};

/// What was run.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Source {
    /// A scenario file's text, and the folder its layout paths are relative to.
    Scenario {
        /// The scenario.
        text: String,
        /// Its folder.
        base: PathBuf,
    },
    /// An observation: the PAF layout (none: the generated grid), of which only the
    /// `central` FPUs nearest the centre if given, and the simulator seed.
    Observe {
        /// Layout file.
        layout: Option<PathBuf>,
        /// Only this many FPUs nearest the centre.
        #[serde(default)]
        central: Option<usize>,
        /// Simulator seed.
        seed: u64,
        /// The simulator's positioning error model (absent in older recordings: none).
        #[serde(default)]
        errors: gateway_sim::ErrorModel,
    },
}

/// The recording format's version: a replay refuses any other (its fields may mean
/// something else, and "identical" would be a lie).
pub const VERSION: u32 = 1;

/// One delivered CAN frame: time (ticks), global bus, identifier, payload.
pub type Frame = (u64, usize, u16, Vec<u8>);

/// A recorded run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunRecording {
    /// Format version.
    pub version: u32,
    /// What was run.
    pub source: Source,
    /// The simulator's inputs.
    pub recording: Recording,
    /// Every CAN frame delivered.
    pub frames: Vec<Frame>,
}

pub(crate) fn frames_of(log: &[(u64, usize, fpu_firmware::wire::CanFrame)]) -> Vec<Frame> {
    log.iter()
        .map(|(t, bus, f)| (*t, *bus, f.raw_id(), f.payload().to_vec()))
        .collect()
}

impl RunRecording {
    /// Reads a recording's JSON (a leading byte-order mark dropped). Only its form is
    /// checked here; [`crate::replay::prepare`] checks it against its grid.
    pub fn from_json(text: &str) -> Result<RunRecording, String> {
        serde_json::from_str(focal_plane::text::strip_bom(text))
            .map_err(|e| format!("not a recording: {e}"))
    }

    /// The recording of a run on `grid` (built with its frame log on).
    pub fn capture(grid: &Grid, source: Source) -> RunRecording {
        RunRecording {
            version: VERSION,
            source,
            recording: grid.recording(),
            frames: frames_of(grid.frame_log.as_deref().unwrap_or(&[])),
        }
    }
}
