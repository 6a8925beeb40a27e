//! pcapng files of CAN frames, for Wireshark and tshark.
//!
//! Written here rather than with a crate: the part of the format a CAN capture needs is
//! small (a section header, one interface description per bus, one enhanced packet per
//! frame, with flags and comments) and the same module reads it back for `fps trace`
//! with errors that name the block. Layout (pcapng, IETF draft-ietf-opsawg-pcapng):
//!
//! * little-endian section; `shb_userappl` names the writer;
//! * one interface per global bus, `if_name` `gw0-can0` … , link type 227
//!   (`LINKTYPE_CAN_SOCKETCAN`: the 16-byte SocketCAN frame — 4-byte CAN id big-endian,
//!   1-byte length, 3 bytes padding/reserved, 8 data bytes), `if_tsresol` 9 (ns);
//! * per frame an enhanced packet block: `epb_flags` direction inbound (from an FPU, as
//!   the gateway sees it) or outbound (from the gateway); a frame a fault lost also has
//!   link-layer error bit 24 ("CRC error") and an `opt_comment` saying so; a corrupted one
//!   keeps its flags and says in a comment which bit flipped and what was sent;
//! * optionally one interface per gateway, `gw0-tcp` …, link type 147 (`LINKTYPE_USER0`),
//!   one packet per unstuffed gateway message of its TCP stream (bus id, CAN id low and
//!   high byte, payload), inbound from the client, outbound to it — the dissector decodes
//!   them, DELY, SYNC triggers and SYNC configuration included.

use std::io::Write;

use fpu_firmware::wire::CanFrame;

use super::sink::{Captured, Direction, Fate, FrameSink, bus_name};

/// LINKTYPE_CAN_SOCKETCAN.
pub const LINKTYPE_CAN_SOCKETCAN: u16 = 227;
/// LINKTYPE_USER0: the gateways' TCP messages.
pub const LINKTYPE_GATEWAY: u16 = 147;
const SHB: u32 = 0x0A0D_0D0A;
const IDB: u32 = 1;
const EPB: u32 = 6;
const BOM: u32 = 0x1A2B_3C4D;
/// `epb_flags` direction: inbound.
pub const FLAG_INBOUND: u32 = 1;
/// `epb_flags` direction: outbound.
pub const FLAG_OUTBOUND: u32 = 2;
/// `epb_flags` link-layer error: CRC error (used for a frame a fault lost).
pub const FLAG_CRC_ERROR: u32 = 1 << 24;

/// One option: code, value, padded to 4 bytes.
fn option(out: &mut Vec<u8>, code: u16, value: &[u8]) {
    out.extend(code.to_le_bytes());
    out.extend((value.len() as u16).to_le_bytes());
    out.extend(value);
    out.resize(out.len().next_multiple_of(4), 0);
}

/// A whole block: type, length, body (already padded), length.
fn block(kind: u32, body: &[u8]) -> Vec<u8> {
    let len = (12 + body.len()) as u32;
    let mut b = Vec::with_capacity(len as usize);
    b.extend(kind.to_le_bytes());
    b.extend(len.to_le_bytes());
    b.extend(body);
    b.extend(len.to_le_bytes());
    b
}

/// The 16-byte SocketCAN form of a frame.
pub fn socketcan_bytes(frame: &CanFrame) -> [u8; 16] {
    let mut b = [0u8; 16];
    b[..4].copy_from_slice(&u32::from(frame.raw_id()).to_be_bytes());
    b[4] = frame.payload().len() as u8;
    b[8..8 + frame.payload().len()].copy_from_slice(frame.payload());
    b
}

/// One packet to write.
pub struct Packet<'a> {
    /// Interface (global bus).
    pub interface: u32,
    /// Nanoseconds since the Unix epoch.
    pub ns: u64,
    /// The frame.
    pub frame: &'a CanFrame,
    /// `epb_flags`.
    pub flags: u32,
    /// `opt_comment`, if any.
    pub comment: Option<String>,
}

/// Writes a pcapng capture of CAN frames.
pub struct PcapngWriter<W: Write + Send> {
    out: W,
    epoch_ns: u64,
    error: Option<std::io::Error>,
    /// Interface of gateway 0's TCP stream, when they are captured.
    tcp_base: Option<u32>,
}

