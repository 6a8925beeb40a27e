//! Replaying a recording: its simulator inputs on a fresh grid, every frame compared with
//! the recorded ones. Apart from `record` so that recordings (which scenarios make) do not
//! depend on scenarios (which a replay of one reads).

use gateway_sim::{Grid, GridConfig};
use serde::Serialize;

use crate::record::{Frame, RunRecording, Source, VERSION, frames_of};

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

/// Checks a recording before anything runs, as strictly as `fps scenario` checks a
/// scenario: its version, its source (a scenario is parsed and checked against its grid),
/// and its inputs against the grid they are for ([`gateway_sim::Recording::check`]: time
/// order, the end within a day of virtual time, gateways and faults the grid has).
/// Returns the grid to replay it on.
pub fn prepare(r: &RunRecording) -> Result<(focal_plane::layout::Layout, GridConfig), String> {
    if r.version != VERSION {
        return Err(format!(
            "`version`: {} is not supported (this replays version {VERSION})",
            r.version
        ));
    }
    let (layout, seed, errors) = match &r.source {
        Source::Scenario { text, base } => {
            // Checked as `fps scenario` checks it: a recording is no less hostile.
            let s = crate::scenario::parse(text).map_err(|e| format!("`source`: {e}"))?;
            crate::scenario::check::check(&s, base).map_err(|e| format!("`source`: {e}"))?;
            (
                crate::scenario::layout_of(&s, base)?,
                s.grid.seed,
                gateway_sim::ErrorModel::none(),
            )
        }
        Source::Observe {
            layout,
            central,
            seed,
            errors,
        } => {
            let l = match layout {
                Some(p) => focal_plane::layout::Layout::read(p).map_err(|e| e.to_string())?,
                None => focal_plane::grid::moons_like(),
            };
            let l = match central {
                Some(n) => l.patch(*n).map_err(|e| format!("`central`: {e}"))?,
                None => l,
            };
            (l, *seed, errors.clone())
        }
    };
    let config = GridConfig {
        seed,
        errors,
        ..GridConfig::default()
    };
    let grid = gateway_sim::ScriptGrid::of(
        &layout,
        gateway_sim::grid::gateway_count(layout.units.len(), &config),
    );
    r.recording
        .check(&grid)
        .map_err(|e| format!("`recording`: {e}"))?;
    Ok((layout, config))
}

/// Re-runs a recording's simulator inputs on a fresh grid and compares every frame;
/// `Ok(frames)` if identical, else the first divergence.
pub fn replay(r: &RunRecording) -> Result<Result<usize, Divergence>, String> {
    let (layout, config) = prepare(r)?;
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
