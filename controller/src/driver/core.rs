//! Commands out, replies in, pending commands and time-outs.

use focal_plane::canmap::{BUSES_PER_GATEWAY, CanAddress};
use fpu_firmware::ethercan::{self, Decoder};
use fpu_firmware::wire::{
    Code, ErrorCode, FpuState, MessageCode, NodeId, Reply, ReplyBody, Request, SegmentFlags,
    SegmentWord,
};

use super::delay::RepeatDelays;
use super::mirror::{FpuMirror, GridState, Pending, summary};
use super::timeouts::{request_timeout_ms, timeout_ms};

/// How the driver talks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DriverConfig {
    /// FPUs in the grid (driver ids 0..n).
    pub fpus: usize,
    /// Ask for a CONFIG_MOTION reply every this many segments (besides first and last).
    pub confirm_every: usize,
    /// The minimum step count that fills a pause's magnitude field.
    pub pause_filler: u16,
    /// DELY spacing of commands on one bus (ms, spec §2.6).
    pub min_bus_repeat_delay_ms: u8,
    /// DELY spacing of commands to one FPU (ms).
    pub min_fpu_repeat_delay_ms: u8,
}

impl DriverConfig {
    /// Defaults for `fpus` FPUs.
    pub fn new(fpus: usize) -> DriverConfig {
        DriverConfig {
            fpus,
            confirm_every: 25,
            pause_filler: 62,
            min_bus_repeat_delay_ms: 0,
            min_fpu_repeat_delay_ms: 1,
        }
    }
}

/// Something the caller may want to know about.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// A reply or message, after the mirror was updated.
    Reply {
        /// Driver FPU id.
        fpu: usize,
        /// What it said.
        reply: Reply,
    },
    /// A command's reply did not come in time.
    Timeout {
        /// Driver FPU id.
        fpu: usize,
        /// The command.
        code: Code,
    },
    /// A frame from an unknown address or that does not parse.
    Unexpected {
        /// Gateway.
        gateway: usize,
        /// The raw message.
        raw: Vec<u8>,
    },
}

/// The driver core.
pub struct Driver {
    /// One mirror per FPU.
    pub fpus: Vec<FpuMirror>,
    config: DriverConfig,
    decoders: Vec<Decoder>,
    delays: Vec<RepeatDelays>,
    outgoing: Vec<Vec<u8>>,
    broadcast_seq: u8,
    /// Frames queued for the gateways (DELY and SYNC frames included).
    pub frames_sent: u64,
    /// Frames received from the gateways.
    pub frames_received: u64,
    /// What each gateway connection has sent, to tell a port that does not speak the
    /// gateway protocol (a web server, random bytes) from a gateway whose FPUs are dark.
    heard: Vec<Heard>,
    now_ms: u64,
    /// What happened since the caller last took it.
    pub events: Vec<Event>,
}

impl Driver {
    /// A driver for `config.fpus` FPUs on as many gateways as they need.
    pub fn new(config: DriverConfig) -> Driver {
        let gateways = CanAddress::gateways_for(config.fpus).max(1);
        Driver {
            fpus: vec![FpuMirror::default(); config.fpus],
            config,
            decoders: (0..gateways).map(|_| Decoder::new()).collect(),
            delays: vec![RepeatDelays::default(); gateways],
            outgoing: vec![Vec::new(); gateways],
            broadcast_seq: 0,
            frames_sent: 0,
            frames_received: 0,
            heard: vec![Heard::default(); gateways],
            now_ms: 0,
            events: Vec::new(),
        }
    }

    /// Gateways the driver talks to.
    pub fn gateways(&self) -> usize {
        self.outgoing.len()
    }

    /// The caller's clock (ms); time-outs are measured on it.
    pub fn set_time(&mut self, now_ms: u64) {
        self.now_ms = now_ms;
    }

    fn queue_raw(&mut self, gateway: usize, raw: &[u8]) {
        let mut out = heapless::Vec::new();
        if ethercan::encode(raw, &mut out).is_ok() {
            self.outgoing[gateway].extend_from_slice(&out);
            self.frames_sent += 1;
        }
    }

