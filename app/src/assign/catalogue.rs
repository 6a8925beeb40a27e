//! Object catalogues as astronomers keep them: CSV with a header naming the columns, or
//! a FITS binary table with the same columns ([`fits`]).
//!
//! Required columns: `id`, either `x_mm,y_mm` (focal plane) or `ra_deg,dec_deg` (sky), and
//! `priority` (a whole number, 1 = highest). Optional: `kind` (`science`, the default, or
//! `sky`: a position known to be empty, offered to sky fibres). Other columns are ignored,
//! in any order. Blank lines and lines starting with `#` are skipped; a byte-order mark at
//! the start (Excel's "CSV UTF-8") is dropped; fields may be double-quoted.
//!
//! A catalogue that cannot be read as meant is refused with the file, line (or row) and column
//! (missing columns, a coordinate that is not a finite number, a duplicate id, an unknown
//! kind); positions are judged later, against the plate, where an object off it is a
//! counted drop rather than an error (a catalogue is often cut wider than a field).

pub mod fits; // FITS binary tables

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

impl Object {
    /// Whether the object is given in RA/Dec (and so needs a field centre).
    pub fn is_sky_position(&self) -> bool {
        matches!(self.position, Position::Sky { .. })
    }
}

/// A catalogue that cannot be used: file, line or row, column and why.
#[derive(Debug, Clone, PartialEq)]
pub struct CatalogueError {
    /// The file (or, for a table given in code, what it is: `DataFrame`, …).
    pub file: String,
    /// 1-based line of a text file, 0 when not line-specific.
    pub line: usize,
    /// The row of a table (FITS: from 1, as FITS tools count; a table from Python: from
    /// 0, as its position), when the error is in one.
    pub row: Option<usize>,
    /// The column concerned, when there is one.
    pub column: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl CatalogueError {
    /// An error of the whole file (no line, row or column).
    pub fn file(file: &str, message: String) -> CatalogueError {
        CatalogueError {
            file: file.to_string(),
            line: 0,
            row: None,
            column: None,
            message,
        }
    }
}

impl std::fmt::Display for CatalogueError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.file)?;
        if self.line > 0 {
            write!(f, ":{}", self.line)?;
        }
        if let Some(r) = self.row {
            write!(f, ": row {r}")?;
        }
        if let Some(c) = &self.column {
            write!(f, ": column `{c}`")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for CatalogueError {}

/// Reads a catalogue: a FITS binary table (by the extension `.fits`, `.fit` or `.fts`,
/// or a file that starts as FITS files do, `SIMPLE  =`; see [`fits`]), else CSV.
pub fn read(path: &Path) -> Result<Vec<Object>, CatalogueError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path)
        .map_err(|e| CatalogueError::file(&file, format!("cannot read: {e}")))?;
    if fits::is_fits(path, &bytes) {
        return fits::parse(&file, &bytes);
    }
    let text = String::from_utf8(bytes).map_err(|e| {
        CatalogueError::file(
            &file,
            format!(
                "not UTF-8 text (byte {}): a CSV catalogue is text; a FITS one starts with `SIMPLE  =`",
                e.utf8_error().valid_up_to()
            ),
        )
    })?;
    parse(&file, &text)
}

/// A cell as its source holds it: text (CSV, a FITS character column), a number (a FITS
/// floating-point column, a numpy array) or a whole number (a FITS integer column, kept
/// exact so that 64-bit ids survive).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cell<'a> {
    /// Text, trimmed by the reader.
    Text(&'a str),
    /// A number.
    Number(f64),
    /// A whole number.
    Integer(i128),
}

/// One column of a table, as a reader hands it over.
#[derive(Debug, Clone, PartialEq)]
pub enum Column {
    /// Text cells.
    Text(Vec<String>),
    /// Numbers.
    Number(Vec<f64>),
    /// Whole numbers.
    Integer(Vec<i128>),
}

impl Column {
    /// Cells in the column.
    pub fn len(&self) -> usize {
        match self {
            Column::Text(v) => v.len(),
            Column::Number(v) => v.len(),
            Column::Integer(v) => v.len(),
        }
    }

    /// Whether the column has no cells.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Cell `i`.
    pub fn cell(&self, i: usize) -> Cell<'_> {
        match self {
            Column::Text(v) => Cell::Text(&v[i]),
            Column::Number(v) => Cell::Number(v[i]),
            Column::Integer(v) => Cell::Integer(v[i]),
        }
    }
}

