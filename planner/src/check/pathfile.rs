//! Path files: a versioned JSON record of a planned move.
//!
//! ```json
//! {
//!   "format": "moons-fps-paths",
//!   "version": 1,
//!   "layout": "generated:moons-like",
//!   "segment_ms": 125.0,
//!   "fpus": [
//!     { "fpu": 14, "start_steps": [0, 0], "target": { "x_mm": 43.1, "y_mm": -8.7 },
//!       "outcome": "reached", "segments": [[62, 62], [112, 112]] },
//!     { "fpu": 15, "start_steps": [0, 0], "target": { "x_mm": 61.0, "y_mm": -2.2 },
//!       "outcome": "stopped", "why": "conflict with FPU 14", "segments": [[0, 0], [0, 0]] }
//!   ]
//! }
//! ```
//!
//! `fpu` is the layout's unit id; `start_steps` the alpha/beta step counts at the start
//! (alpha 0 = −180°, beta 0 = 0°); `target` the fibre target or `null`; `outcome` one of
//! `reached`, `stopped`, `not_assigned`, `unreachable`, `fixed`; `why` (optional, absent
//! on target) says in words why not: "conflict with FPU 213" (its target was dropped in
//! the conflict check; the target is kept in the file), "beyond reach", "no target",
//! "stopped short: …", "fixed: …"; `segments` the signed
//! alpha/beta step counts of every segment (all FPUs have the same number).
//!
//! The reader refuses, naming what and where, anything no move can be: numbers that are
//! not integers of their type (`NaN`, `1e99`, a step count past ±2³¹, an id past 2³²), a
//! segment duration that is not a positive number of milliseconds, waveforms of unequal
//! length or longer than the firmware holds, and step counts a segment word cannot carry.
//! Whether the poses stay inside the travel ranges is the verifier's to say
//! ([`crate::check::verify`]), as are the motor rules.

use serde::{Deserialize, Serialize};

/// The format's name.
pub const FORMAT: &str = "moons-fps-paths";
/// The format's version.
pub const VERSION: u32 = 1;
/// Most segments the firmware holds.
pub const MAX_FILE_SEGMENTS: usize = 256;
/// Largest step count (either sign) a segment word carries: its 14-bit magnitude field
/// (the firmware's `MAX_SEGMENT_MAGNITUDE`). The driver's rule set refuses far less
/// (more than MAX + 1, spec §6.4); that is the verifier's to report.
pub const MAX_SEGMENT_STEPS: u32 = 0x3FFF;

pub use crate::check::outcomes::Outcome;

/// A fibre target.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TargetPoint {
    /// x (mm).
    pub x_mm: f64,
    /// y (mm).
    pub y_mm: f64,
}

/// One FPU's path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FpuPath {
    /// Layout unit id.
    pub fpu: u32,
    /// Step counts at the start.
    pub start_steps: [i32; 2],
    /// The target, if any.
    pub target: Option<TargetPoint>,
    /// What the plan achieves.
    pub outcome: Outcome,
    /// Why it does not end on its target, in words ("conflict with FPU 213", "beyond
    /// reach"); absent when it does. Optional, so files written before it still read.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub why: Option<String>,
    /// Signed alpha/beta steps per segment.
    pub segments: Vec<[i32; 2]>,
}

/// A path file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathFile {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`].
    pub version: u32,
    /// The layout's source.
    pub layout: String,
    /// Segment duration (ms).
    pub segment_ms: f64,
    /// Every FPU, in layout order.
    pub fpus: Vec<FpuPath>,
}

/// A path file that cannot be used.
#[derive(Debug, Clone, PartialEq)]
pub struct PathFileError(pub String);

impl std::fmt::Display for PathFileError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for PathFileError {}

