//! The SocketCAN backend on real `vcan` interfaces. The host kernel here has no CAN, so
//! this runs inside a throwaway qemu VM (`.ci/vm/vm-test.sh gateway-sim --test vcan`,
//! called by `.ci/run`); on the host it is ignored.

#![cfg(target_os = "linux")]

use std::time::{Duration, Instant};

use focal_plane::canmap::CanAddress;
use focal_plane::grid;
use fpu_firmware::ethercan::{self, Decoder};
use fpu_firmware::wire::{
    Code, ErrorCode, FpuState, MessageCode, NodeId, Reply, ReplyBody, Request, SegmentFlags,
    SegmentWord,
};
use gateway_sim::GridConfig;
use gateway_sim::vcan::VcanGrid;

struct Driver {
    grid: VcanGrid,
    decoder: Decoder,
    replies: Vec<Reply>,
}

impl Driver {
    fn raw(&mut self, raw: &[u8]) {
        let mut out = heapless::Vec::new();
        ethercan::encode(raw, &mut out).unwrap();
        self.grid.client_send(0, &out);
    }

    fn request(&mut self, fpu: usize, seq: u8, request: Request) {
        let a = CanAddress::of(fpu).unwrap();
        let raw = ethercan::raw_request(a.bus, NodeId::new(a.can_id).unwrap(), seq, request);
        self.raw(&raw);
    }

    /// Runs until `n` replies with `code` have arrived (10 s at most under emulation).
    fn wait_for(&mut self, code: u8, n: usize) -> Vec<Reply> {
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            self.grid.run_for(Duration::from_millis(5)).unwrap();
            for b in self.grid.client_take(0) {
                if let Some(raw) = self.decoder.push(b) {
                    self.replies.push(Reply::parse(&raw[3..]).unwrap());
                }
            }
            let got: Vec<Reply> = self
                .replies
                .iter()
                .filter(|r| r.code == code)
                .cloned()
                .collect();
            if got.len() >= n || Instant::now() > deadline {
                self.replies.retain(|r| r.code != code);
                return got;
            }
        }
    }
}

#[test]
#[ignore = "needs Linux CAN: run inside the VM by .ci/vm/vm-test.sh"]
fn gateway_and_thirty_fpus_on_vcan_ping_datum_and_move() {
    let iface = "simcan0";
    let _ = socketcan::CanInterface::open(iface).and_then(|i| i.delete().map_err(|(_, e)| e));
    let i =
        socketcan::CanInterface::create_vcan(iface, None).expect("create vcan (root, CAN modules)");
    i.bring_up().expect("bring up");
    let layout = grid::moons_like().central(30);
    let grid = VcanGrid::new(&layout, GridConfig::default(), &[iface.to_string()]).unwrap();
    let mut d = Driver {
        grid,
        decoder: Decoder::new(),
        replies: Vec::new(),
    };
    for f in 0..30 {
        d.request(f, 1, Request::PingFpu);
    }
    let pings = d.wait_for(Code::PingFpu.get(), 30);
    assert_eq!(pings.len(), 30);
    for f in 0..30 {
        d.request(f, 2, Request::FindDatum(Default::default()));
    }
    let datums = d.wait_for(MessageCode::FinishedDatum.get(), 30);
    assert_eq!(datums.len(), 30);
    assert!(
        datums
            .iter()
            .all(|r| r.state_and_error() == Some((FpuState::AtDatum, ErrorCode::Ok)))
    );
    let wf = [(62, 62), (150, 120), (250, 200), (150, 120), (62, 62)];
    for (k, &(a, b)) in wf.iter().enumerate() {
        for f in 0..30 {
            let flags = SegmentFlags {
                first: k == 0,
                last: k + 1 == wf.len(),
                confirm: k == 0 || k + 1 == wf.len(),
            };
            d.request(
                f,
                3,
                Request::ConfigMotion {
                    flags,
                    alpha: SegmentWord::from_steps(a, 62).unwrap(),
                    beta: SegmentWord::from_steps(b, 62).unwrap(),
                },
            );
        }
        d.grid.run_for(Duration::from_millis(2)).unwrap();
    }
    let loaded = d.wait_for(Code::ConfigMotion.get(), 60);
    assert_eq!(
        loaded
            .iter()
            .filter(|r| r.state_and_error() == Some((FpuState::ReadyForward, ErrorCode::Ok)))
            .count(),
        30
    );
    d.raw(&[0x09, 0x00, 0x00, 0x01, 0x02]);
    d.raw(&[0x0B, 0x00, 0x00, 0x1F]);
    d.raw(&[0x07, 0x00, 0x00, 0x01]);
    let finished = d.wait_for(MessageCode::FinishedMotion.get(), 30);
    assert_eq!(finished.len(), 30);
    let net = wf.iter().fold((0, 0), |s, w| (s.0 + w.0, s.1 + w.1));
    for r in &finished {
        let ReplyBody::Standard {
            state,
            error,
            alpha,
            beta,
        } = r.body
        else {
            panic!()
        };
        assert_eq!(
            (state, error, (alpha, beta)),
            (FpuState::Resting, ErrorCode::Ok, net)
        );
    }
    println!("vcan: 30 FPUs pinged, datumed and moved to {net:?} over SocketCAN");
    let _ = i.delete();
}
