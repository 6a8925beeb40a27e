//! FITS catalogues: the first binary table (`XTENSION = 'BINTABLE'`) of a FITS file, with
//! the columns a CSV catalogue has (`id`, `x_mm,y_mm` or `ra_deg,dec_deg`, `priority`,
//! optionally `kind`; names compared in lower case, as `TTYPEn` should be), read with the
//! pure-Rust `fitsio-pure` crate.
//!
//! Column types: `id` may be text (`A`) or whole numbers (`B`, `I`, `J`, `K`, kept exact,
//! so 64-bit source ids survive, with `TZEROn` applied: the unsigned convention);
//! coordinates and `priority` any numeric type (`TSCALn`/`TZEROn` applied); `kind` text.
//! An integer cell equal to the column's `TNULLn` is empty. Only the columns used are
//! decoded: other columns may be of any type. Refused with the file, row (from 1, as
//! FITS tools count) and column: a file with no binary table (an image only, an ASCII
//! `TABLE`), a missing column, a column of another type or with several values per row
//! (`2D`), and every check of a CSV catalogue (finite coordinates, a duplicate id, …).
//! A gzip-compressed file (`.fits.gz`) is decompressed in memory. Not read: tables after
//! the first, ASCII tables.

use std::path::Path;

use fitsio_pure::bintable::{self, BinaryColumnData, BinaryColumnType};
use fitsio_pure::hdu::{Hdu, HduInfo};
use fitsio_pure::header::Card;
use fitsio_pure::value::Value;

use super::{CatalogueError, Column, Fault, Object, from_columns};

/// What every FITS file starts with.
pub const MAGIC: &[u8] = b"SIMPLE  =";

/// Whether a catalogue is to be read as FITS: its extension (`.fits`, `.fit`, `.fts`, in
/// any case, also with `.gz`) or its first bytes.
pub fn is_fits(path: &Path, bytes: &[u8]) -> bool {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    let name = name.strip_suffix(".gz").unwrap_or(&name);
    bytes.starts_with(MAGIC) || [".fits", ".fit", ".fts"].iter().any(|e| name.ends_with(e))
}

/// The value of header keyword `key`, if any.
fn card<'a>(cards: &'a [Card], key: &str) -> Option<&'a Value> {
    cards
        .iter()
        .find(|c| c.keyword_str() == key)
        .and_then(|c| c.value.as_ref())
}

fn number(v: Option<&Value>) -> Option<f64> {
    match v? {
        Value::Integer(n) => Some(*n as f64),
        Value::Float(f) => Some(*f),
        _ => None,
    }
}

/// What an HDU is, in words (for the error naming what the file has instead).
fn described(hdu: &Hdu, index: usize) -> String {
    let what = match &hdu.info {
        HduInfo::Primary { naxes, .. } if naxes.is_empty() || naxes.contains(&0) => {
            "an empty primary HDU".to_string()
        }
        HduInfo::Primary { naxes, .. } => format!("a primary image {naxes:?}"),
        HduInfo::Image { naxes, .. } => format!("an IMAGE extension {naxes:?}"),
        HduInfo::AsciiTable { .. } => {
            "an ASCII TABLE extension (only binary tables are read: save it as BINTABLE)"
                .to_string()
        }
        HduInfo::BinaryTable { .. } => "a BINTABLE extension".to_string(),
        HduInfo::RandomGroups { .. } => "random groups".to_string(),
        HduInfo::CompressedImage { .. } => "a tile-compressed image".to_string(),
    };
    format!("HDU {index}: {what}")
}

/// The `FORM` letter of a column type, for messages.
fn letter(t: &BinaryColumnType) -> String {
    match t {
        BinaryColumnType::Logical => "L (logical)".into(),
        BinaryColumnType::Bit => "X (bits)".into(),
        BinaryColumnType::Byte => "B".into(),
        BinaryColumnType::Short => "I".into(),
        BinaryColumnType::Int => "J".into(),
        BinaryColumnType::Long => "K".into(),
        BinaryColumnType::Float => "E".into(),
        BinaryColumnType::Double => "D".into(),
        BinaryColumnType::ComplexFloat => "C (complex)".into(),
        BinaryColumnType::ComplexDouble => "M (complex)".into(),
        BinaryColumnType::Ascii => "A (text)".into(),
        BinaryColumnType::VarArrayP(c) => format!("P{c} (variable-length array)"),
        BinaryColumnType::VarArrayQ(c) => format!("Q{c} (variable-length array)"),
    }
}

