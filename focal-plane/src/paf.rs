//! ESO PAF files: `KEYWORD value; # comment` lines, values numeric or quoted strings.
//!
//! The parser keeps every keyword with its line so that later checks can say exactly
//! which line of which file is wrong.

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

/// [`Paf::integer`] accepts a number not written as plain digits only below 2⁵³ in
/// magnitude, where every integer is a double.
pub const MAX_EXACT_INTEGER: i64 = 1 << 53;

/// A value as written in the file.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// A bare token, usually a number.
    Bare(String),
    /// A double-quoted string (quotes removed, inner spaces kept).
    Quoted(String),
    /// A keyword with no value (`PAF.HDR.START;`).
    Empty,
}

/// One `keyword value;` entry.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// The value.
    pub value: Value,
    /// 1-based line number.
    pub line: usize,
}

/// A malformed PAF file or value: which file, line and keyword.
#[derive(Debug, Clone, PartialEq)]
pub struct PafError {
    /// The file (or a name for in-memory text).
    pub file: String,
    /// 1-based line, 0 when the problem is a missing keyword.
    pub line: usize,
    /// The keyword concerned, if any.
    pub keyword: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for PafError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if self.line > 0 {
            write!(f, ":{}", self.line)?;
        }
        if let Some(k) = &self.keyword {
            write!(f, ": {k}")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for PafError {}

/// A parsed PAF file.
#[derive(Debug, Clone)]
pub struct Paf {
    /// Where it came from.
    pub file: String,
    entries: BTreeMap<String, Entry>,
}

impl Paf {
    /// Reads and parses a file.
    pub fn read(path: &Path) -> Result<Paf, PafError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| PafError {
            file: name.clone(),
            line: 0,
            keyword: None,
            message: format!("cannot read: {e}"),
        })?;
        Paf::parse(&name, &text)
    }

