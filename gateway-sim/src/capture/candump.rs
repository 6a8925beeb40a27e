//! The `candump -l` log format: one frame a line, `(seconds.micros) interface id#data`,
//! e.g. `(1700000000.123456) gw0-can3 301#0107` — what SocketCAN users replay with
//! `canplayer` and read with `log2asc`.
//!
//! Frames a fault lost are left out (nobody on the bus received them, so a real candump
//! would not show them either); corrupted frames appear as received.

use std::io::Write;

use fpu_firmware::wire::CanFrame;

use super::sink::{Captured, Fate, FrameSink, bus_name};

/// Writes captured frames as a candump log.
pub struct CandumpWriter<W: Write + Send> {
    out: W,
    epoch_ns: u64,
    error: Option<std::io::Error>,
}

impl<W: Write + Send> CandumpWriter<W> {
    /// A log on `out`, times `epoch_ns` + the simulation clock.
    pub fn new(out: W, epoch_ns: u64) -> Self {
        CandumpWriter {
            out,
            epoch_ns,
            error: None,
        }
    }
}

/// One candump line (no newline) for a frame at `ns` since the Unix epoch.
pub fn line(ns: u64, interface: &str, frame: &CanFrame) -> String {
    let data: String = frame.payload().iter().map(|b| format!("{b:02X}")).collect();
    format!(
        "({}.{:06}) {interface} {:03X}#{data}",
        ns / 1_000_000_000,
        (ns % 1_000_000_000) / 1000,
        frame.raw_id()
    )
}

/// One frame read back from a candump line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Line {
    /// Nanoseconds since the Unix epoch (to the microsecond).
    pub ns: u64,
    /// Interface name.
    pub interface: String,
    /// The frame.
    pub frame: CanFrame,
}

/// Reads one candump line; the error says what is wrong with it.
pub fn parse_line(text: &str) -> Result<Line, String> {
    let text = text.trim();
    let rest = text
        .strip_prefix('(')
        .ok_or("not a candump -l line: it starts with `(seconds.micros)`")?;
    let (time, rest) = rest.split_once(')').ok_or("the time has no closing `)`")?;
    let (secs, micros) = time
        .split_once('.')
        .ok_or_else(|| format!("time `{time}` is not seconds.micros"))?;
    let secs: u64 = secs
        .parse()
        .map_err(|_| format!("seconds `{secs}` are not a whole number"))?;
    if micros.len() != 6 || !micros.bytes().all(|b| b.is_ascii_digit()) {
        return Err(format!("`{micros}` is not six digits of microseconds"));
    }
    let micros: u64 = micros.parse().map_err(|_| "bad microseconds")?;
    let mut words = rest.split_whitespace();
    let interface = words.next().ok_or("no interface name")?.to_string();
    let frame_text = words.next().ok_or("no frame (id#data)")?;
    // candump may end a line with the direction (` R` received, ` T` sent); anything
    // else after the frame is not part of the format.
    let rest: Vec<&str> = words.collect();
    if !matches!(rest.as_slice(), [] | ["R" | "T"]) {
        return Err(format!(
            "`{}` after the frame: a line ends with id#data (or a direction R or T)",
            rest.join(" ")
        ));
    }
    let (id, data) = frame_text
        .split_once('#')
        .ok_or_else(|| format!("frame `{frame_text}` is not id#data"))?;
    if id.len() != 3 {
        return Err(format!(
            "identifier `{id}`: only standard (3-digit) identifiers are MOONS frames"
        ));
    }
    let id = u16::from_str_radix(id, 16)
        .ok()
        .filter(|&i| i <= 0x7FF)
        .ok_or_else(|| format!("identifier `{id}` is not 11-bit hex"))?;
    if data.len() % 2 != 0 || data.len() > 16 {
        return Err(format!("data `{data}` is not 0..8 hex bytes"));
    }
    let bytes: Vec<u8> = (0..data.len() / 2)
        .map(|i| u8::from_str_radix(&data[2 * i..2 * i + 2], 16))
        .collect::<Result<_, _>>()
        .map_err(|_| format!("data `{data}` is not hex"))?;
    let frame = CanFrame::from_parts(id, &bytes).ok_or("frame does not fit")?;
    let ns = secs
        .checked_mul(1_000_000_000)
        .and_then(|s| s.checked_add(micros * 1000))
        .ok_or_else(|| format!("time `{time}` is too large"))?;
    Ok(Line {
        ns,
        interface,
        frame,
    })
}

impl<W: Write + Send> FrameSink for CandumpWriter<W> {
    fn frame(&mut self, f: &Captured) {
        if self.error.is_some() || f.fate == Fate::Lost {
            return;
        }
        let ns = self.epoch_ns + f.at * 100;
        if let Err(e) = writeln!(self.out, "{}", line(ns, &bus_name(f.bus), &f.frame)) {
            self.error = Some(e);
        }
    }
    fn finish(&mut self) -> std::io::Result<()> {
        match self.error.take() {
            Some(e) => Err(e),
            None => self.out.flush(),
        }
    }
}
