//! The night file (`fps night NIGHT.toml`): the night's settings and its observation
//! blocks, in order. Paths are relative to the file's folder.
//!
//! ```toml
//! seed = 1                 # simulator and planner seed
//! errors = "moons"         # the in-process simulator's error model: moons or none
//! corrections = 1          # correction rounds before each exposure
//! exposures_averaged = 3   # camera exposures averaged per measurement
//! tables = "measure"       # gearbox calibration tables: measure (at the night's start),
//!                          # stored (the database's; the default) or ignore
//! # layout = "x.cfg"       # a PAF layout (default: the generated MOONS-like grid)
//! # fpus = 37              # only the N FPUs nearest its centre
//!
//! [[block]]
//! name = "NGC 253 a"
//! density = 2.0            # a generated field (targets per arcmin²) of seed `field`...
//! field = 7
//! # targets = "a.json"     # ...or a target file
//! # paths = "a-paths.json" # ...or a path file planned earlier
//! plan = "ahead"           # plan it during the night's preparation (default: "live")
//! exposures = 3            # science exposures: before each, measure and adjust
//! drift_k = 0.5            # the plate warms by this over the block (K)
//! scale_ppm = 20           # the targets' plate scale grows by this per exposure (refraction)
//! faults = "on 2+1500 power-off fpu 12"   # fault script, times from the block's start
//! ```
//!
//! A block with the same targets as the one before (same file, or same density and field)
//! stays on them: no reverse, no new blind move, only the adjustment before each exposure.

use std::path::{Path, PathBuf};

use gateway_sim::{Fault, Trigger};
use serde::Deserialize;

/// Most blocks in a night (a night has a few dozen; each is about a minute of instrument
/// time).
pub const MAX_BLOCKS: usize = 200;
/// Most science exposures in a block.
pub const MAX_EXPOSURES: u32 = 100;

/// A night as read.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NightFile {
    /// Simulator and planner seed.
    #[serde(default = "one")]
    pub seed: u64,
    /// PAF layout (default: the generated MOONS-like grid).
    #[serde(default)]
    pub layout: Option<PathBuf>,
    /// Only the N FPUs nearest the layout's centre (as `fps sim --fpus`).
    #[serde(default)]
    pub fpus: Option<usize>,
    /// The simulator's error model: `moons` (default) or `none`.
    #[serde(default = "moons")]
    pub errors: String,
    /// Correction rounds before each exposure (0 to 10).
    #[serde(default = "one_u32")]
    pub corrections: u32,
    /// Camera exposures averaged per measurement (1 to 20).
    #[serde(default = "three")]
    pub exposures_averaged: u32,
    /// Gearbox calibration tables: `measure`, `stored` (default) or `ignore`.
    #[serde(default = "stored")]
    pub tables: String,
    /// The blocks, in order.
    #[serde(default)]
    pub block: Vec<BlockFile>,
}

/// One block as read.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlockFile {
    /// Its name in the summary (default: its number).
    #[serde(default)]
    pub name: Option<String>,
    /// A target file.
    #[serde(default)]
    pub targets: Option<PathBuf>,
    /// A generated field of this density (targets per arcmin²).
    #[serde(default)]
    pub density: Option<f64>,
    /// The generated field's seed.
    #[serde(default)]
    pub field: Option<u64>,
    /// A path file planned earlier.
    #[serde(default)]
    pub paths: Option<PathBuf>,
    /// `live` (planned when the block comes) or `ahead` (during the night's preparation).
    #[serde(default)]
    pub plan: Option<String>,
    /// Science exposures (1 to [`MAX_EXPOSURES`]).
    #[serde(default = "one_u32")]
    pub exposures: u32,
    /// The plate's temperature change over the block (K).
    #[serde(default)]
    pub drift_k: f64,
    /// The targets' plate-scale change per exposure (ppm).
    #[serde(default)]
    pub scale_ppm: f64,
    /// A fault script for the in-process simulator, times from the block's start.
    #[serde(default)]
    pub faults: Option<String>,
}

/// Where a block's FPUs go.
#[derive(Debug, Clone, PartialEq)]
pub enum Goal {
    /// A target file.
    File(PathBuf),
    /// A generated field: density, seed.
    Generated(f64, u64),
    /// A path file planned earlier.
    Paths(PathBuf),
}

/// A block, checked.
#[derive(Debug, Clone)]
pub struct Block {
    /// Its name.
    pub name: String,
    /// Where its FPUs go.
    pub goal: Goal,
    /// Planned during the night's preparation (targets only).
    pub ahead: bool,
    /// Science exposures.
    pub exposures: u32,
    /// Plate temperature change over the block (K).
    pub drift_k: f64,
    /// Plate-scale change of the targets per exposure (ppm).
    pub scale_ppm: f64,
    /// Faults, times from the block's start.
    pub faults: Vec<(Trigger, Fault)>,
}