impl<W: Write + Send> PcapngWriter<W> {
    /// Writes the section header and one interface per name.
    pub fn with_interfaces(out: W, names: &[String], epoch_ns: u64) -> std::io::Result<Self> {
        Self::with_linktypes(out, names, &[], epoch_ns)
    }

    /// The section header, CAN interfaces `names`, then gateway-message interfaces
    /// `gateway_names`.
    fn with_linktypes(
        mut out: W,
        names: &[String],
        gateway_names: &[String],
        epoch_ns: u64,
    ) -> std::io::Result<Self> {
        let mut body = Vec::new();
        body.extend(BOM.to_le_bytes());
        body.extend(1u16.to_le_bytes());
        body.extend(0u16.to_le_bytes());
        body.extend((-1i64).to_le_bytes());
        option(&mut body, 4, b"fps (MOONS fibre positioner simulator)");
        option(&mut body, 0, &[]);
        out.write_all(&block(SHB, &body))?;
        let kinds = names
            .iter()
            .map(|n| (n, LINKTYPE_CAN_SOCKETCAN, 16u32))
            .chain(gateway_names.iter().map(|n| (n, LINKTYPE_GATEWAY, 11u32)));
        for (name, linktype, snaplen) in kinds {
            let mut body = Vec::new();
            body.extend(linktype.to_le_bytes());
            body.extend(0u16.to_le_bytes());
            body.extend(snaplen.to_le_bytes());
            option(&mut body, 2, name.as_bytes());
            option(&mut body, 9, &[9]);
            option(&mut body, 0, &[]);
            out.write_all(&block(IDB, &body))?;
        }
        Ok(PcapngWriter {
            out,
            epoch_ns,
            error: None,
            tcp_base: (!gateway_names.is_empty()).then_some(names.len() as u32),
        })
    }

    /// A capture of `buses` global buses and the TCP streams of `gateways` gateways
    /// (`gw0-tcp` …; none when 0).
    pub fn with_tcp(out: W, buses: usize, gateways: usize, epoch_ns: u64) -> std::io::Result<Self> {
        let names: Vec<String> = (0..buses).map(bus_name).collect();
        let tcp: Vec<String> = (0..gateways).map(|g| format!("gw{g}-tcp")).collect();
        Self::with_linktypes(out, &names, &tcp, epoch_ns)
    }

    /// A capture of `buses` global buses, named `gw0-can0` … .
    pub fn new(out: W, buses: usize, epoch_ns: u64) -> std::io::Result<Self> {
        let names: Vec<String> = (0..buses).map(bus_name).collect();
        Self::with_interfaces(out, &names, epoch_ns)
    }

    /// Writes one packet.
    pub fn packet(&mut self, p: &Packet) -> std::io::Result<()> {
        self.raw_packet(
            p.interface,
            p.ns,
            &socketcan_bytes(p.frame),
            p.flags,
            p.comment.as_deref(),
        )
    }

    fn raw_packet(
        &mut self,
        interface: u32,
        ns: u64,
        data: &[u8],
        flags: u32,
        comment: Option<&str>,
    ) -> std::io::Result<()> {
        let mut body = Vec::new();
        body.extend(interface.to_le_bytes());
        body.extend(((ns >> 32) as u32).to_le_bytes());
        body.extend((ns as u32).to_le_bytes());
        body.extend((data.len() as u32).to_le_bytes());
        body.extend((data.len() as u32).to_le_bytes());
        body.extend(data);
        body.resize(body.len().next_multiple_of(4), 0);
        option(&mut body, 2, &flags.to_le_bytes());
        if let Some(c) = comment {
            option(&mut body, 1, c.as_bytes());
        }
        option(&mut body, 0, &[]);
        self.out.write_all(&block(EPB, &body))
    }
}

