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
/// or the named layout file if it is found from here, cut to its central N FPUs when the
/// name ends `(central N)` (a file planned with `--fpus N`); with the words saying which
/// was taken. A name that is none of these is refused, naming it.
pub fn named_layout(file: &PathFile) -> Result<(Layout, String), String> {
    let named = &file.layout;
    let (base, central) = split_central(named);
    let layout = if base == focal_plane::grid::SOURCE {
        focal_plane::grid::moons_like()
    } else if base.starts_with("generated:") {
        return Err(format!(
            "`layout`: {named:?} is no generated grid this program knows; give the layout with --layout"
        ));
    } else if PathBuf::from(base).is_file() {
        Layout::read(std::path::Path::new(base)).map_err(|e| format!("{base}: {e}"))?
    } else {
        return Err(format!(
            "`layout`: the path file was planned for {named:?}, which is not a file from here; give the layout it was planned for with --layout"
        ));
    };
    let layout = match central {
        Some(n) => layout
            .patch(n)
            .map_err(|e| format!("`layout`: {named:?}: {e}"))?,
        None => layout,
    };
    let which = if base == focal_plane::grid::SOURCE {
        "the generated grid, named by the path file"
    } else {
        "named by the path file"
    };
    Ok((layout, format!("layout {named} ({which})")))
}

/// `"X (central 37)"` → `("X", Some(37))`; any other name whole.
fn split_central(named: &str) -> (&str, Option<usize>) {
    named
        .strip_suffix(')')
        .and_then(|r| r.rsplit_once(" (central "))
        .and_then(|(base, n)| Some((base, Some(n.parse().ok()?))))
        .unwrap_or((named, None))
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_central_patch_is_read_from_the_name() {
        assert_eq!(
            split_central("generated:moons-like (central 37)"),
            ("generated:moons-like", Some(37))
        );
        assert_eq!(split_central("a b.cfg"), ("a b.cfg", None));
        assert_eq!(split_central("x (central y)"), ("x (central y)", None));
        let file = |layout: &str| PathFile {
            format: String::new(),
            version: 1,
            layout: layout.into(),
            segment_ms: SEGMENT_MS,
            fpus: Vec::new(),
        };
        let (l, said) = named_layout(&file("generated:moons-like (central 37)")).unwrap();
        assert_eq!(l.units.len(), 37);
        assert!(l.is_named("generated:moons-like (central 37)"), "{said}");
        let e = named_layout(&file("generated:moons-like (central 99999)")).unwrap_err();
        assert!(e.contains("99999"), "{e}");
        let e = named_layout(&file("generated:other")).unwrap_err();
        assert!(e.contains("no generated grid"), "{e}");
    }
}
