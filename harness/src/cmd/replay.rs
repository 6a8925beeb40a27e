//! `fps replay`: a recording re-run on a fresh simulator, frame by frame.

use std::path::PathBuf;

/// `fps replay`'s options.
#[derive(clap::Args)]
pub struct Args {
    /// A recording written by `fps scenario --record`.
    pub recording: PathBuf,
}

/// Runs `fps replay`.
pub fn run(args: Args) -> Result<(), String> {
    let Args { recording } = args;
    let text =
        std::fs::read_to_string(&recording).map_err(|e| format!("{}: {e}", recording.display()))?;
    let rec = fps_app::record::RunRecording::from_json(&text)
        .map_err(|e| format!("{}: {e}", recording.display()))?;
    match fps_app::replay::replay(&rec).map_err(|e| format!("{}: {e}", recording.display()))? {
        Ok(n) => {
            println!("{}: {n} frames replayed, identical", recording.display());
            Ok(())
        }
        Err(d) => Err(format!(
            "{}: first divergence at frame {}:\n  recorded: {}\n  replayed: {}",
            recording.display(),
            d.frame,
            fps_app::report::words::maybe_frame(d.recorded.as_ref()),
            fps_app::report::words::maybe_frame(d.replayed.as_ref())
        )),
    }
}