impl PathFile {
    /// The start step counts and the move, in `layout` order: every unit of the layout
    /// must appear exactly once.
    pub fn to_move(
        &self,
        layout: &focal_plane::layout::Layout,
    ) -> Result<(Vec<[i32; 2]>, crate::model::waveform::Move), PathFileError> {
        let n = layout.units.len();
        let len = self.fpus.first().map_or(0, |f| f.segments.len());
        let mut start = vec![None; n];
        let mut waveforms = vec![Vec::new(); n];
        for f in &self.fpus {
            let i = layout.index_of(f.fpu).ok_or_else(|| {
                PathFileError(format!("FPU {} is not in layout {}", f.fpu, layout.source))
            })?;
            if start[i].is_some() {
                return Err(PathFileError(format!("FPU {} appears twice", f.fpu)));
            }
            if f.segments.len() != len {
                return Err(PathFileError(format!(
                    "FPU {} has {} segments, the others {len}: a move's waveforms must be equally long",
                    f.fpu,
                    f.segments.len()
                )));
            }
            start[i] = Some(f.start_steps);
            waveforms[i] = f.segments.clone();
        }
        let start = start
            .into_iter()
            .enumerate()
            .map(|(i, s)| {
                s.ok_or_else(|| {
                    PathFileError(format!(
                        "FPU {} of layout {} has no path",
                        layout.units[i].id, layout.source
                    ))
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok((start, crate::model::waveform::Move { waveforms }))
    }

    /// What the file claims for every unit of `layout`, in layout order (units it does not
    /// list claim nothing: not assigned, no target).
    pub fn claims(
        &self,
        layout: &focal_plane::layout::Layout,
    ) -> Vec<crate::check::outcomes::Claim> {
        let mut claims = vec![
            crate::check::outcomes::Claim {
                outcome: Outcome::NotAssigned,
                target: None,
            };
            layout.units.len()
        ];
        for f in &self.fpus {
            if let Some(i) = layout.index_of(f.fpu) {
                claims[i] = crate::check::outcomes::Claim {
                    outcome: f.outcome,
                    target: f
                        .target
                        .map(|t| focal_plane::geometry::Point::new(t.x_mm, t.y_mm)),
                };
            }
        }
        claims
    }

    /// The JSON text.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("path files always serialise")
    }

    /// Parses and checks a path file.
    pub fn from_json(text: &str) -> Result<PathFile, PathFileError> {
        let p: PathFile = serde_json::from_str(text)
            .map_err(|e| PathFileError(format!("line {}, column {}: {e}", e.line(), e.column())))?;
        if p.format != FORMAT {
            return Err(PathFileError(format!(
                "format is {:?}, expected {FORMAT:?}",
                p.format
            )));
        }
        if p.version != VERSION {
            return Err(PathFileError(format!(
                "version {} is not supported (this reads {VERSION})",
                p.version
            )));
        }
        if !(p.segment_ms.is_finite() && p.segment_ms > 0.0) {
            return Err(PathFileError(format!(
                "`segment_ms`: {} is not a duration (positive milliseconds)",
                p.segment_ms
            )));
        }
        let Some(first) = p.fpus.first() else {
            return Ok(p);
        };
        let n = first.segments.len();
        if n > MAX_FILE_SEGMENTS {
            return Err(PathFileError(format!(
                "FPU {} has {n} segments: the firmware holds at most {MAX_FILE_SEGMENTS}",
                first.fpu
            )));
        }
        for f in &p.fpus {
            if f.segments.len() != n {
                return Err(PathFileError(format!(
                    "FPU {} has {} segments, FPU {} {n}: a move's waveforms must be equally long",
                    f.fpu,
                    f.segments.len(),
                    first.fpu
                )));
            }
            for (k, s) in f.segments.iter().enumerate() {
                for (arm, &v) in s.iter().enumerate() {
                    if v.unsigned_abs() > MAX_SEGMENT_STEPS {
                        return Err(PathFileError(format!(
                            "FPU {} segment {k}: {} {v} steps, more than a segment carries (at most {MAX_SEGMENT_STEPS} either way)",
                            f.fpu,
                            crate::check::verify::ARM_NAMES[arm]
                        )));
                    }
                }
            }
        }
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::Outcome;

    /// The word of every outcome is the one the JSON format writes for it.
    #[test]
    fn outcome_words_are_the_files() {
        for o in Outcome::ALL {
            let json = serde_json::to_string(&o).unwrap();
            assert_eq!(json, format!("\"{}\"", o.word()));
            assert_eq!(serde_json::from_str::<Outcome>(&json).unwrap(), o);
        }
    }
}
