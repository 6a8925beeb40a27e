//! The `--capture`, `--candump` and `--capture-tcp` options, and the sinks they open.

use std::path::PathBuf;

use focal_plane::canmap::BUSES_PER_GATEWAY;

use super::sink::{FrameSink, Tee};
use super::{candump, pcapng};

/// `--capture` and `--candump` of the commands that run a simulator.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct CaptureArgs {
    /// Write every CAN frame on every bus to this pcapng file (for Wireshark, with
    /// tools/wireshark/moons_fpu.lua): one interface per gateway bus, gw0-can0 …
    #[arg(long, value_name = "FILE.pcapng")]
    pub capture: Option<PathBuf>,
    /// Write the same frames in `candump -l` format (`(s.µs) gw0-can3 301#0107`).
    #[arg(long, value_name = "FILE.log")]
    pub candump: Option<PathBuf>,
    /// Also put each gateway's TCP stream into the pcapng capture (interfaces gw0-tcp …,
    /// the unstuffed gateway messages: DELY, SYNC triggers and configuration included).
    #[arg(long, requires = "capture")]
    pub capture_tcp: bool,
}

impl CaptureArgs {
    /// Whether any capture was asked for.
    pub fn wanted(&self) -> bool {
        self.capture.is_some() || self.candump.is_some()
    }

    /// Opens the files asked for, for a grid of `buses` global buses, timestamps
    /// `epoch_ns` + the simulation clock (0 for virtual time: the run starts at the Unix
    /// epoch; the wall clock at the start in real time). The error names the file.
    pub fn open(&self, buses: usize, epoch_ns: u64) -> Result<Option<Box<dyn FrameSink>>, String> {
        let mut sinks: Vec<Box<dyn FrameSink>> = Vec::new();
        let create = |p: &PathBuf| {
            std::fs::File::create(p)
                .map(std::io::BufWriter::new)
                .map_err(|e| format!("{}: {e}", p.display()))
        };
        if let Some(p) = &self.capture {
            let tcp = if self.capture_tcp {
                buses / BUSES_PER_GATEWAY
            } else {
                0
            };
            let w = pcapng::PcapngWriter::with_tcp(create(p)?, buses, tcp, epoch_ns)
                .map_err(|e| format!("{}: {e}", p.display()))?;
            sinks.push(Box::new(w));
        }
        if let Some(p) = &self.candump {
            sinks.push(Box::new(candump::CandumpWriter::new(create(p)?, epoch_ns)));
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
