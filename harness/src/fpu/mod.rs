//! `fps fpu`: one command to one FPU (or a broadcast to a bus) through any gateway, and
//! every reply decoded — for firmware developers. No driver-side checks: the FPU decides.

pub mod place; // `--db`: the serial number answering as FPU N is the one the database knows there
pub mod population; // without `--db`: each gateway holds as many FPUs as the layout puts there

use controller::driver::{Event, GridDriver};
use fpu_firmware::wire::{
    DatumFlags, Direction, ErrorCode, FpuState, MAX_STEPS_PER_SEGMENT, Reply, ReplyBody, Request,
    SegmentFlags, SegmentWord, TICKS_PER_SEGMENT_RANGE, WaveformError,
};

/// The commands by name, with their arguments.
pub const USAGE: &str = "ping | reset | version | serial | write-serial SN | lock | unlock | \
enable-move | datum [cw|acw|auto] [both|alpha|beta] [no-timeout] | \
segment ALPHA BETA [first] [last] [confirm] | execute | abort | reverse | repeat | \
free-beta cw|acw | free-alpha cw|acw | protect-beta | protect-alpha | \
reset-steps ALPHA BETA | ustep 1|2|4|8 | ticks N | steps MIN MAX | register ADDR | integrity";

fn num<T: std::str::FromStr>(w: &[&str], k: usize, what: &str) -> Result<T, String> {
    let s = w.get(k).ok_or_else(|| format!("`{}` needs {what}", w[0]))?;
    s.parse()
        .map_err(|_| format!("`{}`: {what} `{s}` is not a number", w[0]))
}

fn direction(w: &[&str]) -> Result<Direction, String> {
    match w.get(1).copied() {
        Some("cw") => Ok(Direction::Clockwise),
        Some("acw") => Ok(Direction::AntiClockwise),
        other => Err(format!("`{}` needs cw or acw, not {other:?}", w[0])),
    }
}

/// Checks that after the command and its `positional` arguments only words of `flags`
/// follow, each at most once, and at most one of each group in `exclusive`: a misspelt or
/// extra word is refused rather than ignored (it used to be dropped and the command sent).
fn only(
    w: &[&str],
    positional: usize,
    flags: &[&str],
    exclusive: &[&[&str]],
) -> Result<(), String> {
    let rest = w.get(1 + positional..).unwrap_or(&[]);
    for (k, word) in rest.iter().enumerate() {
        if !flags.contains(word) {
            return Err(if flags.is_empty() {
                format!(
                    "`{}` takes {positional} arguments; unexpected `{word}`; nothing sent",
                    w[0]
                )
            } else {
                format!(
                    "`{}`: unknown word `{word}` (allowed: {}); nothing sent",
                    w[0],
                    flags.join(", ")
                )
            });
        }
        if rest[..k].contains(word) {
            return Err(format!("`{}`: `{word}` given twice; nothing sent", w[0]));
        }
    }
    for group in exclusive {
        let given: Vec<&str> = rest.iter().copied().filter(|x| group.contains(x)).collect();
        if given.len() > 1 {
            return Err(format!(
                "`{}`: {} contradict each other; nothing sent",
                w[0],
                given.join(" and ")
            ));
        }
    }
    Ok(())
}

