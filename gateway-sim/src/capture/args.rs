//! The `--capture`, `--candump` and `--capture-tcp` options, and the sinks they open.

use std::path::PathBuf;

use focal_plane::canmap::BUSES_PER_GATEWAY;

use super::sink::{FrameSink, Tee};
use super::{candump, pcapng};

/// `--capture` and `--candump` of the commands that run a simulator.
#[derive(Debug, Clone, Default)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct CaptureArgs {
    /// Write every CAN frame on every bus to this pcapng file (for Wireshark, with
    /// tools/wireshark/moons_fpu.lua): one interface per gateway bus, gw0-can0 …
    #[cfg_attr(feature = "cli", arg(long, value_name = "FILE.pcapng"))]
    pub capture: Option<PathBuf>,
    /// Write the same frames in `candump -l` format (`(s.µs) gw0-can3 301#0107`).
    #[cfg_attr(feature = "cli", arg(long, value_name = "FILE.log"))]
    pub candump: Option<PathBuf>,
    /// Also put each gateway's TCP stream into the pcapng capture (interfaces gw0-tcp …,
    /// the unstuffed gateway messages: DELY, SYNC triggers and configuration included).
    #[cfg_attr(feature = "cli", arg(long, requires = "capture"))]
    pub capture_tcp: bool,
}

impl CaptureArgs {
    /// Whether any capture was asked for.
    pub fn wanted(&self) -> bool {
        self.capture.is_some() || self.candump.is_some()
    }

    /// Checks, before anything runs, that every file asked for can be written: not a
    /// folder, its folder exists and takes files. The error names the option and the
    /// file. (Nothing is left behind: an existing file is opened to append and left as
    /// it is, a new one is made and removed again.)
    pub fn check(&self) -> Result<(), String> {
        for (option, p) in [("--capture", &self.capture), ("--candump", &self.candump)] {
            if let Some(p) = p {
                writable(p).map_err(|e| format!("{option} {}: {e}", p.display()))?;
            }
        }
        Ok(())
    }

    /// Opens the files asked for, for a grid of `buses` global buses, timestamps
    /// `epoch_ns` + the simulation clock (0 for virtual time: the run starts at the Unix
    /// epoch; the wall clock at the start in real time). The error names the file.
    pub fn open(&self, buses: usize, epoch_ns: u64) -> Result<Option<Box<dyn FrameSink>>, String> {
        let mut sinks: Vec<Box<dyn FrameSink>> = Vec::new();
        let create = |option: &str, p: &PathBuf| {
            std::fs::File::create(p)
                .map(std::io::BufWriter::new)
                .map_err(|e| format!("{option} {}: {e}", p.display()))
        };
        if let Some(p) = &self.capture {
            let tcp = if self.capture_tcp {
                buses / BUSES_PER_GATEWAY
            } else {
                0
            };
            let w = pcapng::PcapngWriter::with_tcp(create("--capture", p)?, buses, tcp, epoch_ns)
                .map_err(|e| format!("--capture {}: {e}", p.display()))?;
            sinks.push(Box::new(w));
        }
        if let Some(p) = &self.candump {
            sinks.push(Box::new(candump::CandumpWriter::new(
                create("--candump", p)?,
                epoch_ns,
            )));
        }
        Ok(match sinks.len() {
            0 => None,
            1 => sinks.pop(),
            _ => Some(Box::new(Tee(sinks))),
        })
    }

    /// What to print when the capture is written.
    pub fn describe(&self) -> String {
        let mut parts = Vec::new();
        if let Some(p) = &self.capture {
            parts.push(format!("pcapng {}", p.display()));
        }
        if let Some(p) = &self.candump {
            parts.push(format!("candump {}", p.display()));
        }
        parts.join(", ")
    }
}

/// Why a file cannot be written at `p`, if it cannot.
fn writable(p: &std::path::Path) -> Result<(), String> {
    if p.is_dir() {
        return Err("is a folder, not a file".into());
    }
    let parent = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => std::path::Path::new("."),
    };
    if !parent.is_dir() {
        return Err(format!("the folder {} does not exist", parent.display()));
    }
    if p.exists() {
        return std::fs::OpenOptions::new()
            .append(true)
            .open(p)
            .map(drop)
            .map_err(|e| format!("cannot write: {e}"));
    }
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(p)
        .map_err(|e| format!("cannot write into {}: {e}", parent.display()))?;
    std::fs::remove_file(p).map_err(|e| format!("cannot remove the test file: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unwritable_capture_files_are_named_with_their_option() {
        let dir = std::env::temp_dir();
        let a = CaptureArgs {
            capture: Some(dir.clone()),
            ..CaptureArgs::default()
        };
        let e = a.check().unwrap_err();
        assert!(e.starts_with("--capture ") && e.contains("folder"), "{e}");
        let b = CaptureArgs {
            candump: Some(dir.join("no-such-folder-h34").join("x.log")),
            ..CaptureArgs::default()
        };
        let e = b.check().unwrap_err();
        assert!(
            e.starts_with("--candump ") && e.contains("does not exist"),
            "{e}"
        );
        let name = dir.join(format!("capture-check-{}.log", std::process::id()));
        let c = CaptureArgs {
            candump: Some(name.clone()),
            ..CaptureArgs::default()
        };
        c.check().unwrap();
        assert!(!name.exists(), "the check leaves nothing behind");
    }
}