impl<W: Write + Send> FrameSink for PcapngWriter<W> {
    fn frame(&mut self, f: &Captured) {
        if self.error.is_some() {
            return;
        }
        let direction = match f.from {
            Direction::FromFpu => FLAG_INBOUND,
            Direction::FromGateway => FLAG_OUTBOUND,
        };
        let (flags, comment) = match f.fate {
            Fate::Delivered => (direction, None),
            Fate::Lost => (
                direction | FLAG_CRC_ERROR,
                Some("lost on the bus (injected frame-loss fault): nobody received it".into()),
            ),
            Fate::Corrupted { sent, bit } => (
                direction,
                Some(format!(
                    "corrupted on the bus (injected fault): bit {} of byte {} flipped; sent as {}",
                    bit % 8,
                    bit / 8,
                    hex(sent.payload())
                )),
            ),
        };
        let p = Packet {
            interface: f.bus as u32,
            ns: self.epoch_ns + f.at * 100,
            frame: &f.frame,
            flags,
            comment,
        };
        if let Err(e) = self.packet(&p) {
            self.error = Some(e);
        }
    }
    fn gateway_message(&mut self, m: &super::sink::GatewayMessage) {
        let Some(base) = self.tcp_base else {
            return;
        };
        if self.error.is_some() {
            return;
        }
        let flags = if m.to_gateway {
            FLAG_INBOUND
        } else {
            FLAG_OUTBOUND
        };
        let ns = self.epoch_ns + m.at * 100;
        if let Err(e) = self.raw_packet(base + m.gateway as u32, ns, &m.raw, flags, None) {
            self.error = Some(e);
        }
    }
    fn wants_gateway_messages(&self) -> bool {
        self.tcp_base.is_some()
    }
    fn finish(&mut self) -> std::io::Result<()> {
        match self.error.take() {
            Some(e) => Err(e),
            None => self.out.flush(),
        }
    }
}

fn hex(b: &[u8]) -> String {
    b.iter()
        .map(|x| format!("{x:02X}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// A packet read back.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReadPacket {
    /// 1-based packet number (as Wireshark numbers frames).
    pub number: usize,
    /// Interface name (`if_name`, or `if3` without one).
    pub interface: String,
    /// Nanoseconds since the Unix epoch.
    pub ns: u64,
    /// The frame.
    pub frame: CanFrame,
    /// `epb_flags` (0 without).
    pub flags: u32,
    /// `opt_comment`s.
    pub comments: Vec<String>,
}

/// Why a capture could not be read: the block and byte offset, and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReadError {
    /// 1-based block number.
    pub block: usize,
    /// Byte offset of the block.
    pub offset: usize,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for ReadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "block {} at byte {}: {}",
            self.block, self.offset, self.message
        )
    }
}

impl std::error::Error for ReadError {}

struct Interface {
    name: String,
    linktype: u16,
    /// Timestamp units per second.
    per_second: u64,
}

/// Options of a block body from `at`: (code, value) pairs until the end.
fn options(body: &[u8], at: usize, le: bool) -> Vec<(u16, &[u8])> {
    let mut out = Vec::new();
    let mut k = at;
    while k + 4 <= body.len() {
        let code = u16_at(body, k, le);
        let len = u16_at(body, k + 2, le) as usize;
        if code == 0 || k + 4 + len > body.len() {
            break;
        }
        out.push((code, &body[k + 4..k + 4 + len]));
        k += 4 + len.next_multiple_of(4);
    }
    out
}

fn u16_at(b: &[u8], k: usize, le: bool) -> u16 {
    let a = [b[k], b[k + 1]];
    if le {
        u16::from_le_bytes(a)
    } else {
        u16::from_be_bytes(a)
    }
}

fn u32_at(b: &[u8], k: usize, le: bool) -> u32 {
    let a = [b[k], b[k + 1], b[k + 2], b[k + 3]];
    if le {
        u32::from_le_bytes(a)
    } else {
        u32::from_be_bytes(a)
    }
}

