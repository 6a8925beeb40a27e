//! FITS catalogues: binary tables written here byte by byte from the FITS standard (80-byte
//! cards, 2880-byte blocks, big-endian cells), read back as the same objects as the CSV
//! catalogue they mirror; bad files refused with the file, row and column.

use std::path::Path;

use fps_app::assign::catalogue::{self, Kind, Object, Position, fits};

/// One header card: keyword, `= ` and the value (strings quoted, left-justified; other
/// values right-justified to column 30), padded to 80 bytes.
fn card(key: &str, value: &str) -> String {
    let v = if value.starts_with('\'') {
        format!("{value:<20}")
    } else {
        format!("{value:>20}")
    };
    let c = format!("{key:<8}= {v}");
    assert!(c.len() <= 80, "{c}");
    format!("{c:<80}")
}

fn quoted(s: &str) -> String {
    format!("'{s:<8}'")
}

/// Cards and END, padded with blanks to whole 2880-byte blocks.
fn header(cards: &[String]) -> Vec<u8> {
    let mut h: String = cards.concat();
    h.push_str(&format!("{:<80}", "END"));
    let mut b = h.into_bytes();
    b.resize(b.len().div_ceil(2880) * 2880, b' ');
    b
}

fn padded(mut data: Vec<u8>) -> Vec<u8> {
    data.resize(data.len().div_ceil(2880) * 2880, 0);
    data
}

/// A column of a hand-built table: name, TFORM, its cells' bytes and extra cards.
struct Col {
    name: &'static str,
    form: &'static str,
    cells: Vec<Vec<u8>>,
    extra: Vec<(String, String)>,
}

fn col(name: &'static str, form: &'static str, cells: Vec<Vec<u8>>) -> Col {
    Col {
        name,
        form,
        cells,
        extra: Vec::new(),
    }
}

fn text(width: usize, v: &[&str]) -> Vec<Vec<u8>> {
    v.iter()
        .map(|s| {
            let mut b = s.as_bytes().to_vec();
            b.resize(width, b' ');
            b
        })
        .collect()
}

fn f64s(v: &[f64]) -> Vec<Vec<u8>> {
    v.iter().map(|x| x.to_be_bytes().to_vec()).collect()
}

fn f32s(v: &[f32]) -> Vec<Vec<u8>> {
    v.iter().map(|x| x.to_be_bytes().to_vec()).collect()
}

fn i32s(v: &[i32]) -> Vec<Vec<u8>> {
    v.iter().map(|x| x.to_be_bytes().to_vec()).collect()
}

fn i16s(v: &[i16]) -> Vec<Vec<u8>> {
    v.iter().map(|x| x.to_be_bytes().to_vec()).collect()
}

fn i64s(v: &[i64]) -> Vec<Vec<u8>> {
    v.iter().map(|x| x.to_be_bytes().to_vec()).collect()
}

/// An empty primary HDU.
fn primary() -> Vec<u8> {
    header(&[
        card("SIMPLE", "T"),
        card("BITPIX", "8"),
        card("NAXIS", "0"),
        card("EXTEND", "T"),
    ])
}

/// A BINTABLE extension of `cols`.
fn bintable(cols: &[Col]) -> Vec<u8> {
    let rows = cols[0].cells.len();
    let width: usize = cols.iter().map(|c| c.cells[0].len()).sum();
    let mut cards = vec![
        card("XTENSION", &quoted("BINTABLE")),
        card("BITPIX", "8"),
        card("NAXIS", "2"),
        card("NAXIS1", &width.to_string()),
        card("NAXIS2", &rows.to_string()),
        card("PCOUNT", "0"),
        card("GCOUNT", "1"),
        card("TFIELDS", &cols.len().to_string()),
    ];
    for (i, c) in cols.iter().enumerate() {
        cards.push(card(&format!("TTYPE{}", i + 1), &quoted(c.name)));
        cards.push(card(&format!("TFORM{}", i + 1), &quoted(c.form)));
        for (k, v) in &c.extra {
            cards.push(card(&format!("{k}{}", i + 1), v));
        }
    }
    let mut out = header(&cards);
    let mut data = Vec::new();
    for r in 0..rows {
        for c in cols {
            data.extend_from_slice(&c.cells[r]);
        }
    }
    out.extend(padded(data));
    out
}

fn file(hdus: &[Vec<u8>]) -> Vec<u8> {
    hdus.concat()
}

/// The catalogue of the CSV test as a FITS table (with a complex column the reader must
/// leave alone, and upper-case names as FITS files often have).
fn catalogue_columns() -> Vec<Col> {
    vec![
        col("ID", "6A", text(6, &["a,1", "b", "c"])),
        col("FLUX", "C", vec![vec![0x7f; 8]; 3]),
        col("X_MM", "D", f64s(&[1.5, 3.0, 5.0])),
        col("y_mm", "E", f32s(&[2.0, 4.0, 6.0])),
        col("Priority", "J", i32s(&[1, 2, 3])),
        col("KIND", "8A", text(8, &["science", "SKY", ""])),
    ]
}

