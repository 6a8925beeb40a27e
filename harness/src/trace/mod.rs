//! `fps trace`: the real grid driver's TX/RX trace logs (formats in
//! `../shared/docs/driver-trace-logs.md`) and our own captures (pcapng, candump) as one
//! decoded timeline, filtered by FPU, command and time, and driver logs converted to
//! pcapng for Wireshark.
//!
//! * [`driver_log`] reads the driver's lines, [`sources`] tells the formats apart and
//!   reads our captures, [`gateways`] decides the gateway of TX lines (which name none),
//!   [`describe`] decodes a frame as text, [`to_pcapng`] writes a capture.
//!
//! Bad input never panics: a line of another format, a truncated capture or a frame that
//! does not decode is an error naming the file and the line (or the pcapng block).

pub mod describe;
pub mod driver_log;
pub mod gateways;
pub mod sources;
pub mod to_pcapng;

use focal_plane::canmap::CanAddress;
use gateway_sim::capture::Direction;

/// Where a frame's gateway came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum GatewayOf {
    /// Named by the source (RX lines, our captures).
    Named(usize),
    /// Derived for a TX line (by the FPU mapping, or from the reply that answered it).
    Derived {
        /// The gateway.
        gateway: usize,
        /// How.
        how: &'static str,
    },
    /// A TX line that could have gone to any of these.
    Ambiguous(Vec<usize>),
}

impl GatewayOf {
    /// The gateway, when known.
    pub fn gateway(&self) -> Option<usize> {
        match self {
            GatewayOf::Named(g) | GatewayOf::Derived { gateway: g, .. } => Some(*g),
            GatewayOf::Ambiguous(_) => None,
        }
    }
}

/// One message of a timeline: a CAN frame on a bus, or a message for the gateway itself
/// (bus ids ≥ 6: DELY, SYNC, COBn, MSKn; only in TX logs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Entry {
    /// Nanoseconds since the Unix epoch.
    pub ns: u64,
    /// Which of the files read (index into the list given).
    pub file: usize,
    /// 1-based line (driver logs, candump) or packet number (pcapng) in its file.
    pub line: usize,
    /// The gateway.
    pub gateway: GatewayOf,
    /// Bus id byte (0..5 a CAN bus, above: a pseudo-address).
    pub bus: u8,
    /// The 11-bit CAN identifier (or the pseudo-address's id field).
    pub id: u16,
    /// The payload.
    pub payload: Vec<u8>,
    /// From the gateway to the FPUs (TX), or from an FPU (RX).
    pub from: Direction,
    /// What the source said about the frame (pcapng comments).
    pub notes: Vec<String>,
}

impl Entry {
    /// The FPU CAN id (0: broadcast), for CAN frames.
    pub fn node(&self) -> Option<u8> {
        (self.bus < 6).then_some((self.id & 0x7F) as u8)
    }

    /// The driver's FPU id (spec §1), when the gateway is known.
    pub fn fpu(&self) -> Option<usize> {
        let node = self.node().filter(|&n| n > 0)?;
        CanAddress {
            gateway: self.gateway.gateway()? as u8,
            bus: self.bus,
            can_id: node,
        }
        .fpu()
    }

    /// The 5-bit command or message code, for CAN frames.
    pub fn code(&self) -> Option<u8> {
        (self.bus < 6)
            .then(|| self.payload.get(1).map(|c| c & 0x1F))
            .flatten()
    }
}

/// Which entries to print.
#[derive(Debug, Clone, Default)]
pub struct Filter {
    /// Only frames to or from this driver FPU id (broadcasts on its bus included).
    pub fpu: Option<usize>,
    /// Only this command or message (`CONFIG_MOTION`, `config-motion`, `ping_fpu` …).
    pub command: Option<u8>,
    /// From this time (seconds: Unix time if ≥ 10⁹, else since the first entry).
    pub from: Option<f64>,
    /// Up to this time (same).
    pub to: Option<f64>,
}

/// Seconds as given to `--from`/`--to`, as nanoseconds since the Unix epoch.
fn at_ns(s: f64, first_ns: u64) -> u64 {
    let ns = (s.max(0.0) * 1e9) as u64;
    if s >= 1e9 { ns } else { first_ns + ns }
}

impl Filter {
    /// Whether `e` passes.
    pub fn keeps(&self, e: &Entry, first_ns: u64) -> bool {
        if let Some(f) = self.fpu {
            let addr = CanAddress::of(f);
            let on_its_bus = addr.is_some_and(|a| {
                e.node() == Some(0)
                    && e.bus == a.bus
                    && e.gateway.gateway().is_none_or(|g| g == a.gateway as usize)
            });
            if e.fpu() != Some(f) && !on_its_bus {
                return false;
            }
        }
        if let Some(c) = self.command
            && e.code() != Some(c)
        {
            return false;
        }
        if let Some(s) = self.from
            && e.ns < at_ns(s, first_ns)
        {
            return false;
        }
        if let Some(s) = self.to
            && e.ns > at_ns(s, first_ns)
        {
            return false;
        }
        true
    }
}

/// The code of a command or message name, however it is spelt (`CONFIG_MOTION`,
/// `config-motion`, `ConfigMotion`); the error lists the names.
pub fn parse_command(s: &str) -> Result<u8, String> {
    let key = |n: &str| n.replace(['_', '-'], "").to_ascii_lowercase();
    (1..=30u8)
        .find(|&c| key(describe::code_name(c)) == key(s))
        .ok_or_else(|| {
            let all: Vec<&str> = (1..=30).map(describe::code_name).collect();
            format!(
                "`{s}` is not a command or message; one of {}",
                all.join(", ")
            )
        })
}

/// The timeline, one line per entry that passes `filter`.
pub fn timeline(entries: &[Entry], filter: &Filter) -> Vec<String> {
    let first = entries.iter().map(|e| e.ns).min().unwrap_or(0);
    entries
        .iter()
        .filter(|e| filter.keeps(e, first))
        .map(|e| describe::line(e, first))
        .collect()
}
