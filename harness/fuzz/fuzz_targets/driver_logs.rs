//! The real driver's trace logs (`fps trace`): arbitrary text is read or refused with a
//! line number inside the text, never a panic; gateways of what reads are then decided.
#![no_main]

use harness::trace::{Filter, driver_log, gateways, timeline};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    match driver_log::read(text) {
        Ok(mut entries) => {
            entries.sort_by_key(|e| e.ns);
            gateways::resolve(&mut entries, 1051);
            let _ = timeline(&entries, &Filter::default());
        }
        Err((line, _)) => assert!(line >= 1 && line <= text.lines().count()),
    }
});