fn without_lines(mut v: Vec<Object>) -> Vec<Object> {
    for o in &mut v {
        o.line = 0;
    }
    v
}

fn read(name: &str, bytes: &[u8]) -> Result<Vec<Object>, String> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    std::fs::write(&path, bytes).unwrap();
    catalogue::read(&path).map_err(|e| {
        // The message names the file as given; keep only its name for the tests.
        e.to_string()
            .replace(&format!("{}", dir.path().display()), "")
    })
}

#[test]
fn a_fits_table_reads_as_the_csv_it_mirrors() {
    let csv = "id,x_mm,y_mm,priority,kind\n\"a,1\",1.5,2,1,science\nb,3,4,2,SKY\nc,5,6,3,\n";
    let want = without_lines(catalogue::parse("cat.csv", csv).unwrap());
    let bytes = file(&[primary(), bintable(&catalogue_columns())]);
    let got = read("cat.fits", &bytes).unwrap();
    assert_eq!(got, want);
    assert_eq!(got[1].kind, Kind::Sky);
    // By its first bytes, whatever its name; and gzip-compressed.
    assert_eq!(read("cat.dat", &bytes).unwrap(), want);
    let gz = fitsio_pure::gzip::compress(&bytes, 6);
    assert_eq!(read("cat.fits.gz", &gz).unwrap(), want);
    // An image before the table is skipped.
    let image = header(&[
        card("XTENSION", &quoted("IMAGE")),
        card("BITPIX", "16"),
        card("NAXIS", "1"),
        card("NAXIS1", "3"),
        card("PCOUNT", "0"),
        card("GCOUNT", "1"),
    ]);
    let mut with_image = primary();
    with_image.extend(image);
    with_image.extend(padded(vec![0; 6]));
    with_image.extend(bintable(&catalogue_columns()));
    assert_eq!(read("cat.fits", &with_image).unwrap(), want);
}

#[test]
fn integer_ids_stay_exact_and_sky_coordinates_are_read() {
    let big = [4_295_806_720_i64, 6_917_528_997_577_384_320];
    let unsigned = Col {
        extra: vec![("TZERO".into(), "9223372036854775808".into())],
        // Stored as signed: u64::MAX and 0 under the unsigned convention.
        ..col("source", "K", i64s(&[i64::MAX, i64::MIN]))
    };
    let cols = vec![
        col("id", "K", i64s(&big)),
        unsigned,
        col("ra_deg", "D", f64s(&[150.1, 150.2])),
        col("dec_deg", "D", f64s(&[2.2, -2.3])),
        col("priority", "I", i16s(&[1, 4])),
    ];
    let got = read("sky.fits", &file(&[primary(), bintable(&cols)])).unwrap();
    assert_eq!(got[0].id, "4295806720");
    assert_eq!(got[1].id, "6917528997577384320", "a Gaia-sized id, exact");
    assert_eq!(
        got[1].position,
        Position::Sky {
            ra_deg: 150.2,
            dec_deg: -2.3
        }
    );
    assert_eq!((got[0].priority, got[1].priority), (1, 4));
    assert_eq!(got[0].kind, Kind::Science);
    // The unsigned convention as the id.
    let cols = vec![
        Col {
            extra: vec![("TZERO".into(), "9223372036854775808".into())],
            ..col("id", "K", i64s(&[i64::MAX, i64::MIN]))
        },
        col("x_mm", "D", f64s(&[1.0, 2.0])),
        col("y_mm", "D", f64s(&[1.0, 2.0])),
        col("priority", "B", vec![vec![1], vec![2]]),
    ];
    let got = read("u.fits", &file(&[primary(), bintable(&cols)])).unwrap();
    assert_eq!(got[0].id, u64::MAX.to_string());
    assert_eq!(got[1].id, "0");
    // A scaled priority column is read as numbers.
    let cols = vec![
        col("id", "J", i32s(&[7, 8])),
        col("x_mm", "D", f64s(&[1.0, 2.0])),
        col("y_mm", "D", f64s(&[1.0, 2.0])),
        Col {
            extra: vec![("TSCAL".into(), "2".into())],
            ..col("priority", "I", i16s(&[1, 2]))
        },
    ];
    let got = read("s.fits", &file(&[primary(), bintable(&cols)])).unwrap();
    assert_eq!((got[0].priority, got[1].priority), (2, 4));
}