    /// A DELY frame before a command to `can_id` (`None`: broadcast) on `bus`, if the
    /// repeat delays ask for one.
    fn pace(&mut self, gateway: usize, bus: u8, can_id: Option<u8>) {
        let delay = self.delays[gateway].before(
            bus as usize,
            can_id,
            self.config.min_bus_repeat_delay_ms,
            self.config.min_fpu_repeat_delay_ms,
        );
        if delay > 0 {
            self.queue_raw(gateway, &[ethercan::address::DELY, 0x77, 0x07, delay]);
        }
    }

    /// Drops every queued command not yet written (an abort pre-empts them).
    pub fn discard_outgoing(&mut self) {
        for o in &mut self.outgoing {
            o.clear();
        }
    }

    /// The earliest deadline of a pending command.
    pub fn next_deadline_ms(&self) -> Option<u64> {
        self.fpus
            .iter()
            .flat_map(|m| m.pending.iter().map(|p| p.deadline_ms))
            .min()
    }

    /// The driver's clock (ms).
    pub fn now_ms(&self) -> u64 {
        self.now_ms
    }

    /// The configuration.
    pub fn config(&self) -> &DriverConfig {
        &self.config
    }

    /// Bytes to write to gateway `g`'s connection.
    pub fn take_outgoing(&mut self, g: usize) -> Vec<u8> {
        std::mem::take(&mut self.outgoing[g])
    }

    /// The SYNC configuration every gateway gets on connect (spec §2.5): slot 0 broadcasts
    /// ABORT_MOTION, slot 1 EXECUTE_MOTION, both on buses 0..4.
    pub fn connect(&mut self) {
        for g in 0..self.gateways() {
            self.queue_raw(g, &[0x08, 0x00, 0x00, 0x01, Code::AbortMotion.get()]);
            self.queue_raw(g, &[0x0A, 0x00, 0x00, 0x1F]);
            self.queue_raw(g, &[0x09, 0x00, 0x00, 0x01, Code::ExecuteMotion.get()]);
            self.queue_raw(g, &[0x0B, 0x00, 0x00, 0x1F]);
        }
    }

    fn next_seq(&mut self, fpu: usize) -> u8 {
        let m = &mut self.fpus[fpu];
        m.seq = if m.seq == 255 { 1 } else { m.seq + 1 };
        m.seq
    }

    /// Sends one command to one FPU; returns its sequence number.
    pub fn send(&mut self, fpu: usize, request: Request) -> u8 {
        let seq = self.next_seq(fpu);
        self.send_with(fpu, seq, request, true);
        seq
    }

    fn send_with(&mut self, fpu: usize, seq: u8, request: Request, expects_reply: bool) {
        let addr = CanAddress::of(fpu).expect("driver ids fit the grid");
        let node = NodeId::new(addr.can_id).expect("1..=76");
        let raw = ethercan::raw_request(addr.bus, node, seq, request);
        self.pace(addr.gateway as usize, addr.bus, Some(addr.can_id));
        self.queue_raw(addr.gateway as usize, &raw);
        if expects_reply {
            let code = request.code();
            let deadline_ms = self.now_ms + request_timeout_ms(&request);
            self.fpus[fpu].pending.push(Pending {
                code,
                seq,
                deadline_ms,
            });
        }
    }

    /// Queues a whole upload without waiting between rounds: segment k goes to every
    /// FPU of `table` before segment k + 1 (so consecutive frames address different FPUs
    /// and every bus stays busy). A step count that does not fit the 14-bit field is
    /// refused, naming the FPU, before anything is queued (the motor rules, checked by the
    /// caller, are stricter).
    pub fn upload(&mut self, table: &[(usize, &[[i32; 2]])]) -> Result<(), (usize, usize, i32)> {
        for &(f, w) in table {
            if let Some((k, v)) = oversized(w) {
                return Err((f, k, v));
            }
        }
        let n = table.iter().map(|(_, w)| w.len()).max().unwrap_or(0);
        for k in 0..n {
            for &(f, w) in table {
                if k < w.len() {
                    self.segment(f, w, k);
                }
            }
        }
        Ok(())
    }