/// A night, checked.
#[derive(Debug, Clone)]
pub struct Night {
    /// Simulator and planner seed.
    pub seed: u64,
    /// PAF layout.
    pub layout: Option<PathBuf>,
    /// Only the N FPUs nearest the centre.
    pub fpus: Option<usize>,
    /// The error model's name.
    pub errors: String,
    /// Correction rounds.
    pub corrections: usize,
    /// Exposures averaged.
    pub exposures_averaged: usize,
    /// Which calibration tables.
    pub tables: crate::observe::Tables,
    /// The blocks.
    pub blocks: Vec<Block>,
}

fn one() -> u64 {
    1
}
fn one_u32() -> u32 {
    1
}
fn three() -> u32 {
    3
}
fn moons() -> String {
    "moons".into()
}
fn stored() -> String {
    "stored".into()
}

/// Reads and checks the night file at `path`: every error names the block and the key.
pub fn read(path: &Path) -> Result<Night, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let base = path.parent().unwrap_or(Path::new("."));
    parse(&text, base).map_err(|e| format!("{}: {e}", path.display()))
}

/// Parses a night file's text; relative paths are taken from `base`.
pub fn parse(text: &str, base: &Path) -> Result<Night, String> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let f: NightFile = toml::from_str(text).map_err(|e| e.to_string())?;
    if !matches!(f.errors.as_str(), "moons" | "none") {
        return Err(format!("`errors`: `{}` is not moons or none", f.errors));
    }
    if f.corrections > 10 {
        return Err(format!(
            "`corrections`: {} is outside 0..=10",
            f.corrections
        ));
    }
    if !(1..=20).contains(&f.exposures_averaged) {
        return Err(format!(
            "`exposures_averaged`: {} is outside 1..=20",
            f.exposures_averaged
        ));
    }
    let tables = crate::observe::Tables::parse(&f.tables).map_err(|e| format!("`tables`: {e}"))?;
    if f.block.is_empty() {
        return Err("no `[[block]]`: a night needs at least one block".into());
    }
    if f.block.len() > MAX_BLOCKS {
        return Err(format!("{} blocks: at most {MAX_BLOCKS}", f.block.len()));
    }
    let blocks = f
        .block
        .iter()
        .enumerate()
        .map(|(k, b)| block(k, b, base).map_err(|e| format!("block {}: {e}", k + 1)))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Night {
        seed: f.seed,
        layout: f.layout.map(|p| base.join(p)),
        fpus: f.fpus,
        errors: f.errors,
        corrections: f.corrections as usize,
        exposures_averaged: f.exposures_averaged as usize,
        tables,
        blocks,
    })
}

fn block(k: usize, b: &BlockFile, base: &Path) -> Result<Block, String> {
    let goal = match (&b.targets, b.density, &b.paths) {
        (Some(t), None, None) => Goal::File(base.join(t)),
        (None, Some(d), None) => {
            crate::bounds::density(d).map_err(|e| format!("`density`: {e}"))?;
            Goal::Generated(d, b.field.unwrap_or(k as u64 + 1))
        }
        (None, None, Some(p)) => Goal::Paths(base.join(p)),
        (None, None, None) => {
            return Err("give one of `targets`, `density` or `paths`".into());
        }
        _ => return Err("give only one of `targets`, `density` and `paths`".into()),
    };
    if b.field.is_some() && b.density.is_none() {
        return Err("`field` is the seed of a generated field: give `density` too".into());
    }
    let ahead = match b.plan.as_deref() {
        None | Some("live") => false,
        Some("ahead") if !matches!(goal, Goal::Paths(_)) => true,
        Some("ahead") => return Err("`plan = \"ahead\"`: a path file is planned already".into()),
        Some(other) => return Err(format!("`plan`: `{other}` is not live or ahead")),
    };
    if !(1..=MAX_EXPOSURES).contains(&b.exposures) {
        return Err(format!(
            "`exposures`: {} is outside 1..={MAX_EXPOSURES}",
            b.exposures
        ));
    }
    let finite = |key: &str, v: f64, hi: f64| {
        crate::bounds::number_in(v, -hi, hi, false).map_err(|e| format!("`{key}`: {e}"))
    };
    finite("drift_k", b.drift_k, 50.0)?;
    finite("scale_ppm", b.scale_ppm, 1000.0)?;
    let faults = match &b.faults {
        Some(script) => {
            gateway_sim::faults::parse_script(script).map_err(|e| format!("`faults`: {e}"))?
        }
        None => Vec::new(),
    };
    Ok(Block {
        name: b.name.clone().unwrap_or_else(|| format!("block {}", k + 1)),
        goal,
        ahead,
        exposures: b.exposures,
        drift_k: b.drift_k,
        scale_ppm: b.scale_ppm,
        faults,
    })
}
