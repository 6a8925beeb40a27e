//! Text read from outside files, before any reader looks at it.
//!
//! Editors on some systems (Notepad, Excel's "CSV UTF-8", PowerShell's `Out-File`) begin a
//! UTF-8 file with a byte-order mark, U+FEFF. It is not part of the content: left in, it
//! glues itself to the first token (a number that "is not a number", a JSON file that does
//! not start with `{`, a PAF keyword with an invalid character). Every reader of outside
//! files strips it here, once, at its top.

/// The byte-order mark as a character.
pub const BOM: char = '\u{feff}';

/// `text` without one leading byte-order mark (a second one is content, and an error
/// wherever it lands).
pub fn strip_bom(text: &str) -> &str {
    text.strip_prefix(BOM).unwrap_or(text)
}

/// A number for a message: as `{}` prints it where that is short, in exponent form where
/// it would run to dozens of digits (`1e300`, not three hundred zeros).
pub fn number(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || !a.is_finite() || (1e-4..1e9).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}
