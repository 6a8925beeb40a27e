//! A timeline entry as one line of text: time, gateway/bus, FPU, command or reply, its
//! fields — decoded by the protocol's own `wire` module, as the firmware and the driver
//! read them.

use fpu_firmware::wire::{Reply, RequestFrame};
use gateway_sim::capture::Direction;

use super::entry::{Entry, GatewayOf};

/// Spec names of the 5-bit codes (commands 1..24, messages 25..30).
pub fn code_name(code: u8) -> &'static str {
    const NAMES: [&str; 31] = [
        "NO_COMMAND",
        "CONFIG_MOTION",
        "EXECUTE_MOTION",
        "ABORT_MOTION",
        "LOCK_UNIT",
        "UNLOCK_UNIT",
        "READ_REGISTER",
        "PING_FPU",
        "RESET_FPU",
        "FIND_DATUM",
        "RESET_STEPCOUNTER",
        "REPEAT_MOTION",
        "REVERSE_MOTION",
        "ENABLE_BETA_COLLISION_PROTECTION",
        "FREE_BETA_COLLISION",
        "SET_USTEP_LEVEL",
        "GET_FIRMWARE_VERSION",
        "CHECK_INTEGRITY",
        "FREE_ALPHA_LIMIT_BREACH",
        "ENABLE_ALPHA_LIMIT_PROTECTION",
        "SET_TICKS_PER_SEGMENT",
        "SET_STEPS_PER_SEGMENT",
        "ENABLE_MOVE",
        "READ_SERIAL_NUMBER",
        "WRITE_SERIAL_NUMBER",
        "FINISHED_MOTION",
        "FINISHED_DATUM",
        "WARN_COLLISION_BETA",
        "WARN_LIMIT_ALPHA",
        "WARN_TIMEOUT_DATUM",
        "WARN_CANOVERFLOW",
    ];
    NAMES.get(code as usize).copied().unwrap_or("UNKNOWN_CODE")
}

