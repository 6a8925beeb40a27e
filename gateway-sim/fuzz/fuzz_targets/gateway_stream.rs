//! A client sending arbitrary bytes to a simulated gateway with live FPUs: the gateway
//! resynchronises, the firmware answers or ignores, nothing panics.
#![no_main]

use gateway_sim::{Grid, GridConfig};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut g = Grid::new(focal_plane::grid::moons_like().central(3), GridConfig::default()).unwrap();
    for chunk in data.chunks(32) {
        g.client_send(0, chunk);
        g.advance(20_000);
        let _ = g.client_take(0);
    }
});
