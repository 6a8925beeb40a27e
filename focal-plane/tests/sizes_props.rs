//! Any layout whose sizes pass the read-time check builds its avoidance zones: the check
//! of `focal_plane::sizes` is enough for the zone builder (which used to panic on a
//! degenerate polygon), for both file generations.

use std::path::PathBuf;

use focal_plane::layout::Layout;
use focal_plane::paf::Paf;
use focal_plane::zones::ZoneSet;
use proptest::prelude::*;

fn text(rel: &str) -> String {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data/moons")
        .join(rel);
    std::fs::read_to_string(p).unwrap()
}

/// `text` with each `(key, value)` replaced.
fn with(text: &str, values: &[(&str, f64)]) -> String {
    text.lines()
        .map(|l| {
            for (k, v) in values {
                if l.starts_with(&format!("INS.POS.{k} ")) {
                    return format!("INS.POS.{k} {v:e};");
                }
            }
            l.to_string()
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// A size as a user might write it: mostly ordinary, sometimes zero, tiny, huge or negative.
fn size() -> impl Strategy<Value = f64> {
    prop_oneof![
        1 => Just(0.0),
        1 => 1e-15f64..1e-3,
        6 => 0.01f64..25.0,
        1 => 1e3f64..1e25,
        1 => -30.0f64..0.0,
    ]
}

const KEYS: [&str; 20] = [
    "LENGTH1", "LENGTH2", "WIDTH1", "WIDTH2", "MINDIST", "SAFETY", "B1", "B2", "B3", "B4", "TB2",
    "TB3", "TW1", "TW2", "DL", "DW", "D1", "D2", "W3", "W4",
];

proptest! {
    #![proptest_config(ProptestConfig { cases: 150, ..ProptestConfig::default() })]

    /// One to four sizes of a real file changed; if the file still reads, its zones build.
    #[test]
    fn a_layout_that_reads_builds_its_zones(
        file in prop_oneof![
            Just("layout/mpmcfgINSfps_2016_07_25.cfg"),
            Just("testcases/config_2fp_cases.cfg"),
        ],
        changes in proptest::collection::vec((0..KEYS.len(), size()), 1..5),
    ) {
        let values: Vec<(&str, f64)> = changes.iter().map(|&(k, v)| (KEYS[k], v)).collect();
        let paf = Paf::parse("p.cfg", &with(&text(file), &values)).unwrap();
        if let Ok(layout) = Layout::from_paf(&paf) {
            prop_assert!(ZoneSet::from_params(&layout.params).is_ok());
        }
    }
}
