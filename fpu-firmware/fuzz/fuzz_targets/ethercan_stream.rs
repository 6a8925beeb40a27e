//! The gateway TCP stream decoder and message parser on arbitrary bytes: no panic, every
//! decoded message re-frames to bytes that decode to itself.
#![no_main]

use fpu_firmware::ethercan::{self, ClientMessage, Decoder};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut d = Decoder::new();
    for &b in data {
        if let Some(raw) = d.push(b) {
            let _ = ClientMessage::parse(&raw);
            let mut out = heapless::Vec::new();
            ethercan::encode(&raw, &mut out).unwrap();
            let mut again = Decoder::new();
            let back: Vec<_> = out.iter().filter_map(|&b| again.push(b)).collect();
            assert_eq!(back.len(), 1);
            assert_eq!(back[0], raw);
        }
    }
});