fn hex(b: &[u8]) -> String {
    b.iter()
        .map(|x| format!("{x:02X}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// A gateway pseudo-address message (spec §2.4).
fn gateway_message(e: &Entry) -> String {
    let p = &e.payload;
    match (e.bus, p.as_slice()) {
        (6, [ms, ..]) => format!("DELY {ms} ms"),
        (7, [0]) => "SYNC trigger slot 0 (abort)".into(),
        (7, [1]) => "SYNC trigger slot 1 (execute)".into(),
        (8 | 9, [seq, code, ..]) => format!(
            "COB{} store SYNC message: id {:#05x}, {} seq {seq}",
            e.bus - 8,
            e.id,
            code_name(code & 0x1F)
        ),
        (0x0A | 0x0B, [mask]) => format!("MSK{} bus mask {mask:#04x}", e.bus - 0x0A),
        _ => format!("gateway address {:#04x}: {}", e.bus, hex(p)),
    }
}

/// The decoded fields of a CAN frame.
fn frame_fields(e: &Entry) -> String {
    let code = e.code().unwrap_or(0);
    let reply = match e.from {
        Direction::FromFpu => true,
        Direction::FromGateway => false,
    };
    if reply {
        match Reply::parse(&e.payload) {
            Ok(r) => {
                // The fps fpu wording, without its "FPU n: Name (seq k): " prefix.
                let text = crate::fpu::describe_as(0, &r, crate::fpu::Names::Spec);
                let body = text.split_once("): ").map_or(text.as_str(), |(_, b)| b);
                let kind = if code >= 25 { "message" } else { "reply" };
                format!("{} {kind} seq {}: {body}", code_name(code), r.seq)
            }
            Err(err) => format!(
                "{} reply (does not decode: {err:?}): {}",
                code_name(code),
                hex(&e.payload)
            ),
        }
    } else {
        match RequestFrame::parse(&e.payload) {
            Ok(rf) => format!(
                "{} seq {}{}",
                code_name(code),
                rf.seq,
                request_fields(&rf.request)
            ),
            Err(err) => format!(
                "{} (does not decode: {err:?}): {}",
                code_name(code),
                hex(&e.payload)
            ),
        }
    }
}

fn request_fields(r: &fpu_firmware::wire::Request) -> String {
    use fpu_firmware::wire::Request as R;
    match r {
        R::ConfigMotion { flags, alpha, beta } => {
            let mut marks = Vec::new();
            for (on, m) in [
                (flags.first, "first"),
                (flags.last, "last"),
                (flags.confirm, "confirm"),
            ] {
                if on {
                    marks.push(m);
                }
            }
            format!(
                ": alpha {} beta {} steps{}",
                alpha.steps(),
                beta.steps(),
                if marks.is_empty() {
                    String::new()
                } else {
                    format!(" [{}]", marks.join(","))
                }
            )
        }
        R::ExecuteMotion
        | R::AbortMotion
        | R::LockUnit
        | R::UnlockUnit
        | R::PingFpu
        | R::ResetFpu
        | R::RepeatMotion
        | R::ReverseMotion
        | R::EnableBetaCollisionProtection
        | R::GetFirmwareVersion
        | R::CheckIntegrity
        | R::EnableAlphaLimitProtection
        | R::EnableMove
        | R::ReadSerialNumber => String::new(),
        R::ReadRegister { address } => format!(": register {address:#06x}"),
        R::FindDatum(f) => {
            let arms = match (f.skip_alpha, f.skip_beta) {
                (false, false) => "both arms",
                (true, false) => "beta only",
                (false, true) => "alpha only",
                (true, true) => "no arm",
            };
            let beta = if f.auto {
                ", beta direction automatic"
            } else if f.beta_anticlockwise {
                ", beta anti-clockwise"
            } else {
                ", beta clockwise"
            };
            let timeout = if f.no_timeout { ", no time-out" } else { "" };
            format!(": {arms}{beta}{timeout}")
        }
        R::ResetStepCounter { alpha, beta } => format!(": alpha {alpha} beta {beta} steps"),
        R::FreeBetaCollision(d) | R::FreeAlphaLimitBreach(d) => format!(": {}", direction(*d)),
        R::SetUstepLevel(l) => format!(": level {l}"),
        R::SetTicksPerSegment(t) => format!(": {t} ticks of 100 ns"),
        R::SetStepsPerSegment { min, max } => format!(": {min}..{max} steps"),
        R::WriteSerialNumber(sn) => {
            let end = sn.iter().position(|&b| b == 0).unwrap_or(6);
            format!(": {:?}", String::from_utf8_lossy(&sn[..end]))
        }
    }
}

fn direction(d: fpu_firmware::wire::Direction) -> &'static str {
    match d {
        fpu_firmware::wire::Direction::Clockwise => "clockwise",
        fpu_firmware::wire::Direction::AntiClockwise => "anti-clockwise",
    }
}

/// Where: `gw0-can3`, or `gw?-can3 (gateway 0, 1 or 2)` for an ambiguous TX line.
fn place(e: &Entry) -> String {
    if let Some(i) = &e.interface {
        return format!("{i} (gateway and bus unknown)");
    }
    match &e.gateway {
        GatewayOf::Named(g) => format!("gw{g}-can{}", e.bus),
        GatewayOf::Derived { gateway, .. } => format!("gw{gateway}-can{}", e.bus),
        GatewayOf::Ambiguous(c) => {
            let c: Vec<String> = c.iter().map(|g| g.to_string()).collect();
            format!("gw?-can{} (gateway {})", e.bus, c.join(" or "))
        }
    }
}

/// One timeline line; times as Unix seconds and seconds since `first_ns`.
pub fn line(e: &Entry, first_ns: u64) -> String {
    let t = format!(
        "{}.{:06} (+{:.6})",
        e.ns / 1_000_000_000,
        (e.ns % 1_000_000_000) / 1000,
        e.ns.saturating_sub(first_ns) as f64 / 1e9
    );
    let dir = match e.from {
        Direction::FromGateway => "TX",
        Direction::FromFpu => "RX",
    };
    let mut out = if e.bus >= 6 {
        format!("{t} {dir} gw{} {}", gateway_name(e), gateway_message(e))
    } else {
        let who = match (e.node(), e.fpu()) {
            (Some(0), _) => "all FPUs".to_string(),
            (_, Some(f)) => format!("FPU {f}"),
            (Some(n), None) => format!("can id {n}"),
            _ => String::new(),
        };
        format!("{t} {dir} {} {who:>8} {}", place(e), frame_fields(e))
    };
    if let GatewayOf::Derived { how, .. } = &e.gateway {
        out.push_str(&format!(" [gateway {how}]"));
    }
    for n in &e.notes {
        out.push_str(&format!(" [{n}]"));
    }
    out
}

fn gateway_name(e: &Entry) -> String {
    match e.gateway.gateway() {
        Some(g) => g.to_string(),
        None => "?".into(),
    }
}