    /// Queues segment `k` of `waveform` to one FPU. The first and last segments and every
    /// `confirm_every`-th ask for a reply (and take a new sequence number); the others
    /// reuse the current one (spec §3.2). Step counts must fit the field
    /// ([`oversized`]).
    pub fn segment(&mut self, fpu: usize, waveform: &[[i32; 2]], k: usize) {
        let n = waveform.len();
        let s = waveform[k];
        let (first, last) = (k == 0, k + 1 == n);
        let confirm = self.confirms(k, n);
        let word = |v: i32| SegmentWord::from_steps(v, self.config.pause_filler).expect("checked");
        let request = Request::ConfigMotion {
            flags: SegmentFlags {
                first,
                last,
                confirm,
            },
            alpha: word(s[0]),
            beta: word(s[1]),
        };
        let seq = if confirm || self.fpus[fpu].seq == 0 {
            self.next_seq(fpu)
        } else {
            self.fpus[fpu].seq
        };
        self.send_with(fpu, seq, request, confirm);
    }

    /// Whether segment `k` of `n` asks for a reply (also the second to last of a full
    /// 256-segment table, whose one-byte count saturates at 255).
    pub fn confirms(&self, k: usize, n: usize) -> bool {
        k == 0
            || k + 1 == n
            || (n > 255 && k + 2 == n)
            || (self.config.confirm_every > 0 && k.is_multiple_of(self.config.confirm_every))
    }

    /// Broadcasts a command to every FPU of one bus (CAN id 0) with the shared broadcast
    /// sequence number; each FPU of the grid on that bus gets it pending.
    pub fn broadcast(&mut self, gateway: usize, bus: u8, request: Request) {
        self.broadcast_seq = if self.broadcast_seq == 255 {
            1
        } else {
            self.broadcast_seq + 1
        };
        let seq = self.broadcast_seq;
        let raw = ethercan::raw_request(bus, fpu_firmware::wire::BROADCAST, seq, request);
        self.pace(gateway, bus, None);
        self.queue_raw(gateway, &raw);
        let code = request.code();
        let deadline_ms = self.now_ms + timeout_ms(code, false);
        for (f, m) in self.fpus.iter_mut().enumerate() {
            if CanAddress::of(f).is_some_and(|a| a.gateway as usize == gateway && a.bus == bus) {
                m.pending.push(Pending {
                    code,
                    seq,
                    deadline_ms,
                });
            }
        }
    }

    /// The populated buses: `(gateway, bus)` of every FPU, without repeats.
    pub fn buses(&self) -> Vec<(usize, u8)> {
        let mut v: Vec<(usize, u8)> = (0..self.fpus.len())
            .filter_map(CanAddress::of)
            .map(|a| (a.gateway as usize, a.bus))
            .collect();
        v.dedup();
        v
    }

    /// Fires a SYNC slot at gateway 0 (1: EXECUTE, 0: ABORT): every FPU answers, so every
    /// FPU gets a pending command with sequence number 1.
    pub fn sync(&mut self, slot: u8) {
        let code = if slot == 1 {
            Code::ExecuteMotion
        } else {
            Code::AbortMotion
        };
        let deadline_ms = self.now_ms + timeout_ms(code, true);
        for m in &mut self.fpus {
            m.pending.push(Pending {
                code,
                seq: 1,
                deadline_ms,
            });
        }
        self.queue_raw(0, &[0x07, 0x00, 0x00, slot]);
    }

    /// Whether no command waits for a reply.
    pub fn idle(&self) -> bool {
        self.fpus.iter().all(|m| m.pending.is_empty())
    }

    /// The grid summary.
    pub fn summary(&self) -> GridState {
        summary(&self.fpus)
    }