/// Where the columns a catalogue needs are among its column names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    /// `id`.
    pub id: usize,
    /// `x_mm` or `ra_deg`.
    pub a: usize,
    /// `y_mm` or `dec_deg`.
    pub b: usize,
    /// Sky coordinates (`ra_deg,dec_deg`) rather than focal-plane ones.
    pub sky: bool,
    /// `priority`.
    pub priority: usize,
    /// `kind`, if given.
    pub kind: Option<usize>,
}

/// A problem with one place: the column concerned (if any) and why.
pub type Fault = (Option<&'static str>, String);

impl Header {
    /// Finds the columns in `names` (compared in lower case; other columns are ignored).
    pub fn find(names: &[String]) -> Result<Header, Fault> {
        let names: Vec<String> = names.iter().map(|s| s.to_lowercase()).collect();
        let col = |name: &str| names.iter().position(|n| n == name);
        let need = |name: &'static str| {
            col(name).ok_or_else(|| {
                (
                    Some(name),
                    format!(
                        "missing from the header (it has: {}); the header must name id, x_mm,y_mm or ra_deg,dec_deg, priority and optionally kind",
                        names.join(",")
                    ),
                )
            })
        };
        let id = need("id")?;
        let (a, b, sky) = match (
            col("x_mm").zip(col("y_mm")),
            col("ra_deg").zip(col("dec_deg")),
        ) {
            (Some(_), Some(_)) => {
                return Err((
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
        Ok(Header {
            id,
            a,
            b,
            sky,
            priority: need("priority")?,
            kind: col("kind"),
        })
    }

    /// The names of the coordinate columns.
    pub fn coordinates(&self) -> (&'static str, &'static str) {
        if self.sky {
            ("ra_deg", "dec_deg")
        } else {
            ("x_mm", "y_mm")
        }
    }

    /// The indices of the columns used, in the order id, a, b, priority, kind.
    pub fn used(&self) -> Vec<usize> {
        let mut v = vec![self.id, self.a, self.b, self.priority];
        v.extend(self.kind);
        v
    }
}

/// Builds objects from rows of cells with the checks every source shares: finite
/// coordinates, a declination within ±90°, a non-empty id seen once, a whole priority
/// from 1, a kind of `science` (or empty) or `sky`.
pub struct Rows {
    header: Header,
    seen: HashSet<String>,
}

fn shown(c: Cell<'_>) -> String {
    match c {
        Cell::Text(s) => format!("`{s}`"),
        Cell::Number(v) => format!("{v}"),
        Cell::Integer(v) => format!("{v}"),
    }
}

impl Rows {
    /// For the columns of `header`.
    pub fn new(header: Header) -> Rows {
        Rows {
            header,
            seen: HashSet::new(),
        }
    }

    /// The object of one row: `cell(c)` is the row's cell in column `c` (one of
    /// [`Header::used`]); `line` is stored in the object.
    pub fn object<'c>(
        &mut self,
        cell: impl Fn(usize) -> Cell<'c>,
        line: usize,
    ) -> Result<Object, Fault> {
        let h = self.header;
        let (na, nb) = h.coordinates();
        let number = |c: usize, name: &'static str| {
            let v = match cell(c) {
                Cell::Text(s) => s.parse::<f64>().ok(),
                Cell::Number(v) => Some(v),
                Cell::Integer(v) => Some(v as f64),
            };
            v.filter(|v| v.is_finite()).ok_or_else(|| {
                (
                    Some(name),
                    format!("{} is not a finite number", shown(cell(c))),
                )
            })
        };
        let (a, b) = (number(h.a, na)?, number(h.b, nb)?);
        let oid = match cell(h.id) {
            Cell::Text(s) => s.to_string(),
            Cell::Integer(v) => v.to_string(),
            Cell::Number(v) if v.is_finite() && v.fract() == 0.0 && v.abs() < 1e15 => {
                format!("{v:.0}")
            }
            Cell::Number(v) if v.is_finite() => v.to_string(),
            Cell::Number(v) => {
                return Err((Some("id"), format!("{v} is not an id")));
            }
        };
        if oid.is_empty() {
            return Err((Some("id"), "empty id".into()));
        }
        if self.seen.contains(&oid) {
            return Err((Some("id"), format!("duplicate id `{oid}`")));
        }
        let p = match cell(h.priority) {
            Cell::Text(s) => s.parse::<u32>().ok(),
            Cell::Integer(v) => u32::try_from(v).ok(),
            Cell::Number(v) if v.fract() == 0.0 && (0.0..=f64::from(u32::MAX)).contains(&v) => {
                Some(v as u32)
            }
            Cell::Number(_) => None,
        }
        .filter(|&p| p >= 1)
        .ok_or_else(|| {
            (
                Some("priority"),
                format!(
                    "{} is not a whole number from 1 (highest) up",
                    shown(cell(h.priority))
                ),
            )
        })?;
        let kind = match h.kind.map(&cell) {
            None => Kind::Science,
            Some(Cell::Text(s)) => match s.to_lowercase().as_str() {
                "science" | "" => Kind::Science,
                "sky" => Kind::Sky,
                s => {
                    return Err((Some("kind"), format!("`{s}`: expected science or sky")));
                }
            },
            Some(c) => {
                return Err((
                    Some("kind"),
                    format!("{}: expected science or sky", shown(c)),
                ));
            }
        };
        if h.sky && !(-90.0..=90.0).contains(&b) {
            return Err((Some("dec_deg"), format!("{b} is not within −90..90°")));
        }
        let position = if h.sky {
            Position::Sky {
                ra_deg: a,
                dec_deg: b,
            }
        } else {
            Position::Plate { x_mm: a, y_mm: b }
        };
        self.seen.insert(oid.clone());
        Ok(Object {
            id: oid,
            position,
            priority: p,
            kind,
            line,
        })
    }
}

/// A catalogue given as columns (a FITS table, a table from Python): `names` are every
/// column's name, `column(i)` reads column `i` (asked only for the columns used, so
/// that columns of other types are never decoded); rows are numbered from `first_row`
/// in errors. `file` names the source.
pub fn from_columns(
    file: &str,
    names: &[String],
    mut column: impl FnMut(usize) -> Result<Column, Fault>,
    first_row: usize,
) -> Result<Vec<Object>, CatalogueError> {
    let err = |row: Option<usize>, (column, message): Fault| CatalogueError {
        file: file.to_string(),
        line: 0,
        row,
        column: column.map(str::to_string),
        message,
    };
    let header = Header::find(names).map_err(|f| err(None, f))?;
    let used = header.used();
    let mut columns: Vec<Option<Column>> = vec![None; names.len()];
    let mut rows = None;
    for &c in &used {
        let col = column(c).map_err(|f| err(None, f))?;
        match rows {
            None => rows = Some((c, col.len())),
            Some((first, n)) if n != col.len() => {
                return Err(err(
                    None,
                    (
                        None,
                        format!(
                            "column `{}` has {} rows and column `{}` {}",
                            names[c],
                            col.len(),
                            names[first],
                            n
                        ),
                    ),
                ));
            }
            Some(_) => {}
        }
        columns[c] = Some(col);
    }
    let n = rows.map_or(0, |r| r.1);
    let mut builder = Rows::new(header);
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let cell = |c: usize| {
            columns[c]
                .as_ref()
                .map_or(Cell::Text(""), |col| col.cell(i))
        };
        out.push(
            builder
                .object(cell, 0)
                .map_err(|f| err(Some(first_row + i), f))?,
        );
    }
    Ok(out)
}

/// Parses CSV text (`file` names it in errors).
pub fn parse(file: &str, text: &str) -> Result<Vec<Object>, CatalogueError> {
    let text = focal_plane::text::strip_bom(text);
    let err = |line: usize, (column, message): Fault| CatalogueError {
        file: file.to_string(),
        line,
        row: None,
        column: column.map(str::to_string),
        message,
    };
    let mut rows = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')))
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let Some((header_line, header)) = rows.next() else {
        return Err(err(0, (None, "empty: no header line".into())));
    };
    let names = split(header);
    let header = Header::find(&names).map_err(|f| err(header_line, f))?;
    let mut builder = Rows::new(header);
    let mut out = Vec::new();
    for (line, raw) in rows {
        let f = split(raw);
        if f.len() != names.len() {
            return Err(err(
                line,
                (
                    None,
                    format!("{} fields where the header has {}", f.len(), names.len()),
                ),
            ));
        }
        out.push(
            builder
                .object(|c| Cell::Text(&f[c]), line)
                .map_err(|e| err(line, e))?,
        );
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
