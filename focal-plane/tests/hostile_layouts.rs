//! Layouts no instrument can have are refused when read, naming the FPUs (by layout id)
//! and the lines (issue 34): two units on one site or closer than half the grid pitch, a
//! zero, negative or non-finite tolerance or padding, a centre off the plate, integers that
//! would wrap. The real MOONS layout and the generated grid still read. Every reader of
//! outside files takes a leading UTF-8 byte-order mark.

use std::path::PathBuf;

use focal_plane::grid;
use focal_plane::layout::Layout;
use focal_plane::paf::{Paf, PafError};
use focal_plane::sizes::{MAX_PLATE_RADIUS_MM, MIN_CENTRE_DISTANCE_MM};
use focal_plane::targets::TargetSet;

/// A shared MOONS data file, or `None` (the test is skipped) where ../shared is absent.
fn shared(rel: &str) -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data/moons")
        .join(rel);
    if p.exists() {
        Some(p)
    } else {
        eprintln!("skipped: {} absent", p.display());
        None
    }
}

const REAL: &str = "layout/mpmcfgINSfps_2016_07_25.cfg";

/// The common parameters of a small layout (the 2016 values).
const PARAMS: &str = "\
PAF.HDR.START;
PAF.TYPE \"Configuration\";
PAF.HDR.END;
INS.POS.LENGTH1 8.000;
INS.POS.LENGTH2 17.000;
INS.POS.WIDTH1 8.000;
INS.POS.WIDTH2 4.000;
INS.POS.LOW1 -180.000;
INS.POS.HIGH1 180.000;
INS.POS.LOW2 -180.000;
INS.POS.HIGH2 150.000;
INS.POS.MINDIST 4.000;
INS.POS.TOLER 20.000; # microns
INS.POS.CURVRAD 4212.000;
INS.POS.SAFETY 0.500;
";

/// One unit's keywords, centre in polar mm / degrees.
fn unit(id: &str, r: f64, theta: f64) -> String {
    format!(
        "INS.POS{id}.RFOCAL {r};
INS.POS{id}.THFOCAL {theta};
INS.POS{id}.ORIENT 0.0;
INS.POS{id}.COLUMN 17;
INS.POS{id}.ROW 20;
INS.POS{id}.SIM \"F\";
INS.POS{id}.LOCK \"F\";
INS.FIBRE{id}.HEALTH \"T\";
INS.FIBRE{id}.SPECTRO \"B\";
"
    )
}

/// A small layout: the parameters and units 2 (centre), 3 and 4 a pitch away.
fn small() -> String {
    format!(
        "{PARAMS}{}{}{}",
        unit("2", 0.0, 0.0),
        unit("3", 25.0, 30.0),
        unit("4", 25.0, 90.0)
    )
}

/// `text` with the value of `key` replaced (the line stays where it is).
fn set(text: &str, key: &str, value: &str) -> String {
    let mut found = false;
    let out: Vec<String> = text
        .lines()
        .map(|l| {
            if l.split_whitespace().next() == Some(key) {
                found = true;
                format!("{key} {value};")
            } else {
                l.to_string()
            }
        })
        .collect();
    assert!(found, "{key} not in the text");
    out.join("\n") + "\n"
}

/// The 1-based line of `key` in `text`.
fn line_of(text: &str, key: &str) -> usize {
    text.lines()
        .position(|l| l.split_whitespace().next() == Some(key))
        .unwrap_or_else(|| panic!("{key} not in the text"))
        + 1
}

fn read(text: &str) -> Result<Layout, PafError> {
    Layout::from_paf(&Paf::parse("hostile.cfg", text)?)
}

/// Reading `text` fails at the line of `key`, and the message says all of `says`.
fn refused(case: &str, text: &str, key: &str, says: &[&str]) {
    let e = match read(text) {
        Ok(_) => panic!("{case}: read"),
        Err(e) => e,
    };
    let shown = e.to_string();
    let line = line_of(text, key);
    assert_eq!(e.keyword.as_deref(), Some(key), "{case}: {shown}");
    assert_eq!(e.line, line, "{case}: {shown}");
    assert!(
        shown.starts_with(&format!("hostile.cfg:{line}: {key}: ")),
        "{case}: {shown}"
    );
    for s in says {
        assert!(shown.contains(s), "{case}: {shown:?} does not say {s:?}");
    }
}

