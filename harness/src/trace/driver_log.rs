//! The real grid driver's trace logs (v2.2.6, `LOG_TRACE_CAN_MESSAGES`): TX lines with the
//! raw gateway messages it sent, RX `dispatching response` lines with the CAN frames it
//! received. Formats and real lines: `../shared/docs/driver-trace-logs.md`.
//!
//! Every other line of the driver's logs (`TIME : text`: the control log, `handle_…`
//! interpretations, loop start notices) is read and left out of the timeline. A line in
//! no format of the driver's logs is an error with its number.

use gateway_sim::capture::Direction;

use super::entry::{Entry, GatewayOf};

/// `1797291979.529853` as nanoseconds since the Unix epoch.
fn time(s: &str) -> Result<u64, String> {
    let (secs, frac) = s
        .split_once('.')
        .ok_or_else(|| format!("time `{s}` is not seconds.micros"))?;
    if secs.is_empty()
        || frac.is_empty()
        || frac.len() > 9
        || !secs.bytes().chain(frac.bytes()).all(|b| b.is_ascii_digit())
    {
        return Err(format!("time `{s}` is not seconds.micros"));
    }
    let secs: u64 = secs
        .parse()
        .map_err(|_| format!("time `{s}` is too large"))?;
    let frac: u64 = format!("{frac:0<9}").parse().map_err(|_| "bad time")?;
    secs.checked_mul(1_000_000_000)
        .and_then(|n| n.checked_add(frac))
        .ok_or_else(|| format!("time `{s}` is too large"))
}

fn hex_bytes(s: &str) -> Result<Vec<u8>, String> {
    s.split_whitespace()
        .map(|b| {
            (b.len() == 2)
                .then(|| u8::from_str_radix(b, 16).ok())
                .flatten()
                .ok_or_else(|| format!("`{b}` is not a hex byte"))
        })
        .collect()
}

/// A TX line's message: `sending command bytes (len=5)= [ 08 00 00 01 03]`.
fn tx(ns: u64, line: usize, rest: &str) -> Result<Option<Entry>, String> {
    let delay = rest.contains("sending delay message bytes");
    if !delay && !rest.contains("sending command bytes") {
        return Ok(None);
    }
    let (_, after) = rest
        .split_once("(len=")
        .ok_or("a sending line without `(len=N)`")?;
    let (len, after) = after.split_once(')').ok_or("`(len=` is not closed")?;
    let len: usize = len
        .trim()
        .parse()
        .map_err(|_| format!("len `{len}` is not a number"))?;
    let open = after.find('[').ok_or("no `[` before the bytes")?;
    let close = after.rfind(']').ok_or("the bytes have no closing `]`")?;
    if close < open {
        return Err("the bytes have no closing `]`".into());
    }
    let mut bytes = hex_bytes(&after[open + 1..close])?;
    if bytes.len() != len {
        return Err(format!("len={len} but {} bytes", bytes.len()));
    }
    // A DELY line counts one byte more than its frame: a trailing 00.
    if delay && bytes.len() == 5 && bytes[0] == 6 {
        bytes.pop();
    }
    if !(3..=11).contains(&bytes.len()) {
        return Err(format!(
            "{} bytes: a gateway message is 3..11 (bus id, CAN id, up to 8 data bytes)",
            bytes.len()
        ));
    }
    Ok(Some(Entry {
        ns,
        file: 0,
        line,
        gateway: GatewayOf::Ambiguous(Vec::new()),
        bus: bytes[0],
        id: u16::from_le_bytes([bytes[1], bytes[2]]),
        payload: bytes[3..].to_vec(),
        from: Direction::FromGateway,
        notes: Vec::new(),
        interface: None,
    }))
}

/// An RX `dispatching response` line.
fn rx(line: usize, text: &str) -> Result<Option<Entry>, String> {
    let rest = text
        .trim_start()
        .strip_prefix("RX:")
        .ok_or("not an RX line")?;
    let (t, rest) = rest.trim_start().split_once(':').ok_or("no time")?;
    let ns = time(t.trim())?;
    let Some(rest) = rest.trim_start().strip_prefix("dispatching response:") else {
        return Ok(None);
    };
    let (fields, data) = rest
        .split_once("data[")
        .ok_or("a dispatching response without `data[N] =`")?;
    let (n, data) = data.split_once(']').ok_or("`data[` is not closed")?;
    let n: usize = n.parse().map_err(|_| format!("data[{n}]: not a length"))?;
    let data = hex_bytes(
        data.trim_start()
            .strip_prefix('=')
            .ok_or("no `=` after data[N]")?,
    )?;
    if data.len() != n || n > 8 {
        return Err(format!("data[{n}] with {} bytes", data.len()));
    }
    let field = |key: &str| -> Result<u64, String> {
        fields
            .split(',')
            .filter_map(|kv| kv.split_once('='))
            .find(|(k, _)| k.trim() == key)
            .ok_or_else(|| format!("no {key}="))?
            .1
            .trim()
            .parse()
            .map_err(|_| format!("{key} is not a number"))
    };
    let gateway = field("gateway_id")?;
    let bus = field("bus_id")?;
    let id = field("can_identifier")?;
    if gateway >= 3 || bus >= 6 || id > 0x7FF {
        return Err(format!(
            "gateway_id={gateway}, bus_id={bus}, can_identifier={id}: out of range (gateways 0..2, buses 0..5, 11-bit identifiers)"
        ));
    }
    if let Ok(busid) = field("fpu_busid")
        && busid != id & 0x7F
    {
        return Err(format!(
            "fpu_busid={busid} does not match can_identifier={id}"
        ));
    }
    Ok(Some(Entry {
        ns,
        file: 0,
        line,
        gateway: GatewayOf::Named(gateway as usize),
        bus: bus as u8,
        id: id as u16,
        payload: data,
        from: Direction::FromFpu,
        notes: Vec::new(),
        interface: None,
    }))
}

/// Reads a TX, RX or control log (or a concatenation); the error names the line.
pub fn read(text: &str) -> Result<Vec<Entry>, (usize, String)> {
    let mut out = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let l = raw.trim();
        if l.is_empty() {
            continue;
        }
        let got = if l.starts_with("RX:") {
            rx(line, l)
        } else if let Some((t, rest)) = l.split_once(" : ").or_else(|| l.split_once(": "))
            && time(t.trim()).is_ok()
        {
            let ns = time(t.trim()).map_err(|e| (line, e))?;
            if rest.trim_start().starts_with("TX:") {
                tx(ns, line, rest)
            } else {
                Ok(None)
            }
        } else {
            Err(format!(
                "not a line of the driver's trace logs (`TIME : TX: …`, `RX: TIME: dispatching response: …` or `TIME : text`): `{}`",
                shorten(l)
            ))
        };
        match got {
            Ok(Some(e)) => out.push(e),
            Ok(None) => {}
            Err(e) => return Err((line, e)),
        }
    }
    Ok(out)
}

fn shorten(s: &str) -> String {
    if s.chars().count() > 60 {
        format!("{}…", s.chars().take(60).collect::<String>())
    } else {
        s.to_string()
    }
}