    /// Parses text; `file` names it in errors. A leading byte-order mark is dropped
    /// ([`crate::text::strip_bom`]).
    pub fn parse(file: &str, text: &str) -> Result<Paf, PafError> {
        let text = crate::text::strip_bom(text);
        let mut entries = BTreeMap::new();
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            let err = |keyword: Option<&str>, message: String| PafError {
                file: file.to_string(),
                line,
                keyword: keyword.map(str::to_string),
                message,
            };
            let body = strip_comment(raw).trim();
            if body.is_empty() {
                continue;
            }
            let Some(body) = body.strip_suffix(';') else {
                return Err(err(None, format!("missing ';' in `{}`", raw.trim())));
            };
            let body = body.trim();
            let (key, rest) = match body.find(char::is_whitespace) {
                Some(k) => (&body[..k], body[k..].trim()),
                None => (body, ""),
            };
            if !key
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '.' || c == '_')
            {
                return Err(err(Some(key), "invalid keyword".into()));
            }
            let value = if rest.is_empty() {
                Value::Empty
            } else if let Some(q) = rest.strip_prefix('"') {
                let Some(inner) = q.strip_suffix('"') else {
                    return Err(err(Some(key), "unterminated string".into()));
                };
                Value::Quoted(inner.to_string())
            } else if rest.contains(char::is_whitespace) {
                return Err(err(Some(key), format!("unexpected text `{rest}`")));
            } else {
                Value::Bare(rest.to_string())
            };
            if let Some(prev) = entries.insert(key.to_string(), Entry { value, line }) {
                return Err(err(
                    Some(key),
                    format!("repeated (first on line {})", prev.line),
                ));
            }
        }
        Ok(Paf {
            file: file.to_string(),
            entries,
        })
    }

    /// An entry.
    pub fn get(&self, key: &str) -> Option<&Entry> {
        self.entries.get(key)
    }

    /// All keywords with a prefix, in sorted order.
    pub fn with_prefix<'a>(
        &'a self,
        prefix: &'a str,
    ) -> impl Iterator<Item = (&'a str, &'a Entry)> {
        self.entries
            .range(prefix.to_string()..)
            .take_while(move |(k, _)| k.starts_with(prefix))
            .map(|(k, e)| (k.as_str(), e))
    }

    /// An error about `key`, at its line when present.
    pub fn error(&self, key: &str, message: impl Into<String>) -> PafError {
        PafError {
            file: self.file.clone(),
            line: self.get(key).map_or(0, |e| e.line),
            keyword: Some(key.to_string()),
            message: message.into(),
        }
    }

    /// A numeric value, or `None` when absent.
    pub fn number(&self, key: &str) -> Result<Option<f64>, PafError> {
        match self.get(key).map(|e| &e.value) {
            None => Ok(None),
            Some(Value::Bare(s)) => s
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .map(Some)
                .ok_or_else(|| self.error(key, format!("`{s}` is not a number"))),
            Some(_) => Err(self.error(key, "expected a number")),
        }
    }

    /// A numeric value that must be there.
    pub fn required(&self, key: &str) -> Result<f64, PafError> {
        self.number(key)?.ok_or_else(|| self.error(key, "missing"))
    }

    /// A numeric value that must be there and lie in `range`; the error says what the
    /// value is (`what`, e.g. "tolerance") and the range, with `unit` after each number.
    pub fn required_in(
        &self,
        key: &str,
        range: std::ops::RangeInclusive<f64>,
        what: &str,
        unit: &str,
    ) -> Result<f64, PafError> {
        let v = self.required(key)?;
        if !range.contains(&v) {
            return Err(self.error(
                key,
                format!(
                    "{what} {}{unit} outside {}{unit} ≤ {what} ≤ {}{unit}",
                    crate::text::number(v),
                    range.start(),
                    range.end()
                ),
            ));
        }
        Ok(v)
    }

    /// An integer value that must be there. Digits alone are read exactly as an `i64`;
    /// any other number (`128.0`, `1e2`) must be whole and smaller in magnitude than 2⁵³
    /// ([`MAX_EXACT_INTEGER`]), beyond which a double no longer holds every integer and the
    /// file's digits would be silently rounded.
    pub fn integer(&self, key: &str) -> Result<i64, PafError> {
        if let Some(Value::Bare(s)) = self.get(key).map(|e| &e.value)
            && let Ok(n) = s.parse::<i64>()
        {
            return Ok(n);
        }
        let v = self.required(key)?;
        let shown = crate::text::number(v);
        if v.fract() != 0.0 {
            return Err(self.error(key, format!("{shown} is not an integer")));
        }
        if v.abs() >= MAX_EXACT_INTEGER as f64 {
            return Err(self.error(
                key,
                format!("{shown} is too large for an exact integer (|n| < 2^53)"),
            ));
        }
        Ok(v as i64)
    }

    /// An integer value that must be there and lie in `range` (an error names the range
    /// instead of the value wrapping or saturating in a narrower type).
    pub fn integer_in<T>(
        &self,
        key: &str,
        range: std::ops::RangeInclusive<T>,
    ) -> Result<T, PafError>
    where
        T: TryFrom<i64> + PartialOrd + Copy + fmt::Display,
    {
        let v = self.integer(key)?;
        match T::try_from(v) {
            Ok(t) if range.contains(&t) => Ok(t),
            _ => Err(self.error(
                key,
                format!("{v} outside {}..={}", range.start(), range.end()),
            )),
        }
    }

    /// A quoted `"T"` / `"F"` flag that must be there.
    pub fn flag(&self, key: &str) -> Result<bool, PafError> {
        match self.get(key).map(|e| &e.value) {
            Some(Value::Quoted(s)) if s == "T" => Ok(true),
            Some(Value::Quoted(s)) if s == "F" => Ok(false),
            None => Err(self.error(key, "missing")),
            Some(v) => Err(self.error(key, format!("expected \"T\" or \"F\", got {v:?}"))),
        }
    }

    /// A quoted string that must be there.
    pub fn string(&self, key: &str) -> Result<&str, PafError> {
        match self.get(key).map(|e| &e.value) {
            Some(Value::Quoted(s)) => Ok(s),
            None => Err(self.error(key, "missing")),
            Some(v) => Err(self.error(key, format!("expected a quoted string, got {v:?}"))),
        }
    }
}

/// The line without its `#` comment (a `#` inside quotes is text).
fn strip_comment(line: &str) -> &str {
    let mut quoted = false;
    for (i, c) in line.char_indices() {
        match c {
            '"' => quoted = !quoted,
            '#' if !quoted => return &line[..i],
            _ => {}
        }
    }
    line
}