#[test]
fn the_small_layout_reads() {
    let layout = read(&small()).unwrap();
    assert_eq!(layout.units.len(), 3);
}

#[test]
fn units_on_one_site_or_too_close_are_refused_naming_both() {
    let base = small();
    let l = |id: u32| line_of(&base, &format!("INS.POS{id}.RFOCAL"));
    // (case, RFOCAL and THFOCAL of unit 4, the unit it meets)
    let close = [
        ("same centre as 3", 25.0, 30.0, 3),
        ("same centre as 2", 0.0, 0.0, 2),
        ("same centre as 2, another angle", 0.0, 123.0, 2),
        ("4.4 mm from 3", 25.0, 40.0, 3),
        ("12.4 mm from 2", MIN_CENTRE_DISTANCE_MM - 0.1, 90.0, 2),
        ("a micron from 3", 25.001, 30.0, 3),
        ("θ −330 is 3's 30", 25.0, -330.0, 3),
    ];
    for (case, r, theta, other) in close {
        let text = set(
            &set(&base, "INS.POS4.RFOCAL", &r.to_string()),
            "INS.POS4.THFOCAL",
            &theta.to_string(),
        );
        refused(
            case,
            &text,
            "INS.POS4.RFOCAL",
            &[
                &format!("FPU {other} (line {})", l(other)),
                &format!("FPU 4 (line {})", l(4)),
                "12.5 mm",
            ],
        );
    }
    // Just beyond the bound, and at the pitch of the real grid, they read.
    for r in [MIN_CENTRE_DISTANCE_MM + 0.1, 24.9] {
        let text = set(&base, "INS.POS4.RFOCAL", &r.to_string());
        read(&text).unwrap_or_else(|e| panic!("{r} mm: {e}"));
    }
}

#[test]
fn a_camera_on_a_positioners_site_is_refused() {
    let text = format!(
        "{}INS.ACQ1.RFOCAL 25.0;\nINS.ACQ1.THFOCAL 30.0;\nINS.ACQ1.FOV 40;\nINS.ACQ1.COLUMN 3;\nINS.ACQ1.ROW 4;\n",
        small()
    );
    let pos = line_of(&text, "INS.POS3.RFOCAL");
    let acq = line_of(&text, "INS.ACQ1.RFOCAL");
    refused(
        "camera on 3",
        &text,
        "INS.ACQ1.RFOCAL",
        &[
            &format!("FPU 3 (line {pos})"),
            &format!("acquisition camera 1 (line {acq})"),
        ],
    );
}

#[test]
fn a_unit_written_twice_under_two_spellings_is_refused() {
    // `INS.POS03` would be a second unit 3.
    let text = format!("{}{}", small(), unit("03", 50.0, 0.0));
    refused(
        "POS03",
        &text,
        "INS.POS03.RFOCAL",
        &["`03` is not a unit number"],
    );
    let text = format!("{}{}", small(), unit("4294967296", 50.0, 0.0));
    refused(
        "id beyond u32",
        &text,
        "INS.POS4294967296.RFOCAL",
        &["`4294967296` is not a unit number"],
    );
}

