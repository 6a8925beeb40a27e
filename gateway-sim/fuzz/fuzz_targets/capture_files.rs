//! Capture files read back (`fps trace`): arbitrary bytes as a pcapng file and as candump
//! lines are refused or read, never a panic; what reads re-writes to the same frames.
#![no_main]

use gateway_sim::capture::pcapng::{self, Packet, PcapngWriter};
use gateway_sim::capture::{FrameSink, candump};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(packets) = pcapng::read(data) {
        let mut out = Vec::new();
        let names: Vec<String> = (0..15).map(gateway_sim::capture::bus_name).collect();
        let mut w = PcapngWriter::with_interfaces(&mut out, &names, 0).unwrap();
        for p in &packets {
            w.packet(&Packet {
                interface: 0,
                ns: p.ns,
                frame: &p.frame,
                flags: p.flags,
                comment: None,
            })
            .unwrap();
        }
        FrameSink::finish(&mut w).unwrap();
        drop(w);
        let again = pcapng::read(&out).unwrap();
        assert_eq!(again.len(), packets.len());
        for (a, b) in again.iter().zip(&packets) {
            assert_eq!(a.frame, b.frame);
        }
    }
    if let Ok(text) = std::str::from_utf8(data) {
        for line in text.lines() {
            let _ = candump::parse_line(line);
        }
    }
});