/// Parses a command line like `datum acw beta` into a request. Unknown or extra words are
/// refused.
pub fn parse(words: &[String]) -> Result<Request, String> {
    let w: Vec<&str> = words.iter().map(String::as_str).collect();
    let Some(&name) = w.first() else {
        return Err(format!("no command; one of: {USAGE}"));
    };
    let (positional, flags, exclusive): (usize, &[&str], &[&[&str]]) = match name {
        "write-serial" | "free-beta" | "free-alpha" | "ustep" | "ticks" | "register" => {
            (1, &[], &[])
        }
        "reset-steps" | "steps" => (2, &[], &[]),
        "datum" => (
            0,
            &["cw", "acw", "auto", "both", "alpha", "beta", "no-timeout"],
            &[&["cw", "acw", "auto"], &["both", "alpha", "beta"]],
        ),
        "segment" => (2, &["first", "last", "confirm"], &[]),
        _ => (0, &[], &[]),
    };
    let flag = |f: &str| w[1..].contains(&f);
    let request = match name {
        "ping" => Request::PingFpu,
        "reset" => Request::ResetFpu,
        "version" => Request::GetFirmwareVersion,
        "serial" => Request::ReadSerialNumber,
        "write-serial" => {
            let s = w.get(1).ok_or("`write-serial` needs a serial number")?;
            if s.is_empty() || s.len() > 6 || !s.bytes().all(|b| (32..=126).contains(&b)) {
                return Err(format!(
                    "serial number `{s}`: 1 to 6 printable ASCII characters"
                ));
            }
            let mut b = [0u8; 6];
            b[..s.len()].copy_from_slice(s.as_bytes());
            Request::WriteSerialNumber(b)
        }
        "lock" => Request::LockUnit,
        "unlock" => Request::UnlockUnit,
        "enable-move" => Request::EnableMove,
        "datum" => Request::FindDatum(DatumFlags {
            skip_alpha: flag("beta"),
            skip_beta: flag("alpha"),
            auto: flag("auto"),
            beta_anticlockwise: flag("acw"),
            no_timeout: flag("no-timeout"),
        }),
        "segment" => {
            let (a, b): (i32, i32) = (num(&w, 1, "alpha steps")?, num(&w, 2, "beta steps")?);
            let word = |v: i32| {
                SegmentWord::from_steps(v, 62)
                    .ok_or_else(|| format!("{v} steps do not fit a segment (|steps| < 16384)"))
            };
            Request::ConfigMotion {
                flags: SegmentFlags {
                    first: flag("first"),
                    last: flag("last"),
                    confirm: flag("confirm"),
                },
                alpha: word(a)?,
                beta: word(b)?,
            }
        }
        "execute" => Request::ExecuteMotion,
        "abort" => Request::AbortMotion,
        "reverse" => Request::ReverseMotion,
        "repeat" => Request::RepeatMotion,
        "free-beta" => Request::FreeBetaCollision(direction(&w)?),
        "free-alpha" => Request::FreeAlphaLimitBreach(direction(&w)?),
        "protect-beta" => Request::EnableBetaCollisionProtection,
        "protect-alpha" => Request::EnableAlphaLimitProtection,
        "reset-steps" => Request::ResetStepCounter {
            alpha: num(&w, 1, "alpha count")?,
            beta: num(&w, 2, "beta count")?,
        },
        "ustep" => match num::<u8>(&w, 1, "level")? {
            l @ (1 | 2 | 4 | 8) => Request::SetUstepLevel(l),
            l => return Err(format!("microstep level {l}: 1, 2, 4 or 8")),
        },
        "ticks" => {
            let t: u32 = num(&w, 1, "ticks")?;
            let (lo, hi) = TICKS_PER_SEGMENT_RANGE;
            if !(lo..=hi).contains(&t) {
                return Err(format!("ticks per segment {t}: {lo}..={hi}"));
            }
            Request::SetTicksPerSegment(t)
        }
        "steps" => {
            let (min, max): (u16, u16) = (num(&w, 1, "minimum")?, num(&w, 2, "maximum")?);
            if min == 0 || min > max || max > MAX_STEPS_PER_SEGMENT {
                return Err(format!(
                    "steps per segment {min}..{max}: need 1 ≤ min ≤ max ≤ {MAX_STEPS_PER_SEGMENT}"
                ));
            }
            Request::SetStepsPerSegment { min, max }
        }
        "register" => {
            let s = w.get(1).ok_or("`register` needs an address")?;
            let address = match s.strip_prefix("0x") {
                Some(h) => u16::from_str_radix(h, 16),
                None => s.parse(),
            }
            .map_err(|_| format!("register address `{s}` is not a number"))?;
            Request::ReadRegister { address }
        }
        "integrity" => Request::CheckIntegrity,
        other => return Err(format!("unknown command `{other}`; one of: {USAGE}")),
    };
    only(&w, positional, flags, exclusive)?;
    Ok(request)
}

