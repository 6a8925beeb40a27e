//! MOONS target files and our JSON target sets against the generated grid: errors, never
//! panics; and a leading byte-order mark changes nothing.
#![no_main]

use std::sync::OnceLock;

use focal_plane::layout::Layout;
use focal_plane::targets::TargetSet;
use focal_plane::text::BOM;
use libfuzzer_sys::fuzz_target;

fn layout() -> &'static Layout {
    static L: OnceLock<Layout> = OnceLock::new();
    L.get_or_init(focal_plane::grid::moons_like)
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let moons = TargetSet::parse_moons("fuzz.txt", text, layout());
    let json = TargetSet::from_json("fuzz.json", text, layout());
    if !text.starts_with(BOM) {
        let marked = format!("{BOM}{text}");
        assert_eq!(TargetSet::parse_moons("fuzz.txt", &marked, layout()), moons);
        assert_eq!(TargetSet::from_json("fuzz.json", &marked, layout()), json);
    }
});
