//! The driver core fed arbitrary gateway bytes (a hostile or broken gateway): no panic.
#![no_main]

use controller::driver::{Driver, DriverConfig};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut d = Driver::new(DriverConfig::new(1051));
    d.connect();
    for (i, chunk) in data.chunks(64).enumerate() {
        d.receive(i % 3, chunk);
        d.set_time(i as u64 * 100);
        d.expire();
    }
    let _ = d.summary();
});