    /// Expires overdue commands (spec §7.2).
    /// Runs on every pass of a wait loop, so it allocates only when something is late.
    pub fn expire(&mut self) {
        let now = self.now_ms;
        for (fpu, m) in self.fpus.iter_mut().enumerate() {
            if m.pending.iter().all(|p| p.deadline_ms > now) {
                continue;
            }
            let late: Vec<Pending> = m
                .pending
                .iter()
                .copied()
                .filter(|p| p.deadline_ms <= now)
                .collect();
            m.pending.retain(|p| p.deadline_ms > now);
            for p in late {
                m.timeouts += 1;
                match p.code {
                    Code::ExecuteMotion => m.state = FpuState::Resting,
                    Code::ResetFpu => m.state = FpuState::Unknown,
                    Code::FindDatum => m.state = FpuState::Uninitialized,
                    _ => {}
                }
                self.events.push(Event::Timeout { fpu, code: p.code });
            }
        }
    }

    /// Bytes read from gateway `g`'s connection.
    pub fn receive(&mut self, g: usize, bytes: &[u8]) {
        self.heard[g].bytes(bytes);
        for &b in bytes {
            let Some(raw) = self.decoders[g].push(b) else {
                continue;
            };
            self.frames_received += 1;
            let fpu = (raw.len() >= 3 && (raw[0] as usize) < BUSES_PER_GATEWAY)
                .then(|| {
                    CanAddress {
                        gateway: g as u8,
                        bus: raw[0],
                        can_id: raw[1] & 0x7F,
                    }
                    .fpu()
                })
                .flatten()
                .filter(|&f| f < self.fpus.len());
            match (fpu, Reply::parse(&raw[3.min(raw.len())..])) {
                (Some(fpu), Ok(reply)) => {
                    self.heard[g].replies += 1;
                    self.apply(fpu, &reply);
                    self.events.push(Event::Reply { fpu, reply });
                }
                _ => self.events.push(Event::Unexpected {
                    gateway: g,
                    raw: raw.to_vec(),
                }),
            }
        }
    }

    /// Gateway `g`'s connection sent bytes but not one reply of an FPU: what it sent, in
    /// words (`None` for a gateway that spoke the protocol, or has said nothing yet).
    pub fn not_a_gateway(&self, g: usize) -> Option<String> {
        self.heard.get(g).and_then(Heard::stranger)
    }

    /// Updates a mirror from a reply (spec §4.3).
    fn apply(&mut self, fpu: usize, reply: &Reply) {
        let m = &mut self.fpus[fpu];
        match reply.body {
            // Only status bits 0..2 fit beside a serial number: keep the others.
            ReplyBody::SerialNumber(_) => {
                m.status = fpu_firmware::wire::StatusWord::from_bits(
                    (m.status.bits() & !0b111) | (reply.status.bits() & 0b111),
                )
            }
            _ => m.status = reply.status,
        }
        if let Some((state, error)) = reply.state_and_error() {
            m.state = state;
            m.last_error = error;
        }
        match reply.body {
            ReplyBody::Standard { alpha, beta, .. } => m.steps = [alpha, beta],
            ReplyBody::ConfigMotion {
                segments,
                waveform_error,
                ..
            } => {
                m.segments = segments;
                m.waveform_status = waveform_error;
            }
            ReplyBody::Datum {
                alpha_deviation,
                beta_deviation,
                state,
                error,
            } => {
                m.deviations = [alpha_deviation, beta_deviation];
                // Datumed arms sit at zero.
                let (a, b) = match error {
                    ErrorCode::Ok => (true, true),
                    ErrorCode::DatumAlphaOnly => (true, false),
                    ErrorCode::DatumBetaOnly => (false, true),
                    _ => (false, false),
                };
                if state != FpuState::Aborted {
                    if a {
                        m.steps[0] = 0;
                    }
                    if b {
                        m.steps[1] = 0;
                    }
                }
            }
            ReplyBody::FirmwareVersion {
                major,
                minor,
                patch,
                ..
            } => m.firmware = Some((major, minor, patch)),
            ReplyBody::SerialNumber(s) => m.serial = Some(s),
            ReplyBody::Register { address, value, .. } => m.register = Some((address, value)),
            ReplyBody::Integrity { crc32, .. } => m.crc32 = Some(crc32),
        }
        let error = reply.state_and_error().map_or(ErrorCode::Ok, |(_, e)| e);
        match (reply.command(), reply.message()) {
            // Motions stay pending until their FINISHED message, unless refused.
            (Some(Code::ExecuteMotion), _) | (Some(Code::FindDatum), _)
                if error == ErrorCode::Ok => {}
            (Some(Code::ResetFpu), _) => m.pending.clear(),
            (Some(code), _) => m.retire(code, reply.seq),
            (_, Some(MessageCode::FinishedMotion)) => {
                m.clear_pending(Code::ExecuteMotion);
                if matches!(error, ErrorCode::Collision | ErrorCode::LimitBreach) {
                    m.collisions += 1;
                }
            }
            (_, Some(MessageCode::FinishedDatum)) => m.clear_pending(Code::FindDatum),
            (_, Some(MessageCode::WarnCanOverflow)) => {
                m.overflows += 1;
                m.clear_pending(Code::ConfigMotion);
                m.clear_pending(Code::ExecuteMotion);
            }
            _ => {}
        }
    }
}

