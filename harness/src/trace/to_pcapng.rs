//! A timeline as a pcapng capture for Wireshark: the CAN frames of driver logs (or of any
//! trace) on interfaces `gw0-can0` … `gw2-can4`, TX frames outbound and RX frames inbound,
//! each with a comment naming its file and line and how its gateway was found. Frames of
//! an ambiguous gateway go on `gw?-can0` … `gw?-can4`, those of an interface of another
//! name (`can3`) on an interface of that name; gateway messages (DELY, SYNC, COBn,
//! MSKn) carry no CAN frame and are left out.

use std::io::Write;

use focal_plane::canmap::{BUSES_PER_GATEWAY, MAX_GATEWAYS};
use fpu_firmware::wire::CanFrame;
use gateway_sim::capture::pcapng::{FLAG_INBOUND, FLAG_OUTBOUND, Packet, PcapngWriter};
use gateway_sim::capture::{Direction, FrameSink, bus_name};

use super::entry::{Entry, GatewayOf};

/// Writes the CAN frames of `entries` (`names`: the files they came from); returns how
/// many were written.
pub fn write<W: Write + Send>(
    out: W,
    entries: &[Entry],
    names: &[String],
) -> std::io::Result<usize> {
    let known = MAX_GATEWAYS * BUSES_PER_GATEWAY;
    let mut interfaces: Vec<String> = (0..known).map(bus_name).collect();
    interfaces.extend((0..BUSES_PER_GATEWAY).map(|b| format!("gw?-can{b}")));
    // Interfaces of other names (`can3`) keep their names, after those.
    let mut others: Vec<&str> = entries
        .iter()
        .filter_map(|e| e.interface.as_deref())
        .collect();
    others.sort_unstable();
    others.dedup();
    let first_other = interfaces.len();
    interfaces.extend(others.iter().map(|i| i.to_string()));
    let mut w = PcapngWriter::with_interfaces(out, &interfaces, 0)?;
    let mut written = 0;
    for e in entries
        .iter()
        .filter(|e| (e.bus as usize) < BUSES_PER_GATEWAY)
    {
        let Some(frame) = CanFrame::from_parts(e.id, &e.payload) else {
            continue;
        };
        let interface = match (&e.interface, e.gateway.gateway()) {
            (Some(i), _) => first_other + others.binary_search(&i.as_str()).unwrap_or(0),
            (None, Some(g)) => g * BUSES_PER_GATEWAY + e.bus as usize,
            (None, None) => known + e.bus as usize,
        };
        let mut comment = format!(
            "{} line {}",
            names.get(e.file).map_or("?", String::as_str),
            e.line
        );
        match &e.gateway {
            GatewayOf::Derived { how, .. } => comment.push_str(&format!("; gateway {how}")),
            GatewayOf::Ambiguous(c) if !c.is_empty() => {
                let c: Vec<String> = c.iter().map(|g| g.to_string()).collect();
                comment.push_str(&format!("; gateway ambiguous: {}", c.join(" or ")));
            }
            _ => {}
        }
        for n in &e.notes {
            comment.push_str("; ");
            comment.push_str(n);
        }
        w.packet(&Packet {
            interface: interface as u32,
            ns: e.ns,
            frame: &frame,
            flags: match e.from {
                Direction::FromFpu => FLAG_INBOUND,
                Direction::FromGateway => FLAG_OUTBOUND,
            },
            comment: Some(comment),
        })?;
        written += 1;
    }
    FrameSink::finish(&mut w)?;
    Ok(written)
}