#[test]
fn bad_fits_catalogues_are_refused_with_file_row_and_column() {
    let with = |cols: Vec<Col>| file(&[primary(), bintable(&cols)]);
    let replaced = |name: &str, c: Col| {
        let mut cols = catalogue_columns();
        let i = cols.iter().position(|k| k.name == name).unwrap();
        cols[i] = c;
        with(cols)
    };
    // No table at all: what the file has instead is named.
    let e = read("img.fits", &primary()).unwrap_err();
    assert!(
        e.contains("img.fits: no binary table") && e.contains("HDU 0: an empty primary HDU"),
        "{e}"
    );
    // A missing column: named, with the columns the table has.
    let mut cols = catalogue_columns();
    cols.retain(|c| c.name != "Priority");
    let e = read("cat.fits", &with(cols)).unwrap_err();
    assert!(
        e.starts_with("/cat.fits: column `priority`: missing") && e.contains("id,flux,x_mm"),
        "{e}"
    );
    // NaN in a coordinate: file, row from 1, column.
    let e = read(
        "cat.fits",
        &replaced("X_MM", col("X_MM", "D", f64s(&[1.0, f64::NAN, 2.0]))),
    )
    .unwrap_err();
    assert_eq!(
        e,
        "/cat.fits: row 2: column `x_mm`: NaN is not a finite number"
    );
    let e = read(
        "cat.fits",
        &replaced("ID", col("ID", "6A", text(6, &["a", "b", "a"]))),
    )
    .unwrap_err();
    assert_eq!(e, "/cat.fits: row 3: column `id`: duplicate id `a`");
    let e = read(
        "cat.fits",
        &replaced("ID", col("ID", "6A", text(6, &["a", "", "c"]))),
    )
    .unwrap_err();
    assert_eq!(e, "/cat.fits: row 2: column `id`: empty id");
    let e = read(
        "cat.fits",
        &replaced("Priority", col("Priority", "E", f32s(&[1.0, 1.5, 2.0]))),
    )
    .unwrap_err();
    assert!(
        e.starts_with("/cat.fits: row 2: column `priority`: 1.5 is not a whole number"),
        "{e}"
    );
    let e = read(
        "cat.fits",
        &replaced("KIND", col("KIND", "8A", text(8, &["sky", "galaxy", ""]))),
    )
    .unwrap_err();
    assert_eq!(
        e,
        "/cat.fits: row 2: column `kind`: `galaxy`: expected science or sky"
    );
    // A null priority (TNULL).
    let e = read(
        "cat.fits",
        &replaced(
            "Priority",
            Col {
                extra: vec![("TNULL".into(), "-1".into())],
                ..col("Priority", "J", i32s(&[1, -1, 2]))
            },
        ),
    )
    .unwrap_err();
    assert!(
        e.starts_with("/cat.fits: row 2: column `priority`: `` is not a whole number"),
        "{e}"
    );
    // Columns of the wrong shape or type.
    let e = read(
        "cat.fits",
        &replaced(
            "X_MM",
            col(
                "X_MM",
                "2D",
                (0..3)
                    .map(|_| [1.0f64.to_be_bytes(), 2.0f64.to_be_bytes()].concat())
                    .collect(),
            ),
        ),
    )
    .unwrap_err();
    assert!(
        e.starts_with("/cat.fits: column `x_mm`: holds 2 values per row"),
        "{e}"
    );
    let e = read(
        "cat.fits",
        &replaced("KIND", col("KIND", "L", vec![vec![b'T']; 3])),
    )
    .unwrap_err();
    assert!(
        e.starts_with("/cat.fits: column `kind`: is of FITS type L (logical)"),
        "{e}"
    );
    // Not FITS at all, though named so; cut short; gzip that is not.
    let e = read("cat.fits", b"id,x_mm,y_mm,priority\n").unwrap_err();
    assert!(e.contains("cat.fits: not a FITS file"), "{e}");
    let whole = with(catalogue_columns());
    let e = read("cat.fits", &whole[..2880 + 1000]).unwrap_err();
    assert!(
        e.contains("cat.fits: no binary table") && e.contains("cut short"),
        "{e}"
    );
    let e = read("cat.fits", &whole[..2 * 2880 + 40]).unwrap_err();
    assert!(e.contains("cat.fits: not readable as FITS"), "{e}");
    let e = read("cat.fits.gz", &[0x1f, 0x8b, 8, 0, 1, 2, 3]).unwrap_err();
    assert!(
        e.contains("gzip-compressed, and cannot be decompressed"),
        "{e}"
    );
}

#[test]
fn fits_is_told_by_name_or_first_bytes() {
    assert!(fits::is_fits(Path::new("a/b.FITS"), b""));
    assert!(fits::is_fits(Path::new("b.fit.gz"), b""));
    assert!(fits::is_fits(
        Path::new("b.csv"),
        b"SIMPLE  =                    T"
    ));
    assert!(!fits::is_fits(Path::new("b.csv"), b"id,x_mm"));
}
