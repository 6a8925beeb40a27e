//! Captures of the buses: every frame reaches the sink with its bus, time and fate, and
//! the pcapng and candump files read back to the same frames.

mod common;

use std::sync::{Arc, Mutex};

use common::{Client, MS};
use focal_plane::grid;
use fpu_firmware::wire::{CanFrame, Request};
use gateway_sim::capture::candump::{self, CandumpWriter};
use gateway_sim::capture::pcapng::{self, PcapngWriter};
use gateway_sim::capture::{Captured, Direction, Fate, FrameSink, bus_name, parse_bus_name};
use gateway_sim::{Fault, Grid, GridConfig};

/// A sink keeping every frame, shared with the test.
#[derive(Clone, Default)]
struct Keep(Arc<Mutex<Vec<Captured>>>);

impl FrameSink for Keep {
    fn frame(&mut self, f: &Captured) {
        self.0.lock().unwrap().push(*f);
    }
    fn finish(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// A byte buffer shared with the test, for the writers.
#[derive(Clone, Default)]
struct Buf(Arc<Mutex<Vec<u8>>>);

impl std::io::Write for Buf {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(b);
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn every_frame_on_every_bus_reaches_the_sink_with_its_fate() {
    let mut g = Grid::new(grid::moons_like().central(7), GridConfig::default()).unwrap();
    let keep = Keep::default();
    g.capture = Some(Box::new(keep.clone()));
    let mut c = Client::new(&g);
    for f in 0..7 {
        c.request(&mut g, f, 1, Request::PingFpu);
    }
    c.run(&mut g, 20 * MS);
    g.apply(Fault::FrameLoss {
        bus: 0,
        probability: 1.0,
    });
    c.request(&mut g, 2, 2, Request::PingFpu);
    let heard = c.run(&mut g, 20 * MS);
    assert!(heard.is_empty());
    let frames = keep.0.lock().unwrap().clone();
    // Rows: frames from the gateway and from FPUs, delivered and lost.
    let count = |from: Direction, fate: Fate| {
        frames
            .iter()
            .filter(|f| f.from == from && f.fate == fate)
            .count()
    };
    assert_eq!(count(Direction::FromGateway, Fate::Delivered), 7);
    assert_eq!(count(Direction::FromFpu, Fate::Delivered), 7);
    assert_eq!(count(Direction::FromGateway, Fate::Lost), 1);
    assert!(
        frames.windows(2).all(|w| w[0].at <= w[1].at),
        "in time order"
    );
    assert!(frames.iter().all(|f| f.bus < 15));
}

#[test]
fn pcapng_and_candump_read_back_to_the_same_frames() {
    let ping = CanFrame::from_parts(0x301, &[1, 7]).unwrap();
    let reply = CanFrame::from_parts(0x101, &[1, 7, 0, 1, 0, 0, 0, 0]).unwrap();
    let frames = [
        Captured {
            at: 12_345,
            bus: 3,
            frame: ping,
            from: Direction::FromGateway,
            fate: Fate::Delivered,
        },
        Captured {
            at: 20_000,
            bus: 3,
            frame: reply,
            from: Direction::FromFpu,
            fate: Fate::Lost,
        },
        Captured {
            at: 30_000,
            bus: 14,
            frame: reply,
            from: Direction::FromFpu,
            fate: Fate::Corrupted { sent: ping, bit: 9 },
        },
    ];
    let epoch = 1_700_000_000_000_000_000;
    let (pb, cb) = (Buf::default(), Buf::default());
    let mut p = PcapngWriter::new(pb.clone(), 15, epoch).unwrap();
    let mut d = CandumpWriter::new(cb.clone(), epoch);
    for f in &frames {
        p.frame(f);
        d.frame(f);
    }
    p.finish().unwrap();
    d.finish().unwrap();
    let bytes = pb.0.lock().unwrap().clone();
    let read = pcapng::read(&bytes).unwrap();
    assert_eq!(read.len(), 3);
    for (r, f) in read.iter().zip(&frames) {
        assert_eq!(r.frame, f.frame);
        assert_eq!(r.interface, bus_name(f.bus));
        assert_eq!(parse_bus_name(&r.interface), Some(f.bus));
        assert_eq!(r.ns, epoch + f.at * 100);
    }
    assert_eq!(read[0].flags, pcapng::FLAG_OUTBOUND);
    assert_eq!(read[1].flags, pcapng::FLAG_INBOUND | pcapng::FLAG_CRC_ERROR);
    assert!(read[1].comments[0].contains("lost"));
    assert!(
        read[2].comments[0].contains("bit 1 of byte 1"),
        "{:?}",
        read[2]
    );
    let text = String::from_utf8(cb.0.lock().unwrap().clone()).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    // The lost frame is not in the candump log: nobody received it.
    assert_eq!(
        lines,
        [
            "(1700000000.001234) gw0-can3 301#0107",
            "(1700000000.003000) gw2-can4 101#0107000100000000"
        ]
    );
    let back = candump::parse_line(lines[0]).unwrap();
    assert_eq!(back.frame, ping);
    assert_eq!(back.interface, "gw0-can3");
    assert_eq!(back.ns, epoch + 1_234_000);

    // Damaged files: every cut of the file is refused with its block, never a panic.
    for cut in 1..bytes.len() {
        if let Err(e) = pcapng::read(&bytes[..cut]) {
            assert!(e.to_string().contains("block"), "{e}");
        } else {
            // Only cuts at a block boundary read (fewer packets).
            assert!(pcapng::read(&bytes[..cut]).unwrap().len() < 3);
        }
    }
    assert!(pcapng::read(b"not a capture at all").is_err());
}

#[test]
fn bad_candump_lines_say_what_is_wrong() {
    for (line, word) in [
        ("1700000000.000001 gw0-can0 301#01", "starts with"),
        ("(17.1) gw0-can0 301#01", "six digits"),
        ("(17.000001) gw0-can0", "no frame"),
        ("(17.000001) gw0-can0 12345678#01", "standard"),
        ("(17.000001) gw0-can0 301#0", "hex bytes"),
        ("(17.000001) gw0-can0 301#zz", "not hex"),
        ("(17.000001) gw0-can0 301#010203040506070809", "0..8"),
        ("(99999999999999999999.000001) gw0-can0 301#01", "seconds"),
        ("(17.000001) gw0-can0 301#01 junk", "`junk` after the frame"),
        ("(17.000001) gw0-can0 301#01 R T", "after the frame"),
    ] {
        let e = candump::parse_line(line).unwrap_err();
        assert!(e.contains(word), "{line}: {e}");
    }
    // A direction after the frame is candump's own.
    assert!(candump::parse_line("(17.000001) gw0-can0 301#01 R").is_ok());
}

/// The body of the `capture_files` fuzz target, also run here on a valid file's random
/// mutations: any bytes are refused or read, never a panic, and what reads re-writes to
/// the same frames.
fn read_rewrite(data: &[u8]) {
    if let Ok(packets) = pcapng::read(data) {
        let mut out = Vec::new();
        let names: Vec<String> = (0..15).map(bus_name).collect();
        let mut w = PcapngWriter::with_interfaces(&mut out, &names, 0).unwrap();
        for p in &packets {
            w.packet(&pcapng::Packet {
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
}

fn valid_capture() -> Vec<u8> {
    let b = Buf::default();
    let mut w = PcapngWriter::new(b.clone(), 15, 0).unwrap();
    for k in 0..4u64 {
        w.frame(&Captured {
            at: k * 1000,
            bus: k as usize,
            frame: CanFrame::from_parts(0x301, &[k as u8, 7]).unwrap(),
            from: Direction::FromGateway,
            fate: Fate::Delivered,
        });
    }
    w.finish().unwrap();
    b.0.lock().unwrap().clone()
}

proptest::proptest! {
    #[test]
    fn arbitrary_bytes_never_panic_the_readers(data in proptest::collection::vec(0u8..=255, 0..600)) {
        read_rewrite(&data);
    }

    #[test]
    fn mutated_captures_never_panic_the_reader(at in 0usize..2000, byte in 0u8..=255, cut in 0usize..2000) {
        let mut data = valid_capture();
        let n = data.len();
        data[at % n] = byte;
        data.truncate(n - cut % n);
        read_rewrite(&data);
    }
}

/// A sink of the TCP streams' messages, shared with the test.
#[derive(Clone, Default)]
struct KeepMessages(Arc<Mutex<Vec<gateway_sim::capture::GatewayMessage>>>);

impl FrameSink for KeepMessages {
    fn frame(&mut self, _: &Captured) {}
    fn gateway_message(&mut self, m: &gateway_sim::capture::GatewayMessage) {
        self.0.lock().unwrap().push(m.clone());
    }
    fn wants_gateway_messages(&self) -> bool {
        true
    }
    fn finish(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn the_gateways_tcp_streams_are_captured_both_ways_and_skipped_by_the_can_reader() {
    let mut g = Grid::new(grid::moons_like().central(3), GridConfig::default()).unwrap();
    let keep = KeepMessages::default();
    g.capture = Some(Box::new(keep.clone()));
    let mut c = Client::new(&g);
    c.configure_sync(&mut g);
    c.request(&mut g, 1, 5, Request::PingFpu);
    c.run(&mut g, 10 * MS);
    let got = keep.0.lock().unwrap().clone();
    // Rows: (gateway, to the gateway, raw message).
    let want: Vec<(usize, bool, Vec<u8>)> = (0..3)
        .flat_map(|gw| {
            [
                vec![0x08, 0, 0, 1, 3],
                vec![0x0A, 0, 0, 0x1F],
                vec![0x09, 0, 0, 1, 2],
                vec![0x0B, 0, 0, 0x1F],
            ]
            .map(|m| (gw, true, m))
        })
        .chain([
            (0, true, vec![0, 0x02, 0x03, 5, 7]),
            (0, false, vec![0, 0x02, 0x01, 5, 7, 0, 1, 0, 0, 0, 0]),
        ])
        .collect();
    let got: Vec<(usize, bool, Vec<u8>)> = got
        .into_iter()
        .map(|m| (m.gateway, m.to_gateway, m.raw))
        .collect();
    assert_eq!(got, want);

    // In a pcapng file they sit on gwG-tcp interfaces, which the CAN reader skips while
    // numbering packets as Wireshark does.
    let b = Buf::default();
    let mut w = PcapngWriter::with_tcp(b.clone(), 15, 3, 0).unwrap();
    w.gateway_message(&gateway_sim::capture::GatewayMessage {
        at: 1,
        gateway: 2,
        to_gateway: true,
        raw: vec![7, 0, 0, 1],
    });
    w.frame(&Captured {
        at: 2,
        bus: 0,
        frame: CanFrame::from_parts(0, &[1, 2]).unwrap(),
        from: Direction::FromGateway,
        fate: Fate::Delivered,
    });
    w.finish().unwrap();
    let read = pcapng::read(&b.0.lock().unwrap()).unwrap();
    assert_eq!(read.len(), 1);
    assert_eq!(read[0].number, 2);
    assert_eq!(read[0].interface, "gw0-can0");
}