#[test]
fn tolerances_and_paddings_must_be_positive_and_finite() {
    let base = small();
    for (key, bad, says) in [
        ("INS.POS.TOLER", "0", "tolerance 0 µm"),
        ("INS.POS.TOLER", "-0", "tolerance -0 µm"),
        ("INS.POS.TOLER", "-20", "tolerance -20 µm"),
        ("INS.POS.TOLER", "1e9", "0 < TOLER ≤ 1000 µm"),
        ("INS.POS.TOLER", "NaN", "`NaN` is not a number"),
        ("INS.POS.TOLER", "inf", "`inf` is not a number"),
        ("INS.POS.TOLER", "1e400", "`1e400` is not a number"),
        ("INS.POS.SAFETY", "0", "padding 0 mm"),
        ("INS.POS.SAFETY", "-0.5", "padding -0.5 mm"),
        ("INS.POS.SAFETY", "1e-300", "0.01 ≤ SAFETY"),
        ("INS.POS.SAFETY", "-inf", "`-inf` is not a number"),
        ("INS.POS.MINDIST", "0", "size 0 mm"),
        ("INS.POS.CURVRAD", "0", "radius of curvature 0 mm"),
        ("INS.POS.CURVRAD", "-4212", "radius of curvature -4212 mm"),
        ("INS.POS.CURVRAD", "1e300", "CURVRAD ≤ 1000000 mm"),
    ] {
        let text = set(&base, key, bad);
        refused(&format!("{key} {bad}"), &text, key, &[says]);
    }
    // The optional keywords of the 2015 files, when present.
    for (key, bad, says) in [
        ("INS.POS.PSCALE", "0", "plate scale 0″/mm"),
        ("INS.POS.FPDIAM", "-864", "focal-plane diameter -864 mm"),
        ("INS.POS.MAXSTEP", "0", "0 outside 1..=65535"),
        (
            "INS.POS.MAXSTEP",
            "1e20",
            "1e20 is too large for an exact integer",
        ),
        (
            "INS.POS.MAXSTEP",
            "99999999999999999999",
            "1e20 is too large",
        ),
        ("INS.POS.MAXSTEP", "4294967424", "outside 1..=65535"),
        ("INS.POS.MAXSTEP", "12.5", "is not an integer"),
    ] {
        let text = format!("{base}{key} {bad};\n");
        refused(&format!("{key} {bad}"), &text, key, &[says]);
    }
    let speeds = "INS.POS.SLOW1 0.73;\nINS.POS.FAST1 2.78;\nINS.POS.CHANGE1 0.4;\n\
                  INS.POS.SLOW2 0.98;\nINS.POS.FAST2 3.75;\nINS.POS.CHANGE2 0.4;\n\
                  INS.POS.DEF1 0;\nINS.POS.DEF2 0;\n";
    let with_speeds = format!("{base}{speeds}");
    read(&with_speeds).unwrap();
    for (key, bad, says) in [
        ("INS.POS.SLOW1", "0", "speed 0 RPM"),
        ("INS.POS.SLOW2", "5", "SLOW2 ≤ FAST2"),
        ("INS.POS.FAST1", "1e9", "FAST1 ≤ 1000 RPM"),
        ("INS.POS.CHANGE2", "0", "relative change 0"),
        ("INS.POS.DEF2", "170", "default angle 170°"),
    ] {
        let text = set(&with_speeds, key, bad);
        refused(&format!("{key} {bad}"), &text, key, &[says]);
    }
}

#[test]
fn centres_off_the_plate_are_refused_naming_the_fpu() {
    let base = small();
    let bound = format!("0 ≤ RFOCAL ≤ {MAX_PLATE_RADIUS_MM} mm");
    for (key, bad, says) in [
        (
            "INS.POS3.RFOCAL",
            "1e300",
            "FPU 3: centre radius 1e300 mm is off the plate",
        ),
        (
            "INS.POS3.RFOCAL",
            "1500.5",
            "FPU 3: centre radius 1500.5 mm",
        ),
        ("INS.POS3.RFOCAL", "-25", "FPU 3: centre radius -25 mm"),
        ("INS.POS3.RFOCAL", "nan", "`nan` is not a number"),
        ("INS.POS4.THFOCAL", "1e300", "FPU 4: centre angle 1e300°"),
        ("INS.POS4.THFOCAL", "-inf", "`-inf` is not a number"),
        ("INS.POS4.ORIENT", "1e20", "orientation 1e20°"),
    ] {
        let text = set(&base, key, bad);
        let also = if key.ends_with("RFOCAL") && bad != "nan" {
            bound.as_str()
        } else {
            says
        };
        refused(&format!("{key} {bad}"), &text, key, &[says, also]);
    }
    let fibre = format!("{base}INS.FIBRE3.RFOCAL 1e300;\nINS.FIBRE3.THFOCAL 0;\n");
    refused(
        "fibre",
        &fibre,
        "INS.FIBRE3.RFOCAL",
        &["fibre radius 1e300 mm"],
    );
    let camera = format!(
        "{base}INS.ACQ1.RFOCAL 1e300;\nINS.ACQ1.THFOCAL 0;\nINS.ACQ1.FOV 40;\nINS.ACQ1.COLUMN 3;\nINS.ACQ1.ROW 4;\n"
    );
    refused(
        "camera",
        &camera,
        "INS.ACQ1.RFOCAL",
        &["acquisition camera 1: centre radius 1e300 mm"],
    );
    let camera = set(&set(&camera, "INS.ACQ1.RFOCAL", "300"), "INS.ACQ1.FOV", "0");
    refused("camera fov", &camera, "INS.ACQ1.FOV", &["field of view 0″"]);
    // A sphere smaller than the plate: the farthest centre is named.
    let far = set(&base, "INS.POS3.RFOCAL", "1400");
    read(&far).unwrap();
    let text = set(&far, "INS.POS.CURVRAD", "1000");
    refused(
        "CURVRAD below the farthest centre",
        &text,
        "INS.POS.CURVRAD",
        &[&format!(
            "FPU 3 at 1400.000 mm (line {})",
            line_of(&text, "INS.POS3.RFOCAL")
        )],
    );
}