/// The first `(segment, steps)` of a waveform whose step count the 14-bit field cannot
/// carry.
pub fn oversized(waveform: &[[i32; 2]]) -> Option<(usize, i32)> {
    waveform
        .iter()
        .enumerate()
        .flat_map(|(k, s)| s.iter().map(move |&v| (k, v)))
        .find(|&(_, v)| SegmentWord::from_steps(v, 0).is_none())
}

/// What one gateway connection has sent (see [`Driver::not_a_gateway`]).
#[derive(Debug, Clone, Default)]
struct Heard {
    /// Bytes received.
    bytes: u64,
    /// Frames that were replies of an FPU of the grid.
    replies: u64,
    /// The first bytes received (at most [`Heard::KEPT`]).
    first: Vec<u8>,
}

impl Heard {
    const KEPT: usize = 24;

    fn bytes(&mut self, b: &[u8]) {
        self.bytes += b.len() as u64;
        let room = Heard::KEPT.saturating_sub(self.first.len());
        self.first.extend_from_slice(&b[..room.min(b.len())]);
    }

    /// "120 bytes and no FPU reply, beginning `HTTP/1.0 400 Bad`" (text where the bytes
    /// are printable ASCII, hex otherwise).
    fn stranger(&self) -> Option<String> {
        if self.bytes == 0 || self.replies > 0 {
            return None;
        }
        let text = self
            .first
            .iter()
            .all(|&c| c.is_ascii_graphic() || c == b' ' || c == b'\r' || c == b'\n');
        let start = if text {
            format!("`{}`", String::from_utf8_lossy(&self.first).trim_end())
                .replace(['\r', '\n'], " ")
        } else {
            self.first
                .iter()
                .map(|b| format!("{b:02x}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        Some(format!(
            "{} bytes and no FPU reply, beginning {start}",
            self.bytes
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_connection_that_sends_no_fpu_reply_is_not_a_gateway() {
        let mut d = Driver::new(DriverConfig::new(7));
        assert_eq!(d.not_a_gateway(0), None, "nothing heard yet");
        d.receive(0, b"HTTP/1.0 400 Bad request\r\nServer: x\r\n");
        let said = d.not_a_gateway(0).unwrap();
        assert_eq!(
            said,
            "37 bytes and no FPU reply, beginning `HTTP/1.0 400 Bad request`"
        );
        let mut d = Driver::new(DriverConfig::new(7));
        d.receive(0, &[0x00, 0xff, 0x13, 0x80]);
        assert_eq!(
            d.not_a_gateway(0).unwrap(),
            "4 bytes and no FPU reply, beginning 00 ff 13 80"
        );
        assert_eq!(d.not_a_gateway(5), None, "no such gateway");
    }
}
