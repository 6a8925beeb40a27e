//! The metrology camera's network protocol: UTF-8 text lines ending in `\n`.
//!
//! On connecting, the server greets with one line:
//!
//! ```text
//! MOONS-METROLOGY 1 FPUS <n>
//! ```
//!
//! (protocol version 1, `n` FPUs in driver order). The client then sends requests, one
//! a line, each at most [`MAX_LINE`] bytes:
//!
//! * `MEASURE` — one exposure. The reply is `FPUS <n>`, then one line per FPU in driver
//!   order, `<id> <fibre x> <fibre y> <target x> <target y>` in mm of the layout frame
//!   (`<id> <fibre x> <fibre y> -` when the beta-arm target was not seen, `<id> -` when
//!   the fibre was not seen either), then `END`.
//! * `QUIT` — the server closes the connection.
//!
//! Anything else is answered with one line `ERR <why>` and the connection stays usable;
//! a line longer than [`MAX_LINE`] is answered with `ERR` and the connection closed
//! (there is no telling where the next request starts). Requests are case-sensitive and
//! take no arguments.

use super::Sighting;
use crate::geometry::Point;

/// Protocol version this crate speaks.
pub const VERSION: u32 = 1;
/// Longest request line accepted (bytes, without the newline).
pub const MAX_LINE: usize = 256;

/// A client's request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Request {
    /// One exposure of every FPU.
    Measure,
    /// Close the connection.
    Quit,
}

/// Reads one request line (without its newline); `Err` is the text of the `ERR` reply.
pub fn parse_request(line: &[u8]) -> Result<Request, String> {
    if line.len() > MAX_LINE {
        return Err(format!(
            "request of {} bytes, longer than {MAX_LINE}",
            line.len()
        ));
    }
    let text = std::str::from_utf8(line)
        .map_err(|_| "request is not UTF-8 text".to_string())?
        .trim_end_matches('\r');
    match text.trim() {
        "MEASURE" => Ok(Request::Measure),
        "QUIT" => Ok(Request::Quit),
        "" => Err("empty request: expected MEASURE or QUIT".into()),
        other => {
            let shown: String = other.chars().take(40).collect();
            Err(format!(
                "unknown request `{shown}`: expected MEASURE or QUIT"
            ))
        }
    }
}

/// The server's greeting line (with its newline).
pub fn greeting(fpus: usize) -> String {
    format!("MOONS-METROLOGY {VERSION} FPUS {fpus}\n")
}

/// Reads the greeting: the number of FPUs the camera sees.
pub fn parse_greeting(line: &str) -> Result<usize, String> {
    let words: Vec<&str> = line.split_whitespace().collect();
    match words.as_slice() {
        ["MOONS-METROLOGY", v, "FPUS", n] => {
            let v: u32 = v
                .parse()
                .map_err(|_| format!("greeting `{}`: version `{v}`", line.trim()))?;
            if v != VERSION {
                return Err(format!(
                    "the camera speaks protocol version {v}, this controller {VERSION}"
                ));
            }
            n.parse()
                .map_err(|_| format!("greeting `{}`: FPU count `{n}`", line.trim()))
        }
        _ => Err(format!(
            "`{}` is not a metrology camera's greeting (expected `MOONS-METROLOGY {VERSION} FPUS n`): is this the camera's port?",
            line.trim().chars().take(60).collect::<String>()
        )),
    }
}

/// The error reply (with its newline).
pub fn error_line(why: &str) -> String {
    format!("ERR {}\n", why.replace('\n', " "))
}

/// A whole `MEASURE` reply: header, one line per FPU, `END`.
pub fn encode_measurement(seen: &[Option<Sighting>]) -> String {
    use std::fmt::Write;
    let mut out = format!("FPUS {}\n", seen.len());
    for (id, s) in seen.iter().enumerate() {
        let _ = match s {
            None => writeln!(out, "{id} -"),
            Some(Sighting {
                fibre,
                target: None,
            }) => writeln!(out, "{id} {:.6} {:.6} -", fibre.x, fibre.y),
            Some(Sighting {
                fibre,
                target: Some(t),
            }) => writeln!(
                out,
                "{id} {:.6} {:.6} {:.6} {:.6}",
                fibre.x, fibre.y, t.x, t.y
            ),
        };
    }
    out.push_str("END\n");
    out
}