/// Reads column `index` (0-based) of the table as a catalogue column.
fn column(
    data: &[u8],
    hdu: &Hdu,
    desc: &bintable::BinaryColumnDescriptor,
    index: usize,
    name: &str,
) -> Result<Column, String> {
    let k = index + 1;
    let scal = number(card(&hdu.cards, &format!("TSCAL{k}"))).unwrap_or(1.0);
    let zero = number(card(&hdu.cards, &format!("TZERO{k}"))).unwrap_or(0.0);
    let null = match card(&hdu.cards, &format!("TNULL{k}")) {
        Some(Value::Integer(n)) => Some(*n),
        _ => None,
    };
    let text = desc.col_type == BinaryColumnType::Ascii;
    if !text && desc.repeat != 1 {
        return Err(format!(
            "holds {} values per row (TFORM{k} = {}{}): give one",
            desc.repeat,
            desc.repeat,
            letter(&desc.col_type)
        ));
    }
    let raw = bintable::read_binary_column(data, hdu, index)
        .map_err(|e| format!("cannot be read: {e}"))?;
    // Whole numbers stay whole (exact, the unsigned convention's TZERO added) unless
    // scaled; a TNULL cell is empty.
    let whole = |v: Vec<i64>| -> Column {
        if scal == 1.0 && zero.fract() == 0.0 && zero.abs() <= 2f64.powi(64) {
            if null.is_some_and(|n| v.contains(&n)) {
                Column::Text(
                    v.iter()
                        .map(|&x| {
                            if Some(x) == null {
                                String::new()
                            } else {
                                (i128::from(x) + zero as i128).to_string()
                            }
                        })
                        .collect(),
                )
            } else {
                Column::Integer(v.iter().map(|&x| i128::from(x) + zero as i128).collect())
            }
        } else {
            Column::Number(
                v.iter()
                    .map(|&x| {
                        if Some(x) == null {
                            f64::NAN
                        } else {
                            zero + scal * x as f64
                        }
                    })
                    .collect(),
            )
        }
    };
    let scaled = |v: Vec<f64>| Column::Number(v.into_iter().map(|x| zero + scal * x).collect());
    Ok(match raw {
        BinaryColumnData::Ascii(v) => {
            Column::Text(v.into_iter().map(|s| s.trim().into()).collect())
        }
        BinaryColumnData::Byte(v) => whole(v.into_iter().map(i64::from).collect()),
        BinaryColumnData::Short(v) => whole(v.into_iter().map(i64::from).collect()),
        BinaryColumnData::Int(v) => whole(v.into_iter().map(i64::from).collect()),
        BinaryColumnData::Long(v) => whole(v),
        BinaryColumnData::Float(v) => scaled(v.into_iter().map(f64::from).collect()),
        BinaryColumnData::Double(v) => scaled(v),
        _ => {
            return Err(format!(
                "is of FITS type {} (TFORM{k}): `{name}` needs text or numbers",
                letter(&desc.col_type)
            ));
        }
    })
}

/// Parses a FITS catalogue (`file` names it in errors).
pub fn parse(file: &str, bytes: &[u8]) -> Result<Vec<Object>, CatalogueError> {
    let whole = |message: String| CatalogueError::file(file, message);
    let unzipped;
    let bytes = if fitsio_pure::gzip::is_gzip(bytes) {
        unzipped = fitsio_pure::gzip::decompress(bytes)
            .map_err(|e| whole(format!("gzip-compressed, and cannot be decompressed: {e}")))?;
        &unzipped[..]
    } else {
        bytes
    };
    if !bytes.starts_with(MAGIC) {
        return Err(whole(format!(
            "not a FITS file: it does not start with `SIMPLE  =` (it starts with {:?})",
            String::from_utf8_lossy(&bytes[..bytes.len().min(16)])
        )));
    }
    let fits = fitsio_pure::hdu::parse_fits(bytes)
        .map_err(|e| whole(format!("not readable as FITS: {e}")))?;
    let Some((index, hdu)) = fits
        .iter()
        .enumerate()
        .find(|(_, h)| matches!(h.info, HduInfo::BinaryTable { .. }))
    else {
        let had: Vec<String> = fits
            .iter()
            .enumerate()
            .map(|(i, h)| described(h, i))
            .collect();
        let cut = if bytes.len() % 2880 != 0 {
            format!(
                " (and it is cut short: {} bytes, not whole 2880-byte FITS blocks)",
                bytes.len()
            )
        } else {
            String::new()
        };
        return Err(whole(format!(
            "no binary table (BINTABLE extension) to read the catalogue from; the file has {}{cut}",
            had.join(", ")
        )));
    };
    let HduInfo::BinaryTable { tfields, .. } = hdu.info else {
        unreachable!("found as a binary table")
    };
    let descs = bintable::parse_binary_table_columns(&hdu.cards, tfields).map_err(|e| {
        whole(format!(
            "HDU {index}: the table's columns cannot be read: {e}"
        ))
    })?;
    let names: Vec<String> = descs
        .iter()
        .map(|d| d.name.clone().unwrap_or_default().trim().to_lowercase())
        .collect();
    // Errors in a column name it by the catalogue's name for it.
    let known = [
        "id", "x_mm", "y_mm", "ra_deg", "dec_deg", "priority", "kind",
    ];
    from_columns(
        file,
        &names,
        |c| {
            let name = known
                .iter()
                .copied()
                .find(|k| *k == names[c])
                .unwrap_or("?");
            column(bytes, hdu, &descs[c], c, name).map_err(|m| -> Fault { (Some(name), m) })
        },
        1,
    )
}
