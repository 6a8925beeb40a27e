//! The gateway of each TX line. The driver's TX log does not name it (spec: the gateway
//! follows from the TCP connection used); it is derived here, and said to be ambiguous
//! where it cannot be:
//!
//! 1. a unicast command goes to the one gateway whose bus carries that FPU among the
//!    grid's `fpus` (spec §1 mapping) — with several candidates, the gateway of the RX
//!    reply with the same bus, FPU, sequence number and code (within 60 s) decides, then
//!    the gateway of that FPU's other, decided commands;
//! 2. SYNC triggers go to gateway 0 only; the n-th COBk / MSKk configuration message goes
//!    to gateway n (the driver configures them in connect() order);
//! 3. a DELY goes with the command that follows it;
//! 4. a per-bus broadcast goes to the one gateway with FPUs on that bus, if only one has.

use std::collections::HashMap;

use focal_plane::canmap::{CanAddress, MAX_GATEWAYS};
use gateway_sim::capture::Direction;

use super::entry::{Entry, GatewayOf};

/// Nanoseconds a reply may follow its command (the driver's longest time-out).
const REPLY_WINDOW_NS: u64 = 60_000_000_000;

fn candidates(bus: u8, node: u8, fpus: usize) -> Vec<usize> {
    (0..MAX_GATEWAYS)
        .filter(|&g| {
            let a = CanAddress {
                gateway: g as u8,
                bus,
                can_id: node,
            };
            if node == 0 {
                // A broadcast: gateways with any FPU on this bus.
                (1..=76).any(|n| {
                    CanAddress { can_id: n, ..a }
                        .fpu()
                        .is_some_and(|f| f < fpus)
                })
            } else {
                a.fpu().is_some_and(|f| f < fpus)
            }
        })
        .collect()
}

/// What matches a reply to its command: bus, FPU CAN id, sequence number, code.
type ReplyKey = (u8, u8, u8, u8);

fn key(e: &Entry) -> Option<ReplyKey> {
    Some((e.bus, e.node()?, *e.payload.first()?, e.code()?))
}

/// Decides the gateway of every TX entry of `entries` (in time order) for a grid of
/// `fpus` FPUs.
pub fn resolve(entries: &mut [Entry], fpus: usize) {
    // RX replies by (bus, FPU, seq, code): their times and gateways.
    let mut replies: HashMap<ReplyKey, Vec<(u64, usize)>> = HashMap::new();
    for e in entries.iter() {
        if let (Direction::FromFpu, Some(g), Some(k)) = (e.from, e.gateway.gateway(), key(e)) {
            replies.entry(k).or_default().push((e.ns, g));
        }
    }
    let mut seen_config: HashMap<u8, usize> = HashMap::new();
    let mut by_fpu: HashMap<(u8, u8), Option<usize>> = HashMap::new();
    for e in entries.iter_mut() {
        if e.from != Direction::FromGateway
            || e.gateway != GatewayOf::Ambiguous(Vec::new())
            || e.interface.is_some()
        {
            continue;
        }
        e.gateway = match e.bus {
            7 => GatewayOf::Derived {
                gateway: 0,
                how: "SYNC triggers go to gateway 0",
            },
            8..=0x0B => {
                let n = seen_config.entry(e.bus).or_insert(0);
                *n += 1;
                if *n <= MAX_GATEWAYS {
                    GatewayOf::Derived {
                        gateway: *n - 1,
                        how: "SYNC configuration goes to each gateway in turn",
                    }
                } else {
                    GatewayOf::Ambiguous((0..MAX_GATEWAYS).collect())
                }
            }
            6 => GatewayOf::Ambiguous(Vec::new()), // decided with the next command below
            b if b >= 5 => GatewayOf::Ambiguous((0..MAX_GATEWAYS).collect()),
            b => {
                let node = e.node().unwrap_or(0);
                let c = candidates(b, node, fpus);
                let answered = key(e).and_then(|k| {
                    replies.get(&k)?.iter().find_map(|&(t, g)| {
                        (t >= e.ns && t - e.ns <= REPLY_WINDOW_NS && c.contains(&g)).then_some(g)
                    })
                });
                match (answered, c.as_slice()) {
                    (Some(g), _) if c.len() > 1 => {
                        if node > 0 {
                            let slot = by_fpu.entry((b, node)).or_insert(Some(g));
                            if *slot != Some(g) {
                                *slot = None; // contradicting replies: no inheritance
                            }
                        }
                        GatewayOf::Derived {
                            gateway: g,
                            how: "from the reply",
                        }
                    }
                    (_, [g]) => GatewayOf::Derived {
                        gateway: *g,
                        how: "by the FPU mapping",
                    },
                    _ => GatewayOf::Ambiguous(if c.is_empty() {
                        (0..MAX_GATEWAYS).collect()
                    } else {
                        c
                    }),
                }
            }
        };
    }
    // FPUs whose other commands were answered: the rest went to the same gateway.
    for e in entries.iter_mut() {
        if let (GatewayOf::Ambiguous(_), Direction::FromGateway, Some(node)) =
            (&e.gateway, e.from, e.node())
            && node > 0
            && e.interface.is_none()
            && let Some(Some(g)) = by_fpu.get(&(e.bus, node))
        {
            e.gateway = GatewayOf::Derived {
                gateway: *g,
                how: "as the FPU's answered commands",
            };
        }
    }
    // A DELY goes with the next command.
    for k in (0..entries.len()).rev() {
        if entries[k].bus == 6 && entries[k].from == Direction::FromGateway {
            let next = entries[k + 1..]
                .iter()
                .find(|e| e.from == Direction::FromGateway && e.bus != 6)
                .map(|e| e.gateway.clone());
            entries[k].gateway = match next {
                Some(GatewayOf::Named(g) | GatewayOf::Derived { gateway: g, .. }) => {
                    GatewayOf::Derived {
                        gateway: g,
                        how: "with the command it precedes",
                    }
                }
                Some(a) => a,
                None => GatewayOf::Ambiguous((0..MAX_GATEWAYS).collect()),
            };
        }
    }
}