/// How a reply's values are named: as `fps fpu` has always printed them (`AtDatum`,
/// `Collision`), or by the spec's names as the Wireshark dissector prints them
/// (`AT_DATUM`, `WARN_COLLISION_DETECTED`; `fps trace`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Names {
    /// Rust's names.
    Rust,
    /// The spec's names.
    Spec,
}

/// The spec's name of an error code (spec §4.6), as the dissector prints it.
pub fn error_name(e: ErrorCode) -> &'static str {
    const NAMES: [&str; 16] = [
        "OK",
        "WARN_COLLISION_DETECTED",
        "WARN_LIMIT_SWITCH_BREACH",
        "ERR_INVALID_COMMAND",
        "NOTIFY_COMMAND_IGNORED",
        "ERR_WAVEFORM_NOT_READY",
        "WAVEFORM_REJECTED",
        "WARN_STEP_TIMING_ERROR",
        "ERR_INVALID_PARAMETER",
        "ERR_DATUM_TIME_OUT",
        "NOTIFY_DATUM_ALPHA_ONLY",
        "NOTIFY_DATUM_BETA_ONLY",
        "ERR_AUTO_DATUM_UNINITIALIZED",
        "ERR_DATUM_ON_LIMIT_SWITCH",
        "ERR_CAN_OVERFLOW_HW",
        "ERR_CAN_OVERFLOW_SW",
    ];
    NAMES[e.get() as usize & 0xF]
}

/// The spec's name of a CONFIG_MOTION waveform error, as the dissector prints it.
pub fn waveform_error_name(w: WaveformError) -> &'static str {
    match w {
        WaveformError::Ok => "OK",
        WaveformError::TooBig => "TOO_BIG",
        WaveformError::Sequence => "SEQUENCE",
        WaveformError::BadValue => "BADVALUE",
        WaveformError::Undefined => "UNDEFINED",
    }
}

/// One line per reply.
pub fn describe(fpu: usize, r: &Reply) -> String {
    describe_as(fpu, r, Names::Rust)
}

/// One line per reply, its values named by `names`.
pub fn describe_as(fpu: usize, r: &Reply, names: Names) -> String {
    let spec = names == Names::Spec;
    let state = |s: FpuState| {
        if spec {
            fps_app::report::words::state(s)
        } else {
            format!("{s:?}")
        }
    };
    let error = |e: ErrorCode| {
        if spec {
            error_name(e).to_string()
        } else {
            format!("{e:?}")
        }
    };
    let what = match (r.command(), r.message()) {
        (Some(c), _) => format!("{c:?}"),
        (_, Some(m)) => format!("{m:?}"),
        _ => format!("code {}", r.code),
    };
    let body = match r.body {
        ReplyBody::Standard {
            state: s,
            error: e,
            alpha,
            beta,
        } => format!(
            "state {}, error {}, counts alpha {alpha} beta {beta}",
            state(s),
            error(e)
        ),
        ReplyBody::ConfigMotion {
            state: s,
            error: e,
            segments,
            waveform_error,
        } => format!(
            "state {}, error {}, {segments} segments stored, waveform {}",
            state(s),
            error(e),
            if spec {
                waveform_error_name(waveform_error).to_string()
            } else {
                format!("{waveform_error:?}")
            }
        ),
        ReplyBody::Register {
            state: s,
            error: e,
            address,
            value,
        } => format!(
            "state {}, error {}, register {address:#06x} = {value:#04x}",
            state(s),
            error(e)
        ),
        ReplyBody::Integrity {
            state: s,
            error: e,
            crc32,
        } => format!(
            "state {}, error {}, CRC32 {crc32:#010x}",
            state(s),
            error(e)
        ),
        ReplyBody::Datum {
            state: s,
            error: e,
            alpha_deviation,
            beta_deviation,
        } => format!(
            "state {}, error {}, datum deviations alpha {alpha_deviation} beta {beta_deviation}",
            state(s),
            error(e)
        ),
        ReplyBody::FirmwareVersion {
            major,
            minor,
            patch,
            date,
        } => {
            format!(
                "firmware {major}.{minor}.{patch}, built 20{:02}-{:02}-{:02}",
                date.year, date.month, date.day
            )
        }
        ReplyBody::SerialNumber(s) => {
            let end = s.iter().position(|&b| b == 0).unwrap_or(6);
            format!("serial number {:?}", String::from_utf8_lossy(&s[..end]))
        }
    };
    format!(
        "FPU {fpu}: {what} (seq {}): {body}; status {:#06x}",
        r.seq,
        r.status.bits()
    )
}