#[test]
fn integers_never_wrap_or_round() {
    let base = small();
    for (key, bad, says) in [
        // 2³² + 1 wrapped to 1 in an `as i32`.
        (
            "INS.POS3.COLUMN",
            "4294967297",
            "4294967297 outside 0..=1000",
        ),
        ("INS.POS3.COLUMN", "-1", "-1 outside 0..=1000"),
        ("INS.POS3.COLUMN", "1e300", "too large for an exact integer"),
        // 2⁵³ + 1 is not a double: read as a number it would silently become 2⁵³; as
        // digits it is read exactly, and refused for its size.
        (
            "INS.POS4.ROW",
            "9007199254740993",
            "9007199254740993 outside 0..=1000",
        ),
        (
            "INS.POS4.ROW",
            "9.007199254740993e15",
            "too large for an exact integer",
        ),
        ("INS.POS4.ROW", "2.5", "2.5 is not an integer"),
        ("INS.POS4.ROW", "0x10", "`0x10` is not a number"),
    ] {
        let text = set(&base, key, bad);
        refused(&format!("{key} {bad}"), &text, key, &[says]);
    }
}

/// The generated grid, written as a PAF file, reads back with every unit in place.
#[test]
fn the_generated_grid_written_as_a_layout_file_reads() {
    let g = grid::moons_like();
    let mut text = String::from("PAF.HDR.START;\nPAF.HDR.END;\n");
    for (k, v) in &g.params.all {
        text += &format!("INS.POS.{k} {v};\n");
    }
    for a in &g.acquisition {
        let id = a.id;
        text += &format!(
            "INS.ACQ{id}.RFOCAL {};\nINS.ACQ{id}.THFOCAL {};\nINS.ACQ{id}.FOV {};\nINS.ACQ{id}.COLUMN {};\nINS.ACQ{id}.ROW {};\n",
            a.centre.norm(),
            a.centre.angle_deg(),
            a.fov_arcsec,
            a.column,
            a.row
        );
    }
    for u in &g.units {
        let id = u.id;
        let f = u.fibre_default.unwrap();
        text += &unit(&id.to_string(), u.centre.norm(), u.centre.angle_deg())
            .replace("COLUMN 17", &format!("COLUMN {}", u.column))
            .replace("ROW 20", &format!("ROW {}", u.row));
        text += &format!(
            "INS.FIBRE{id}.RFOCAL {};\nINS.FIBRE{id}.THFOCAL {};\n",
            f.norm(),
            f.angle_deg()
        );
    }
    let read = read(&text).unwrap();
    assert_eq!(read.units.len(), g.units.len());
    assert_eq!(read.acquisition.len(), g.acquisition.len());
    for (a, b) in read.units.iter().zip(&g.units) {
        assert_eq!((a.id, a.column, a.row), (b.id, b.column, b.row));
        assert!(a.centre.distance(b.centre) < 1e-9, "unit {}", a.id);
    }
}

