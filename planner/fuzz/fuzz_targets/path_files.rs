//! Path files: errors, never panics; what parses re-serialises to itself.
#![no_main]

use planner::check::pathfile::PathFile;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(p) = PathFile::from_json(text) {
        assert_eq!(PathFile::from_json(&p.to_json()).unwrap(), p);
    }
});