/// What [`send`] saw.
#[derive(Debug, Clone, Default)]
pub struct Sent {
    /// One line per reply, message, time-out or driver error.
    pub lines: Vec<String>,
    /// Replies received (from the FPU, or from any FPU of the bus).
    pub replies: usize,
    /// The driver's error while waiting, if any (a lost connection).
    pub error: Option<String>,
}

impl Sent {
    /// Whether the command was answered and nothing went wrong on the way: `fps fpu`
    /// exits non-zero otherwise.
    pub fn answered(&self) -> bool {
        self.replies > 0 && self.error.is_none()
    }
}

/// Sends `request` to `fpu`, or to every FPU of `(gateway, bus)`, and returns every reply
/// and message until nothing is pending (motions and datum searches included).
pub async fn send(d: &mut GridDriver, to: Target, request: Request) -> Result<Sent, String> {
    d.core.events.clear();
    match to {
        Target::Fpu(f) => {
            d.select(&[f]).map_err(|e| e.to_string())?;
            d.core.send(f, request);
        }
        Target::Bus(g, b) => {
            if !d.core.buses().contains(&(g, b)) {
                return Err(format!("gateway {g} bus {b} has no FPUs"));
            }
            d.core.broadcast(g, b, request);
        }
    }
    let settled = d.settle_events().await;
    let mut lines: Vec<String> = d
        .core
        .events
        .iter()
        .map(|e| match e {
            Event::Reply { fpu, reply } => describe(*fpu, reply),
            Event::Timeout { fpu, code } => format!("FPU {fpu}: no reply to {code:?} in time"),
            Event::Unexpected { gateway, raw } => {
                format!("gateway {gateway}: unexpected message {raw:02x?}")
            }
        })
        .collect();
    let replies = d
        .core
        .events
        .iter()
        .filter(|e| match (e, to) {
            (Event::Reply { fpu, .. }, Target::Fpu(f)) => *fpu == f,
            (Event::Reply { .. }, Target::Bus(..)) => true,
            _ => false,
        })
        .count();
    let error = settled.err().map(|e| e.to_string());
    if let Some(e) = &error {
        lines.push(format!("driver: {e}"));
    }
    Ok(Sent {
        lines,
        replies,
        error,
    })
}

/// Where `fps fpu` sends.
#[derive(Debug, Clone, Copy)]
pub enum Target {
    /// One FPU (driver id).
    Fpu(usize),
    /// A CAN broadcast to one bus of one gateway.
    Bus(usize, u8),
}

#[cfg(test)]
mod tests {
    use fpu_firmware::wire::{FirmwareDate, Reply, ReplyBody, StatusWord};

    #[test]
    fn a_firmware_date_reads_as_a_date() {
        let r = Reply {
            seq: 1,
            code: fpu_firmware::wire::Code::GetFirmwareVersion.get(),
            status: StatusWord::default(),
            body: ReplyBody::FirmwareVersion {
                major: 2,
                minor: 1,
                patch: 0,
                date: FirmwareDate {
                    year: 26,
                    month: 3,
                    day: 9,
                },
            },
        };
        let s = super::describe(4, &r);
        assert!(s.contains("firmware 2.1.0, built 2026-03-09"), "{s}");
    }
}