/// Reads every CAN packet of a pcapng capture (link type 227; other blocks and the
/// gateways' TCP messages are skipped, packets on other link types refused). Never panics
/// on damaged input.
pub fn read(bytes: &[u8]) -> Result<Vec<ReadPacket>, ReadError> {
    let mut out = Vec::new();
    let mut interfaces: Vec<Interface> = Vec::new();
    let mut le = true;
    let mut at = 0;
    let mut number = 0;
    let mut epb = 0;
    while at < bytes.len() {
        let block = number_of_blocks(&mut number);
        let err = |message: String| ReadError {
            block,
            offset: at,
            message,
        };
        if bytes.len() - at < 12 {
            return Err(err(format!(
                "truncated: a block needs at least 12 bytes, {} left",
                bytes.len() - at
            )));
        }
        let kind_raw = &bytes[at..at + 4];
        if kind_raw == SHB.to_le_bytes() {
            // The byte-order magic decides how the rest of the section reads.
            let bom = &bytes[at + 8..at + 12];
            le = if bom == BOM.to_le_bytes() {
                true
            } else if bom == BOM.to_be_bytes() {
                false
            } else {
                return Err(err("section header with a bad byte-order magic".into()));
            };
            interfaces.clear();
        } else if at == 0 {
            return Err(err(
                "not a pcapng file: it does not start with a section header block".into(),
            ));
        }
        let kind = u32_at(bytes, at, le);
        let len = u32_at(bytes, at + 4, le) as usize;
        if len < 12 || !len.is_multiple_of(4) {
            return Err(err(format!(
                "block length {len} is not a multiple of 4 ≥ 12"
            )));
        }
        if bytes.len() - at < len {
            return Err(err(format!(
                "truncated: the block is {len} bytes long, {} left in the file",
                bytes.len() - at
            )));
        }
        if u32_at(bytes, at + len - 4, le) as usize != len {
            return Err(err("block lengths at its start and end differ".into()));
        }
        let body = &bytes[at + 8..at + len - 4];
        match kind {
            IDB => {
                if body.len() < 8 {
                    return Err(err("interface description too short".into()));
                }
                let mut iface = Interface {
                    name: format!("if{}", interfaces.len()),
                    linktype: u16_at(body, 0, le),
                    per_second: 1_000_000,
                };
                for (code, v) in options(body, 8, le) {
                    match code {
                        2 => iface.name = String::from_utf8_lossy(v).into_owned(),
                        9 if !v.is_empty() => {
                            let r = v[0];
                            iface.per_second = if r & 0x80 == 0 {
                                10u64.checked_pow(u32::from(r))
                            } else {
                                1u64.checked_shl(u32::from(r & 0x7F))
                            }
                            .ok_or_else(|| err(format!("if_tsresol {r} is out of range")))?;
                        }
                        _ => {}
                    }
                }
                interfaces.push(iface);
            }
            EPB => {
                epb += 1;
                if body.len() < 20 {
                    return Err(err("enhanced packet block too short".into()));
                }
                let i = u32_at(body, 0, le) as usize;
                let iface = interfaces.get(i).ok_or_else(|| {
                    err(format!("packet on interface {i}, which is not described"))
                })?;
                if iface.linktype == LINKTYPE_GATEWAY {
                    // A gateway's TCP stream: not a CAN frame, left to Wireshark.
                    at += len;
                    continue;
                }
                if iface.linktype != LINKTYPE_CAN_SOCKETCAN {
                    return Err(err(format!(
                        "interface {} has link type {}, not SocketCAN (227)",
                        iface.name, iface.linktype
                    )));
                }
                let ts = (u64::from(u32_at(body, 4, le)) << 32) | u64::from(u32_at(body, 8, le));
                let caplen = u32_at(body, 12, le) as usize;
                if 20 + caplen > body.len() {
                    return Err(err(format!("captured length {caplen} runs past the block")));
                }
                let data = &body[20..20 + caplen];
                if data.len() < 8 {
                    return Err(err(format!(
                        "a SocketCAN frame needs 8 bytes, {} captured",
                        data.len()
                    )));
                }
                let id = u32::from_be_bytes([data[0], data[1], data[2], data[3]]);
                let dlc = data[4] as usize;
                if id > 0x7FF || dlc > 8 || data.len() < 8 + dlc {
                    return Err(err(format!(
                        "not a standard CAN frame (id {id:#x}, length {dlc})"
                    )));
                }
                let frame = CanFrame::from_parts(id as u16, &data[8..8 + dlc])
                    .ok_or_else(|| err("frame does not fit".into()))?;
                let ns = (ts as u128 * 1_000_000_000 / u128::from(iface.per_second.max(1)))
                    .min(u128::from(u64::MAX)) as u64;
                let mut flags = 0;
                let mut comments = Vec::new();
                for (code, v) in options(
                    body,
                    20 + caplen.next_multiple_of(4).min(body.len() - 20),
                    le,
                ) {
                    match code {
                        2 if v.len() == 4 => flags = u32_at(v, 0, le),
                        1 => comments.push(String::from_utf8_lossy(v).into_owned()),
                        _ => {}
                    }
                }
                out.push(ReadPacket {
                    number: epb,
                    interface: iface.name.clone(),
                    ns,
                    frame,
                    flags,
                    comments,
                });
            }
            _ => {}
        }
        at += len;
    }
    Ok(out)
}

fn number_of_blocks(n: &mut usize) -> usize {
    *n += 1;
    *n
}
