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

/// Gateway and bus of a capture interface `gwG-canB`; another name (`can3`, `vcan7`)
/// leaves them unknown, kept as the interface. A name of our form naming a gateway or bus
/// no grid has (`gw99-can77`) is an error.
fn place(interface: &str) -> Result<(GatewayOf, u8, Option<String>), String> {
    match parse_bus_name(interface) {
        Some(b) => Ok((GatewayOf::Named(b / 5), (b % 5) as u8, None)),
        None if interface
            .strip_prefix("gw")
            .and_then(|r| r.split_once("-can"))
            .is_some_and(|(g, b)| {
                !g.is_empty()
                    && !b.is_empty()
                    && g.bytes().chain(b.bytes()).all(|c| c.is_ascii_digit())
            }) =>
        {
            Err(format!(
                "interface {interface}: no such gateway bus (gateways 0..{}, buses 0..{})",
                focal_plane::canmap::MAX_GATEWAYS,
                focal_plane::canmap::BUSES_PER_GATEWAY
            ))
        }
        None => Ok((
            GatewayOf::Ambiguous(Vec::new()),
            0,
            Some(interface.to_string()),
        )),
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
                let (gateway, bus, interface) =
                    place(&p.interface).map_err(|e| format!("{name}: packet {}: {e}", p.number))?;
                let from = match p.flags & 3 {
                    1 => Direction::FromFpu,
                    2 => Direction::FromGateway,
                    _ => direction_by_priority(p.frame.raw_id()),
                };
                Ok(Entry {
                    ns: p.ns,
                    file: index,
                    line: p.number,
                    gateway,
                    bus,
                    id: p.frame.raw_id(),
                    payload: p.frame.payload().to_vec(),
                    from,
                    notes: p.comments,
                    interface,
                })
            })
            .collect::<Result<Vec<_>, String>>()?;
        if entries.is_empty() {
            return Err(format!("{name}: a pcapng capture with no CAN frames"));
        }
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
    // (A byte-order mark is not part of the first line.)
    let text = focal_plane::text::strip_bom(text);
    if text.trim().is_empty() {
        return Err(format!(
            "{name}: empty ({} bytes): no frames to read",
            bytes.len()
        ));
    }
    let first = text.lines().find(|l| !l.trim().is_empty()).unwrap_or("");
    if first.trim_start().starts_with('(') {
        let mut entries = Vec::new();
        for (i, l) in text.lines().enumerate() {
            if l.trim().is_empty() {
                continue;
            }
            let c = candump::parse_line(l).map_err(|e| format!("{name}:{}: {e}", i + 1))?;
            let (gateway, bus, interface) =
                place(&c.interface).map_err(|e| format!("{name}:{}: {e}", i + 1))?;
            entries.push(Entry {
                ns: c.ns,
                file: index,
                line: i + 1,
                gateway,
                bus,
                id: c.frame.raw_id(),
                payload: c.frame.payload().to_vec(),
                from: direction_by_priority(c.frame.raw_id()),
                notes: Vec::new(),
                interface,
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
