//! Recording files: what parses re-serialises to itself; never a panic.
#![no_main]

use fps_app::record::RunRecording;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(r) = serde_json::from_str::<RunRecording>(text) {
        let again: RunRecording = serde_json::from_str(&serde_json::to_string(&r).unwrap()).unwrap();
        assert_eq!(again.frames, r.frames);
    }
});
