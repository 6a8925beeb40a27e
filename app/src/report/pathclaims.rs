//! What a path file claims about itself, checked before `fps verify` judges its paths: a
//! file planned for another layout, or with another segment duration, describes a
//! different move even if every step of it happens to verify on this one.

use focal_plane::layout::Layout;
use planner::check::pathfile::PathFile;
use std::path::PathBuf;

/// The segment duration every waveform runs at (ms): the firmware's default ticks per
/// segment (spec §5; `fps fpu … ticks` changes it on one FPU only, for tests).
pub const SEGMENT_MS: f64 = 125.0;

/// The layout a path file names, for `fps verify` without `--layout`: the generated grid
/// (`None`), or the named layout file if it is found from here; with the words saying
/// which was taken. A name that is neither is refused, naming it.
pub fn named_layout(file: &PathFile) -> Result<(Option<PathBuf>, String), String> {
    let named = &file.layout;
    if named == focal_plane::grid::SOURCE {
        return Ok((
            None,
            format!("layout {named} (the generated grid, named by the path file)"),
        ));
    }
    if named.starts_with("generated:") {
        return Err(format!(
            "`layout`: {named:?} is no generated grid this program knows; give the layout with --layout"
        ));
    }
    let p = PathBuf::from(named);
    if p.is_file() {
        return Ok((Some(p), format!("layout {named} (named by the path file)")));
    }
    Err(format!(
        "`layout`: the path file was planned for {named:?}, which is not a file from here; give the layout it was planned for with --layout"
    ))
}

/// Checks the file's `layout` and `segment_ms` against the layout it is verified on.
pub fn check(file: &PathFile, layout: &Layout) -> Result<(), String> {
    if !layout.is_named(&file.layout) {
        return Err(format!(
            "`layout`: planned for {:?}, but verified against {:?}; give the layout it was planned for with --layout",
            file.layout, layout.source
        ));
    }
    if file.segment_ms != SEGMENT_MS {
        return Err(format!(
            "`segment_ms`: {} ms, but the FPUs run {SEGMENT_MS} ms segments",
            file.segment_ms
        ));
    }
    Ok(())
}
