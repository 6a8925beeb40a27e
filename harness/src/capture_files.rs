//! Capture file names when one command writes several captures (one per scenario file).

use std::path::{Path, PathBuf};

use gateway_sim::capture::CaptureArgs;

/// `dir/cap.pcapng` → `dir/cap-STEM.pcapng`.
fn with_stem(p: &Path, stem: &str) -> PathBuf {
    let base = p
        .file_stem()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    let name = match p.extension() {
        Some(e) => format!("{base}-{stem}.{}", e.to_string_lossy()),
        None => format!("{base}-{stem}"),
    };
    p.with_file_name(name)
}

/// The capture files of one of several runs, named after it.
pub fn per_file(c: &CaptureArgs, stem: &str) -> CaptureArgs {
    CaptureArgs {
        capture: c.capture.as_deref().map(|p| with_stem(p, stem)),
        candump: c.candump.as_deref().map(|p| with_stem(p, stem)),
        capture_tcp: c.capture_tcp,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_get_the_run_before_the_extension() {
        for (given, want) in [
            ("cap.pcapng", "cap-pincer.pcapng"),
            ("out/trace.log", "out/trace-pincer.log"),
            ("plain", "plain-pincer"),
        ] {
            assert_eq!(with_stem(Path::new(given), "pincer"), PathBuf::from(want));
        }
    }
}
