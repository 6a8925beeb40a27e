//! Object catalogues as astronomers keep them: CSV with a header naming the columns.
//!
//! Required columns: `id`, either `x_mm,y_mm` (focal plane) or `ra_deg,dec_deg` (sky), and
//! `priority` (a whole number, 1 = highest). Optional: `kind` (`science`, the default, or
//! `sky`: a position known to be empty, offered to sky fibres). Other columns are ignored,
//! in any order. Blank lines and lines starting with `#` are skipped; a byte-order mark at
//! the start (Excel's "CSV UTF-8") is dropped; fields may be double-quoted.
//!
//! A catalogue that cannot be read as meant is refused with the file, line and column
//! (missing columns, a coordinate that is not a finite number, a duplicate id, an unknown
//! kind); positions are judged later, against the plate, where an object off it is a
//! counted drop rather than an error (a catalogue is often cut wider than a field).

use std::collections::HashSet;
use std::path::Path;

/// What an object is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Kind {
    /// A science object.
    Science,
    /// An empty sky position.
    Sky,
}

/// Where an object is, as the catalogue gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Position {
    /// Focal-plane position (mm).
    Plate {
        /// x (mm).
        x_mm: f64,
        /// y (mm).
        y_mm: f64,
    },
    /// Sky position (deg).
    Sky {
        /// Right ascension (deg).
        ra_deg: f64,
        /// Declination (deg).
        dec_deg: f64,
    },
}

/// One catalogue row.
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    /// The catalogue's id.
    pub id: String,
    /// Where it is.
    pub position: Position,
    /// Priority (1 = highest).
    pub priority: u32,
    /// What it is for.
    pub kind: Kind,
    /// Line in the file (1-based; 0 for objects built in code).
    pub line: usize,
}

/// A catalogue that cannot be used: file, line (0: the whole file), column and why.
#[derive(Debug, Clone, PartialEq)]
pub struct CatalogueError {
    /// The file.
    pub file: String,
    /// 1-based line, 0 when not line-specific.
    pub line: usize,
    /// The column concerned, when there is one.
    pub column: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for CatalogueError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.file)?;
        if self.line > 0 {
            write!(f, ":{}", self.line)?;
        }
        if let Some(c) = &self.column {
            write!(f, ": column `{c}`")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for CatalogueError {}

/// Reads a CSV catalogue.
pub fn read(path: &Path) -> Result<Vec<Object>, CatalogueError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| CatalogueError {
        file: file.clone(),
        line: 0,
        column: None,
        message: format!("cannot read: {e}"),
    })?;
    parse(&file, &text)
}

/// Parses CSV text (`file` names it in errors).
pub fn parse(file: &str, text: &str) -> Result<Vec<Object>, CatalogueError> {
    let text = focal_plane::text::strip_bom(text);
    let err = |line: usize, column: Option<&str>, message: String| CatalogueError {
        file: file.to_string(),
        line,
        column: column.map(str::to_string),
        message,
    };
    let mut rows = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')))
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let Some((header_line, header)) = rows.next() else {
        return Err(err(0, None, "empty: no header line".into()));
    };
    let names: Vec<String> = split(header).iter().map(|s| s.to_lowercase()).collect();
    let col = |name: &str| names.iter().position(|n| n == name);
    let need = |name: &str| {
        col(name).ok_or_else(|| {
            err(
                header_line,
                Some(name),
                format!(
                    "missing from the header (it has: {}); the header must name id, x_mm,y_mm or ra_deg,dec_deg, priority and optionally kind",
                    names.join(",")
                ),
            )
        })
    };
    let id = need("id")?;
    let coords = match (
        col("x_mm").zip(col("y_mm")),
        col("ra_deg").zip(col("dec_deg")),
    ) {
        (Some(_), Some(_)) => {
            return Err(err(
                header_line,
                None,
                "both x_mm,y_mm and ra_deg,dec_deg: give one pair of coordinates".into(),
            ));
        }
        (Some((x, y)), None) => (x, y, false),
        (None, Some((r, d))) => (r, d, true),
        (None, None) if col("ra_deg").is_some() || col("dec_deg").is_some() => {
            (need("ra_deg")?, need("dec_deg")?, true)
        }
        (None, None) => (need("x_mm")?, need("y_mm")?, false),
    };
    let priority = need("priority")?;
    let kind = col("kind");
    let (cx, cy, sky) = coords;
    let (nx, ny) = if sky {
        ("ra_deg", "dec_deg")
    } else {
        ("x_mm", "y_mm")
    };
    let mut seen = HashSet::new();
    let mut out = Vec::new();
    for (line, raw) in rows {
        let f = split(raw);
        if f.len() != names.len() {
            return Err(err(
                line,
                None,
                format!("{} fields where the header has {}", f.len(), names.len()),
            ));
        }
        let number = |c: usize, name: &str| {
            f[c].parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    err(
                        line,
                        Some(name),
                        format!("`{}` is not a finite number", f[c]),
                    )
                })
        };
        let (a, b) = (number(cx, nx)?, number(cy, ny)?);
        let oid = f[id].to_string();
        if oid.is_empty() {
            return Err(err(line, Some("id"), "empty id".into()));
        }
        if !seen.insert(oid.clone()) {
            return Err(err(line, Some("id"), format!("duplicate id `{oid}`")));
        }
        let p = f[priority]
            .parse::<u32>()
            .ok()
            .filter(|&p| p >= 1)
            .ok_or_else(|| {
                err(
                    line,
                    Some("priority"),
                    format!(
                        "`{}` is not a whole number from 1 (highest) up",
                        f[priority]
                    ),
                )
            })?;
        let k = match kind.map(|c| f[c].to_lowercase()) {
            None => Kind::Science,
            Some(s) if s == "science" || s.is_empty() => Kind::Science,
            Some(s) if s == "sky" => Kind::Sky,
            Some(s) => {
                return Err(err(
                    line,
                    Some("kind"),
                    format!("`{s}`: expected science or sky"),
                ));
            }
        };
        if sky && !(-90.0..=90.0).contains(&b) {
            return Err(err(
                line,
                Some("dec_deg"),
                format!("{b} is not within −90..90°"),
            ));
        }
        let position = if sky {
            Position::Sky {
                ra_deg: a,
                dec_deg: b,
            }
        } else {
            Position::Plate { x_mm: a, y_mm: b }
        };
        out.push(Object {
            id: oid,
            position,
            priority: p,
            kind: k,
            line,
        });
    }
    Ok(out)
}

/// Splits one CSV line; a field in double quotes may hold commas (`""` is a quote).
fn split(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(std::mem::take(&mut cur).trim().to_string()),
            c => cur.push(c),
        }
    }
    out.push(cur.trim().to_string());
    out
}

/// Writes a catalogue with focal-plane coordinates (the benchmark's generated ones).
pub fn to_csv(objects: &[(String, f64, f64, u32, Kind)]) -> String {
    let mut s = String::from("id,x_mm,y_mm,priority,kind\n");
    for (id, x, y, p, k) in objects {
        let kind = match k {
            Kind::Science => "science",
            Kind::Sky => "sky",
        };
        s.push_str(&format!("{id},{x:.4},{y:.4},{p},{kind}\n"));
    }
    s
}
