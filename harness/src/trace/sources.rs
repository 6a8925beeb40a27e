//! Reading a trace file, whatever it is: a pcapng capture (ours, or any SocketCAN one), a
//! `candump -l` log, or the real driver's TX / RX / control logs — told apart by their
//! first bytes. Errors name the file and the line (the pcapng block).

use std::path::Path;

use gateway_sim::capture::{Direction, candump, parse_bus_name, pcapng};

use super::driver_log;
use super::entry::{Entry, GatewayOf};

/// The pcapng section header's block type, as the file's first bytes.
const PCAPNG_MAGIC: [u8; 4] = [0x0A, 0x0D, 0x0D, 0x0A];

/// The direction of a frame whose source does not say: replies and messages use
/// priorities 1 and 2, the driver 3..6 and broadcasts identifier 0.
pub fn direction_by_priority(id: u16) -> Direction {
    if id != 0 && matches!(id >> 7, 1 | 2) {
        Direction::FromFpu
    } else {
        Direction::FromGateway
    }
}

/// Gateway and bus of a capture interface; names other than `gwG-canB` keep the bus
/// unknown (0) and say so.
fn place(interface: &str) -> (GatewayOf, u8, Option<String>) {
    match parse_bus_name(interface) {
        Some(b) => (GatewayOf::Named(b / 5), (b % 5) as u8, None),
        None => (
            GatewayOf::Ambiguous(Vec::new()),
            0,
            Some(format!("interface {interface}")),
        ),
    }
}

/// What a file held.
pub struct Read {
    /// Its entries.
    pub entries: Vec<Entry>,
    /// The FPU count a driver control log states (`… for 1051 FPUs`), if any.
    pub fpus: Option<usize>,
}

/// Reads one file; `index` is its position in the list given.
pub fn read(path: &Path, index: usize) -> Result<Read, String> {
    let name = path.display();
    let bytes = std::fs::read(path).map_err(|e| format!("{name}: {e}"))?;
    if bytes.starts_with(&PCAPNG_MAGIC) {
        let packets = pcapng::read(&bytes).map_err(|e| format!("{name}: {e}"))?;
        let entries = packets
            .into_iter()
            .map(|p| {
                let (gateway, bus, note) = place(&p.interface);
                let from = match p.flags & 3 {
                    1 => Direction::FromFpu,
                    2 => Direction::FromGateway,
                    _ => direction_by_priority(p.frame.raw_id()),
                };
                let mut notes: Vec<String> = note.into_iter().collect();
                notes.extend(p.comments);
                Entry {
                    ns: p.ns,
                    file: index,
                    line: p.number,
                    gateway,
                    bus,
                    id: p.frame.raw_id(),
                    payload: p.frame.payload().to_vec(),
                    from,
                    notes,
                }
            })
            .collect();
        return Ok(Read {
            entries,
            fpus: None,
        });
    }
    let text = std::str::from_utf8(&bytes).map_err(|e| {
        format!(
            "{name}: neither a pcapng capture nor text (byte {} is not UTF-8)",
            e.valid_up_to()
        )
    })?;
    let first = text.lines().find(|l| !l.trim().is_empty()).unwrap_or("");
    if first.trim_start().starts_with('(') {
        let mut entries = Vec::new();
        for (i, l) in text.lines().enumerate() {
            if l.trim().is_empty() {
                continue;
            }
            let c = candump::parse_line(l).map_err(|e| format!("{name}:{}: {e}", i + 1))?;
            let (gateway, bus, note) = place(&c.interface);
            entries.push(Entry {
                ns: c.ns,
                file: index,
                line: i + 1,
                gateway,
                bus,
                id: c.frame.raw_id(),
                payload: c.frame.payload().to_vec(),
                from: direction_by_priority(c.frame.raw_id()),
                notes: note.into_iter().collect(),
            });
        }
        return Ok(Read {
            entries,
            fpus: None,
        });
    }
    let mut entries = driver_log::read(text).map_err(|(line, e)| format!("{name}:{line}: {e}"))?;
    for e in &mut entries {
        e.file = index;
    }
    Ok(Read {
        entries,
        fpus: stated_fpus(text),
    })
}

/// `starting driver version 'v2.2.6' for 1051 FPUs` → 1051.
fn stated_fpus(text: &str) -> Option<usize> {
    text.lines()
        .filter(|l| l.contains("starting driver version"))
        .find_map(|l| {
            let (_, after) = l.rsplit_once(" for ")?;
            after.strip_suffix(" FPUs")?.trim().parse().ok()
        })
}