#[test]
fn the_real_layout_still_reads() {
    let Some(p) = shared(REAL) else { return };
    let layout = Layout::read(&p).unwrap();
    assert_eq!(layout.units.len(), 1051);
    for n in [2, 3, 4, 5, 6, 19] {
        let Some(p) = shared(&format!("testcases/config_{n}fp_cases.cfg")) else {
            return;
        };
        Layout::read(&p).unwrap_or_else(|e| panic!("{e}"));
    }
}

// --- Byte-order marks -------------------------------------------------------------------

const BOM: &str = "\u{feff}";

/// A scratch file under the system's temporary directory, removed on drop.
struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str, content: &str) -> Scratch {
        let p = std::env::temp_dir().join(format!("focal-plane-bom-{}-{name}", std::process::id()));
        std::fs::write(&p, content).unwrap();
        Scratch(p)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

#[test]
fn a_layout_with_a_byte_order_mark_reads() {
    let text = small();
    let plain = read(&text).unwrap();
    let marked = read(&format!("{BOM}{text}")).unwrap();
    assert_eq!(plain, marked);
    // Through the file reader too, and a BOM before a comment on line 1.
    let file = Scratch::new("small.cfg", &format!("{BOM}# comment\n{text}"));
    let from_file = Layout::read(&file.0).unwrap();
    assert_eq!(from_file.units, plain.units);
    // One mark is dropped, not every one: a second is text, and an error on line 1.
    let e = read(&format!("{BOM}{BOM}{text}")).unwrap_err();
    assert_eq!(e.line, 1, "{e}");
    // The real file with a mark.
    let Some(p) = shared(REAL) else { return };
    let real = std::fs::read_to_string(&p).unwrap();
    let a = Layout::from_paf(&Paf::parse("r.cfg", &real).unwrap()).unwrap();
    let b = Layout::from_paf(&Paf::parse("r.cfg", &format!("{BOM}{real}")).unwrap()).unwrap();
    assert_eq!(a, b);
}

#[test]
fn target_files_with_a_byte_order_mark_read() {
    let g = grid::moons_like();
    let u = &g.units[0];
    // The short test-case form, by text and by file.
    let short = format!("{} 10 20 R 1\n", u.id);
    let plain = TargetSet::parse_moons("t.txt", &short, &g).unwrap();
    assert_eq!(plain.targets.len(), 1);
    assert_eq!(
        TargetSet::parse_moons("t.txt", &format!("{BOM}{short}"), &g).unwrap(),
        plain
    );
    let file = Scratch::new("short.txt", &format!("{BOM}{short}"));
    assert_eq!(TargetSet::read(&file.0, &g).unwrap(), plain);
    // The 7-column field form (the "`\u{feff}25.2587` is not a number").
    let full = format!(
        "{} {} {} {} 0 1 1\n",
        u.centre.norm(),
        u.centre.angle_deg(),
        u.centre.norm() + 3.0,
        u.centre.angle_deg()
    );
    let plain = TargetSet::parse_moons("f.txt", &full, &g).unwrap();
    assert_eq!(plain.targets.len(), 1);
    let file = Scratch::new("full.txt", &format!("{BOM}{full}"));
    assert_eq!(TargetSet::read(&file.0, &g).unwrap(), plain);
    // Our JSON, by text and by file (it was read as MOONS text).
    let json = focal_plane::generate::stare(&g, 1.718, 5.0, 7).to_json();
    let plain = TargetSet::from_json("s.json", &json, &g).unwrap();
    assert_eq!(
        TargetSet::from_json("s.json", &format!("{BOM}{json}"), &g).unwrap(),
        plain
    );
    let file = Scratch::new("set.json", &format!("{BOM}{json}"));
    assert_eq!(TargetSet::read(&file.0, &g).unwrap(), plain);
    // A real field with a mark.
    let Some(p) = shared("fields/field_1.txt") else {
        return;
    };
    let Some(l) = shared(REAL) else { return };
    let real = Layout::read(&l).unwrap();
    let text = std::fs::read_to_string(&p).unwrap();
    let a = TargetSet::parse_moons("f1", &text, &real).unwrap();
    let b = TargetSet::parse_moons("f1", &format!("{BOM}{text}"), &real).unwrap();
    assert_eq!(a, b);
}
