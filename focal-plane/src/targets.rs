//! Target sets: which FPU puts its fibre where.
//!
//! Readers for the MOONS files — the 7-column full-plate fields, the 5-column test-case
//! form (`id r θ L|R priority`) and a 6-column variant some 19-FPU cases use
//! (`r_fpu θ_fpu r θ L|R priority`), told apart by their column count — and our own JSON
//! format:
//!
//! ```json
//! {
//!   "format": "moons-fps-targets",
//!   "version": 1,
//!   "layout": "generated:moons-like",
//!   "targets": [
//!     { "fpu": 14, "x_mm": 43.1, "y_mm": -8.7, "parity": "R", "priority": 1, "pair": null }
//!   ]
//! }
//! ```
//!
//! `layout` is the layout the set was made for (its source: `generated:moons-like` or the
//! layout file); a set is read only for that layout or a central part of it
//! (`Layout::is_part_of`), where its FPU ids mean the same units.
//! `fpu` is the layout's unit id; `x_mm`, `y_mm` the focal-plane position of the target;
//! `parity` `"L"`, `"R"` or `null` (free, the conflict checker chooses); `pair` links the
//! object and sky targets of an XSWITCH pair (same number on both).
//!
//! Parity in the MOONS files: flags `(0, 1)` are right-armed, `(1, 0)` left-armed (the data
//! README settles this with a test case present in both forms). Right-armed is a positive
//! beta angle; the conflict tests check it against the real fields (see `kinematics`).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::geometry::Point;
use crate::kinematics::Parity;
use crate::layout::Layout;

/// The JSON format's name.
pub const FORMAT: &str = "moons-fps-targets";
/// The JSON format's version.
pub const VERSION: u32 = 1;

/// One target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Target {
    /// Layout unit id of the FPU that takes it.
    pub fpu: u32,
    /// Position x (mm).
    pub x_mm: f64,
    /// Position y (mm).
    pub y_mm: f64,
    /// Required parity, or free.
    #[serde(with = "parity_letter")]
    pub parity: Option<Parity>,
    /// Priority (1 = highest in the MOONS files).
    pub priority: u32,
    /// XSWITCH pair number.
    pub pair: Option<u32>,
}

impl Target {
    /// The position.
    pub fn position(&self) -> Point {
        Point::new(self.x_mm, self.y_mm)
    }
}

/// A target set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetSet {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`].
    pub version: u32,
    /// The layout it was made for (its `source`).
    pub layout: String,
    /// The targets, at most one per FPU.
    pub targets: Vec<Target>,
}

/// A target file that cannot be used, with file and line (0 for the whole file).
#[derive(Debug, Clone, PartialEq)]
pub struct TargetError {
    /// The file.
    pub file: String,
    /// 1-based line, 0 when not line-specific.
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for TargetError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.line > 0 {
            write!(f, "{}:{}: {}", self.file, self.line, self.message)
        } else {
            write!(f, "{}: {}", self.file, self.message)
        }
    }
}

impl std::error::Error for TargetError {}

mod parity_letter {
    use serde::{Deserialize, Deserializer, Serializer};

    use crate::kinematics::Parity;

    pub fn serialize<S: Serializer>(p: &Option<Parity>, s: S) -> Result<S::Ok, S::Error> {
        match p {
            Some(Parity::Left) => s.serialize_some("L"),
            Some(Parity::Right) => s.serialize_some("R"),
            None => s.serialize_none(),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Parity>, D::Error> {
        match Option::<String>::deserialize(d)?.as_deref() {
            None => Ok(None),
            Some("L") => Ok(Some(Parity::Left)),
            Some("R") => Ok(Some(Parity::Right)),
            Some(other) => Err(serde::de::Error::custom(format!(
                "parity must be \"L\", \"R\" or null, not {other:?}"
            ))),
        }
    }
}

/// Marker for an unassigned FPU in the 7-column files.
const UNASSIGNED: f64 = 1e5;
/// Largest distance between a 7-column file's FPU centre and the layout's (mm).
const CENTRE_MATCH_MM: f64 = 0.01;

impl TargetSet {
    /// An empty set for a layout.
    pub fn new(layout: &Layout) -> TargetSet {
        TargetSet {
            format: FORMAT.to_string(),
            version: VERSION,
            layout: layout.source.clone(),
            targets: Vec::new(),
        }
    }

    /// Reads a MOONS target file (7-column or short form) or our JSON (by a leading `{`).
    pub fn read(path: &Path, layout: &Layout) -> Result<TargetSet, TargetError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| TargetError {
            file: name.clone(),
            line: 0,
            message: format!("cannot read: {e}"),
        })?;
        let text = crate::text::strip_bom(&text);
        if text.trim_start().starts_with('{') {
            TargetSet::json(&name, text, layout)
        } else {
            TargetSet::moons(&name, text, layout)
        }
    }

    /// Parses our JSON format and checks it against the layout. A leading byte-order mark
    /// is dropped ([`crate::text::strip_bom`]).
    pub fn from_json(file: &str, text: &str, layout: &Layout) -> Result<TargetSet, TargetError> {
        TargetSet::json(file, crate::text::strip_bom(text), layout)
    }

