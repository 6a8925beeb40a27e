//! `fps assign` as a user runs it: a catalogue in, a target file out that `fps plan`
//! accepts, the report by priority; bad catalogues refused with file, line and column (or
//! counted as dropped), never a panic.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn fps() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fps"))
}

fn moons(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data/moons")
        .join(rel)
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// A refusal: exit status 1, a message on stderr starting `fps:`, no panic.
fn refused(o: &Output) -> String {
    let (out, err) = text(o);
    assert_eq!(o.status.code(), Some(1), "stdout: {out}\nstderr: {err}");
    assert!(err.starts_with("fps: "), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    err
}

/// A catalogue of the real field 1's targets (their FPU ties dropped), x/y in mm.
fn field_catalogue(dir: &Path, bom: bool) -> PathBuf {
    let field = std::fs::read_to_string(moons("fields/field_1.txt")).unwrap();
    let mut csv = String::new();
    if bom {
        csv.push('\u{feff}');
    }
    csv.push_str("id,x_mm,y_mm,priority,kind\n");
    for (k, line) in field.lines().enumerate() {
        let v: Vec<f64> = line
            .split_whitespace()
            .map(|f| f.parse().unwrap())
            .collect();
        if v[2] >= 1e5 {
            continue;
        }
        let t = v[3].to_radians();
        // Every fifth object at priority 1, the rest at 2.
        let p = if k % 5 == 0 { 1 } else { 2 };
        csv.push_str(&format!(
            "obj{k},{},{},{p},science\n",
            v[2] * t.cos(),
            v[2] * t.sin()
        ));
    }
    let path = dir.join("field1.csv");
    std::fs::write(&path, csv).unwrap();
    path
}

#[test]
fn a_real_field_catalogue_becomes_a_target_file_fps_plan_accepts() {
    let dir = tempfile::tempdir().unwrap();
    let layout = moons("layout/mpmcfgINSfps_2016_07_25.cfg");
    let cat = field_catalogue(dir.path(), true);
    let targets = dir.path().join("t.json");
    let rows = dir.path().join("a.csv");
    let o = fps()
        .arg("assign")
        .arg(&cat)
        .arg("--layout")
        .arg(&layout)
        .args(["--mode", "stare", "--sky", "12", "--rounds", "1", "--out"])
        .arg(&targets)
        .arg("--assignment")
        .arg(&rows)
        .output()
        .unwrap();
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    // The report by priority: both classes, with every column.
    assert!(
        out.contains("offered") && out.contains("on target"),
        "{out}"
    );
    assert!(out.contains("12 of 12 asked"), "{out}");
    let class_lines: Vec<&str> = out
        .lines()
        .filter(|l| l.trim_start().starts_with("1 ") || l.trim_start().starts_with("2 "))
        .collect();
    assert_eq!(class_lines.len(), 2, "{out}");
    let rows = std::fs::read_to_string(&rows).unwrap();
    assert!(rows.starts_with("fpu,object,role,on_target\n"));
    assert_eq!(rows.lines().filter(|l| l.contains(",sky,")).count(), 12);
    // `fps plan` reads the file for the same layout and keeps every target.
    let paths = dir.path().join("p.json");
    let o = fps()
        .args(["plan", "--targets"])
        .arg(&targets)
        .arg("--layout")
        .arg(&layout)
        .arg("--out")
        .arg(&paths)
        .output()
        .unwrap();
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    assert!(
        out.contains(" 0 dropped in conflict, 0 beyond reach"),
        "{out}"
    );
}

#[test]
fn xswitch_pairs_are_numbered_for_the_planner() {
    let dir = tempfile::tempdir().unwrap();
    // Objects across the middle of the generated grid, given in RA/Dec about a field
    // centre: 0.01° steps are 36″, about 21 mm on the plate.
    let mut csv = String::from("id,ra_deg,dec_deg,priority,kind\n");
    let mut k = 0;
    for i in -6..=6 {
        for j in -6..=6 {
            k += 1;
            let dec = -45.0 + 0.007 * j as f64;
            let ra = 150.0 + 0.007 * i as f64 / 45f64.to_radians().cos();
            csv.push_str(&format!("g{k},{ra},{dec},{},science\n", 1 + (k % 3)));
        }
    }
    let cat = dir.path().join("radec.csv");
    std::fs::write(&cat, csv).unwrap();
    let targets = dir.path().join("t.json");
    let o = fps()
        .arg("assign")
        .arg(&cat)
        .args([
            "--mode",
            "xswitch",
            "--offset",
            "30,45",
            "--field",
            "150,-45,20",
            "--no-plan",
            "--out",
        ])
        .arg(&targets)
        .output()
        .unwrap();
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    assert!(out.contains("XSWITCH pairs:"), "{out}");
    let set: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&targets).unwrap()).unwrap();
    let mut count = std::collections::BTreeMap::new();
    for t in set["targets"].as_array().unwrap() {
        if let Some(p) = t["pair"].as_u64() {
            *count.entry(p).or_insert(0) += 1;
        }
    }
    assert!(count.len() > 30, "{} pairs", count.len());
    assert!(count.values().all(|&n| n == 2), "{count:?}");
    // Without --field the RA/Dec catalogue is refused; XSWITCH needs its nod.
    let o = fps()
        .arg("assign")
        .arg(&cat)
        .args(["--no-plan", "--out"])
        .arg(dir.path().join("u.json"))
        .output()
        .unwrap();
    assert!(refused(&o).contains("--field"));
    let o = fps()
        .arg("assign")
        .arg(&cat)
        .args(["--mode", "xswitch", "--field", "150,-45,0", "--out"])
        .arg(dir.path().join("u.json"))
        .output()
        .unwrap();
    assert!(refused(&o).contains("--offset"));
}

