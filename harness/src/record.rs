//! Recordings: a run's simulator inputs (client bytes with their times, faults, seed) and
//! every CAN frame it delivered; a replay re-runs the inputs on a fresh simulator and
//! reports the first frame that differs, so a collision seen once is reproduced exactly.

use std::path::PathBuf;

use gateway_sim::{Grid, GridConfig, Recording};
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

fn frames_of(log: &[(u64, usize, fpu_firmware::wire::CanFrame)]) -> Vec<Frame> {
    log.iter()
        .map(|(t, bus, f)| (*t, *bus, f.raw_id(), f.payload().to_vec()))
        .collect()
}

impl RunRecording {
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

/// The first difference between a recorded run and its replay.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Divergence {
    /// Index of the frame.
    pub frame: usize,
    /// Recorded, if any.
    pub recorded: Option<Frame>,
    /// Replayed, if any.
    pub replayed: Option<Frame>,
}

/// Re-runs a recording's simulator inputs on a fresh grid and compares every frame;
/// `Ok(frames)` if identical, else the first divergence.
pub fn replay(r: &RunRecording) -> Result<Result<usize, Divergence>, String> {
    if r.version != VERSION {
        return Err(format!(
            "`version`: {} is not supported (this replays version {VERSION})",
            r.version
        ));
    }
    let (layout, seed) = match &r.source {
        Source::Scenario { text, base } => {
            let s = crate::scenario::parse(text)?;
            (crate::scenario::layout_of(&s, base)?, s.grid.seed)
        }
        Source::Observe {
            layout,
            central,
            seed,
        } => {
            let l = match layout {
                Some(p) => focal_plane::layout::Layout::read(p).map_err(|e| e.to_string())?,
                None => focal_plane::grid::moons_like(),
            };
            let l = match central {
                Some(n) => l.patch(*n).map_err(|e| format!("`central`: {e}"))?,
                None => l,
            };
            (l, *seed)
        }
    };
    let config = GridConfig {
        seed,
        ..GridConfig::default()
    };
    let g = Grid::replay(layout, config, &r.recording).map_err(|e| e.to_string())?;
    let again = frames_of(g.frame_log.as_deref().unwrap_or(&[]));
    let n = again.len().max(r.frames.len());
    for k in 0..n {
        if again.get(k) != r.frames.get(k) {
            return Ok(Err(Divergence {
                frame: k,
                recorded: r.frames.get(k).cloned(),
                replayed: again.get(k).cloned(),
            }));
        }
    }
    Ok(Ok(n))
}