    fn json(file: &str, text: &str, layout: &Layout) -> Result<TargetSet, TargetError> {
        let err = |line: usize, message: String| TargetError {
            file: file.to_string(),
            line,
            message,
        };
        let set: TargetSet =
            serde_json::from_str(text).map_err(|e| err(e.line(), e.to_string()))?;
        if set.format != FORMAT {
            return Err(err(
                0,
                format!("format is {:?}, expected {FORMAT:?}", set.format),
            ));
        }
        if set.version != VERSION {
            return Err(err(
                0,
                format!(
                    "version {} is not supported (this reads {VERSION})",
                    set.version
                ),
            ));
        }
        // Made for another layout, the FPU ids and positions mean other units.
        if !layout.is_part_of(&set.layout) {
            return Err(err(
                0,
                format!(
                    "`layout`: made for {:?}, but read for {:?}; give the layout it was made for with --layout",
                    set.layout, layout.source
                ),
            ));
        }
        set.validate(layout).map_err(|m| err(0, m))?;
        Ok(set)
    }

    /// The JSON text.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("target sets always serialise")
    }

    /// Checks that every FPU exists, takes at most one target, and positions are finite.
    pub fn validate(&self, layout: &Layout) -> Result<(), String> {
        let mut seen = std::collections::HashSet::new();
        for (i, t) in self.targets.iter().enumerate() {
            if layout.unit(t.fpu).is_none() {
                return Err(format!(
                    "target {i}: FPU {} is not in layout {}",
                    t.fpu, layout.source
                ));
            }
            if !seen.insert(t.fpu) {
                return Err(format!("target {i}: FPU {} has two targets", t.fpu));
            }
            if !(t.x_mm.is_finite() && t.y_mm.is_finite()) {
                return Err(format!("target {i}: position is not finite"));
            }
        }
        Ok(())
    }

    /// Parses a MOONS target file; the format follows from the number of columns. A
    /// leading byte-order mark is dropped ([`crate::text::strip_bom`]).
    pub fn parse_moons(file: &str, text: &str, layout: &Layout) -> Result<TargetSet, TargetError> {
        TargetSet::moons(file, crate::text::strip_bom(text), layout)
    }

    fn moons(file: &str, text: &str, layout: &Layout) -> Result<TargetSet, TargetError> {
        let mut set = TargetSet::new(layout);
        let mut columns = None;
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            let err = |message: String| TargetError {
                file: file.to_string(),
                line,
                message,
            };
            let fields: Vec<&str> = raw.split_whitespace().collect();
            if fields.is_empty() || fields[0].starts_with('#') {
                continue;
            }
            match *columns.get_or_insert(fields.len()) {
                n if n != fields.len() => {
                    return Err(err(format!(
                        "{} columns where the file has {n}",
                        fields.len()
                    )));
                }
                n @ (6 | 7) => {
                    let v = numbers(&fields[..4]).map_err(&err)?;
                    if v[2] >= UNASSIGNED || v[3] >= UNASSIGNED {
                        continue;
                    }
                    let centre = Point::from_polar(v[0], v[1]);
                    let unit = layout
                        .units
                        .iter()
                        .min_by(|a, b| {
                            a.centre
                                .distance(centre)
                                .total_cmp(&b.centre.distance(centre))
                        })
                        .filter(|u| u.centre.distance(centre) <= CENTRE_MATCH_MM)
                        .ok_or_else(|| {
                            err(format!(
                                "no FPU of {} at r {} θ {}",
                                layout.source, v[0], v[1]
                            ))
                        })?;
                    let parity = if n == 7 {
                        match (fields[4], fields[5]) {
                            ("0", "1") => Some(Parity::Right),
                            ("1", "0") => Some(Parity::Left),
                            ("0", "0") => None,
                            (a, b) => {
                                return Err(err(format!(
                                    "parity flags {a} {b} (expected 0 1, 1 0 or 0 0)"
                                )));
                            }
                        }
                    } else {
                        Some(parity_letter(fields[4]).map_err(&err)?)
                    };
                    let p = Point::from_polar(v[2], v[3]);
                    set.targets.push(Target {
                        fpu: unit.id,
                        x_mm: p.x,
                        y_mm: p.y,
                        parity,
                        priority: integer(fields[n - 1]).map_err(&err)?,
                        pair: None,
                    });
                }
                5 => {
                    let fpu = integer(fields[0]).map_err(&err)?;
                    if layout.unit(fpu).is_none() {
                        return Err(err(format!("FPU {fpu} is not in layout {}", layout.source)));
                    }
                    let v = numbers(&fields[1..3]).map_err(&err)?;
                    let parity = Some(parity_letter(fields[3]).map_err(&err)?);
                    let p = Point::from_polar(v[0], v[1]);
                    set.targets.push(Target {
                        fpu,
                        x_mm: p.x,
                        y_mm: p.y,
                        parity,
                        priority: integer(fields[4]).map_err(&err)?,
                        pair: None,
                    });
                }
                n => {
                    return Err(err(format!(
                        "{n} columns: expected 7 (full plate), 6 (centre, target, L/R, priority) or 5 (id, target, L/R, priority)"
                    )));
                }
            }
        }
        set.validate(layout).map_err(|message| TargetError {
            file: file.to_string(),
            line: 0,
            message,
        })?;
        Ok(set)
    }
}

fn numbers(fields: &[&str]) -> Result<Vec<f64>, String> {
    fields
        .iter()
        .map(|f| {
            f.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("`{f}` is not a number"))
        })
        .collect()
}

fn parity_letter(f: &str) -> Result<Parity, String> {
    match f {
        "R" => Ok(Parity::Right),
        "L" => Ok(Parity::Left),
        other => Err(format!("parity {other:?} (expected L or R)")),
    }
}

fn integer(f: &str) -> Result<u32, String> {
    f.parse::<u32>()
        .map_err(|_| format!("`{f}` is not a whole number"))
}