#[test]
fn bad_catalogues_are_refused_with_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t.json");
    let cases: [(&str, &str, &[&str]); 6] = [
        (
            "missing.csv",
            "id,x_mm,priority\na,1,1\n",
            &["missing.csv:1: column `y_mm`", "missing"],
        ),
        (
            "nan.csv",
            "id,x_mm,y_mm,priority\na,1,2,1\nb,nan,2,1\n",
            &["nan.csv:3: column `x_mm`", "not a finite number"],
        ),
        (
            "dup.csv",
            "id,x_mm,y_mm,priority\na,1,2,1\na,3,4,1\n",
            &["dup.csv:3: column `id`", "duplicate id `a`"],
        ),
        (
            "short.csv",
            "id,x_mm,y_mm,priority\na,1,2\n",
            &["short.csv:2:", "3 fields where the header has 4"],
        ),
        ("empty.csv", "", &["empty.csv", "no header"]),
        (
            "kind.csv",
            "id,x_mm,y_mm,priority,kind\na,1,2,1,star\n",
            &["kind.csv:2: column `kind`"],
        ),
    ];
    for (name, body, want) in cases {
        let cat = dir.path().join(name);
        std::fs::write(&cat, body).unwrap();
        let o = fps()
            .arg("assign")
            .arg(&cat)
            .args(["--no-plan", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let err = refused(&o);
        for w in want {
            assert!(err.contains(w), "{name}: {err}");
        }
        assert!(!out.exists(), "{name}: nothing written");
    }
    // Objects off the plate are counted, not refused; a BOM at the start is accepted.
    let cat = dir.path().join("far.csv");
    std::fs::write(
        &cat,
        "\u{feff}id,x_mm,y_mm,priority\nnear,30,10,1\nfar,9000,0,1\nfar2,0,-9000,2\n",
    )
    .unwrap();
    let o = fps()
        .arg("assign")
        .arg(&cat)
        .args(["--no-plan", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let (stdout, err) = text(&o);
    assert!(o.status.success(), "{stdout}\n{err}");
    let row1 = stdout
        .lines()
        .find(|l| l.trim_start().starts_with("1 "))
        .unwrap();
    let cols: Vec<&str> = row1.split_whitespace().collect();
    assert_eq!(&cols[..4], ["1", "2", "1", "1"], "{stdout}");
    assert!(out.exists());
}

#[test]
fn fps_observe_takes_a_catalogue_instead_of_targets() {
    let dir = tempfile::tempdir().unwrap();
    let cat = dir.path().join("bad.csv");
    std::fs::write(&cat, "id,x_mm,y_mm,priority\na,1,2,1\na,5,6,1\n").unwrap();
    let o = fps()
        .args(["observe", "--catalogue"])
        .arg(&cat)
        .arg("--report")
        .arg(dir.path().join("r"))
        .output()
        .unwrap();
    let err = refused(&o);
    assert!(err.contains("bad.csv:3: column `id`"), "{err}");
    // A real field as a catalogue, observed on the layout's central 20 FPUs: every one
    // has an object in reach, is assigned one and brings it.
    let layout = moons("layout/mpmcfgINSfps_2016_07_25.cfg");
    let good = field_catalogue(dir.path(), false);
    let o = fps()
        .args(["observe", "--fpus", "20", "--layout"])
        .arg(&layout)
        .arg("--catalogue")
        .arg(&good)
        .arg("--report")
        .arg(dir.path().join("r"))
        .output()
        .unwrap();
    let (stdout, err) = text(&o);
    assert!(o.status.success(), "{stdout}{err}");
    assert!(stdout.contains("assigned: 20 science"), "{stdout}");
    assert!(stdout.contains("targets 20:"), "{stdout}");
    assert!(stdout.contains("on target 20 of 20 planned"), "{stdout}");
    // A catalogue or a target file, not both.
    let o = fps()
        .args(["observe", "--catalogue"])
        .arg(&cat)
        .args(["--targets", "t.json"])
        .output()
        .unwrap();
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--catalogue") && err.contains("--targets"),
        "{err}"
    );
}

/// A FITS file of an empty primary HDU and a binary table of `cols` (name, TFORM, the
/// cells of each row big-endian), built from the standard's blocks and cards.
fn fits_file(cols: &[(&str, &str, Vec<Vec<u8>>)]) -> Vec<u8> {
    fn block(cards: &[String]) -> Vec<u8> {
        let mut b: Vec<u8> = cards.concat().into_bytes();
        b.extend(format!("{:<80}", "END").bytes());
        b.resize(b.len().div_ceil(2880) * 2880, b' ');
        b
    }
    let card = |k: &str, v: &str| format!("{:<80}", format!("{k:<8}= {v:>20}"));
    let text = |k: &str, v: &str| format!("{:<80}", format!("{k:<8}= '{v:<8}'"));
    let mut out = block(&[card("SIMPLE", "T"), card("BITPIX", "8"), card("NAXIS", "0")]);
    let rows = cols.first().map_or(0, |c| c.2.len());
    let width: usize = cols.iter().map(|c| c.2[0].len()).sum();
    let mut cards = vec![
        text("XTENSION", "BINTABLE"),
        card("BITPIX", "8"),
        card("NAXIS", "2"),
        card("NAXIS1", &width.to_string()),
        card("NAXIS2", &rows.to_string()),
        card("PCOUNT", "0"),
        card("GCOUNT", "1"),
        card("TFIELDS", &cols.len().to_string()),
    ];
    for (i, (name, form, _)) in cols.iter().enumerate() {
        cards.push(text(&format!("TTYPE{}", i + 1), name));
        cards.push(text(&format!("TFORM{}", i + 1), form));
    }
    out.extend(block(&cards));
    let mut data: Vec<u8> = (0..rows)
        .flat_map(|r| cols.iter().flat_map(move |c| c.2[r].clone()))
        .collect();
    data.resize(data.len().div_ceil(2880) * 2880, 0);
    out.extend(data);
    out
}

#[test]
fn a_fits_catalogue_is_assigned_and_a_bad_one_refused_by_file_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t.json");
    let ids =
        |v: &[&str]| -> Vec<Vec<u8>> { v.iter().map(|s| format!("{s:<4}").into_bytes()).collect() };
    let f64s = |v: &[f64]| -> Vec<Vec<u8>> { v.iter().map(|x| x.to_be_bytes().to_vec()).collect() };
    let i32s = |v: &[i32]| -> Vec<Vec<u8>> { v.iter().map(|x| x.to_be_bytes().to_vec()).collect() };
    let good = fits_file(&[
        ("ID", "4A", ids(&["a", "b", "c"])),
        ("X_MM", "D", f64s(&[30.0, -20.0, 5.0])),
        ("Y_MM", "D", f64s(&[10.0, 15.0, -40.0])),
        ("PRIORITY", "J", i32s(&[1, 2, 1])),
    ]);
    let cat = dir.path().join("cat.fits");
    std::fs::write(&cat, &good).unwrap();
    let o = fps()
        .arg("assign")
        .arg(&cat)
        .args(["--no-plan", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let (stdout, err) = text(&o);
    assert!(o.status.success(), "{stdout}\n{err}");
    assert!(
        stdout.contains("cat.fits: 3 objects read;") && stdout.contains("assigned: 3 science"),
        "{stdout}"
    );
    let set = std::fs::read_to_string(&out).unwrap();
    assert!(set.matches("\"fpu\"").count() >= 3, "{set}");
    // Without its priority column, and with no table at all.
    let bad = fits_file(&[
        ("ID", "4A", ids(&["a"])),
        ("X_MM", "D", f64s(&[30.0])),
        ("Y_MM", "D", f64s(&[10.0])),
    ]);
    let cases = [
        (
            "nopriority.fits",
            bad,
            "nopriority.fits: column `priority`: missing",
        ),
        (
            "image.fits",
            good[..2880].to_vec(),
            "image.fits: no binary table",
        ),
    ];
    for (name, bytes, want) in cases {
        let cat = dir.path().join(name);
        std::fs::write(&cat, bytes).unwrap();
        let out = dir.path().join(format!("{name}.json"));
        let o = fps()
            .arg("assign")
            .arg(&cat)
            .args(["--no-plan", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let err = refused(&o);
        assert!(err.contains(want), "{name}: {err}");
        assert!(!out.exists(), "{name}: nothing written");
    }
}