/// Reads a reply's first line: the number of FPU lines that follow, or the server's
/// error.
pub fn parse_header(line: &str) -> Result<usize, String> {
    let line = line.trim();
    if let Some(why) = line.strip_prefix("ERR") {
        return Err(format!("the camera refused: {}", why.trim()));
    }
    line.strip_prefix("FPUS ")
        .and_then(|n| n.trim().parse().ok())
        .ok_or_else(|| format!("reply `{line}`: expected `FPUS n` or `ERR why`"))
}

/// Reads the line of FPU `id` (they come in driver order).
pub fn parse_sighting(line: &str, id: usize) -> Result<Option<Sighting>, String> {
    let words: Vec<&str> = line.split_whitespace().collect();
    let bad = |why: &str| format!("line `{}` of FPU {id}: {why}", line.trim());
    let (first, rest) = words
        .split_first()
        .ok_or_else(|| bad("empty, expected the FPU's id"))?;
    if first.parse::<usize>().ok() != Some(id) {
        return Err(bad("not this FPU's id (lines come in driver order)"));
    }
    let num = |w: &str| -> Result<f64, String> {
        w.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| bad(&format!("`{w}` is not a finite number (mm)")))
    };
    match rest {
        ["-"] => Ok(None),
        [x, y, "-"] => Ok(Some(Sighting {
            fibre: Point::new(num(x)?, num(y)?),
            target: None,
        })),
        [x, y, tx, ty] => Ok(Some(Sighting {
            fibre: Point::new(num(x)?, num(y)?),
            target: Some(Point::new(num(tx)?, num(ty)?)),
        })),
        _ => Err(bad("expected `id x y tx ty`, `id x y -` or `id -`")),
    }
}

/// Whether a line is the reply's last.
pub fn is_end(line: &str) -> bool {
    line.trim() == "END"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_measurement_reads_back_as_it_was_written() {
        let seen = vec![
            Some(Sighting {
                fibre: Point::new(1.25, -3.5),
                target: Some(Point::new(0.5, 2.0)),
            }),
            Some(Sighting {
                fibre: Point::new(-7.0, 8.0),
                target: None,
            }),
            None,
        ];
        let text = encode_measurement(&seen);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(parse_header(lines[0]), Ok(3));
        for (id, s) in seen.iter().enumerate() {
            assert_eq!(parse_sighting(lines[1 + id], id).as_ref(), Ok(s));
        }
        assert!(is_end(lines[4]));
        assert_eq!(parse_greeting(&greeting(17)), Ok(17));
    }

    #[test]
    fn bad_requests_and_lines_are_named() {
        assert_eq!(parse_request(b"MEASURE"), Ok(Request::Measure));
        assert_eq!(parse_request(b"MEASURE\r"), Ok(Request::Measure));
        assert!(parse_request(b"measure").unwrap_err().contains("`measure`"));
        assert!(parse_request(b"").unwrap_err().contains("empty"));
        assert!(parse_request(&[0xff, 0xfe]).unwrap_err().contains("UTF-8"));
        assert!(
            parse_request(&[b'A'; 300])
                .unwrap_err()
                .contains("300 bytes")
        );
        assert!(parse_header("ERR busy").unwrap_err().contains("busy"));
        assert!(
            parse_sighting("4 1 2 3 4", 3)
                .unwrap_err()
                .contains("FPU 3")
        );
        assert!(
            parse_sighting("3 1 nan 3 4", 3)
                .unwrap_err()
                .contains("`nan`")
        );
        assert!(
            parse_sighting("3 1 2 3", 3)
                .unwrap_err()
                .contains("expected")
        );
        assert!(
            parse_greeting("\u{0}\u{1}garbage")
                .unwrap_err()
                .contains("camera's port")
        );
        assert!(
            parse_greeting("MOONS-METROLOGY 2 FPUS 3")
                .unwrap_err()
                .contains("version 2")
        );
    }
}
