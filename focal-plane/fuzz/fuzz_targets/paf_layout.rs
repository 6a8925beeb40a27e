//! PAF text → layout → zones: errors, never panics; and a leading byte-order mark changes
//! nothing.
#![no_main]

use focal_plane::layout::Layout;
use focal_plane::paf::Paf;
use focal_plane::text::BOM;
use focal_plane::zones::ZoneSet;
use libfuzzer_sys::fuzz_target;

fn read(text: &str) -> Option<Layout> {
    Layout::from_paf(&Paf::parse("fuzz.cfg", text).ok()?).ok()
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let layout = read(text);
    if let Some(layout) = &layout {
        let _ = ZoneSet::from_params(&layout.params);
    }
    if !text.starts_with(BOM) {
        assert_eq!(read(&format!("{BOM}{text}")), layout);
    }
});
