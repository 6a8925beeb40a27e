//! PAF text → layout → zones: errors, never panics.
#![no_main]

use focal_plane::layout::Layout;
use focal_plane::paf::Paf;
use focal_plane::zones::ZoneSet;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(paf) = Paf::parse("fuzz.cfg", text) {
        if let Ok(layout) = Layout::from_paf(&paf) {
            let _ = ZoneSet::from_params(&layout.params);
        }
    }
});
