//! Two `candump -l` logs of the same run compared bus by bus: the same frames in the same
//! order on every bus, timestamps aside. This is how our writer is held to the real
//! `candump` of can-utils (CI runs both on the SocketCAN backend's vcan interfaces).
//!
//! The logs may name the buses differently (ours `gw0-can3`, the real tool the kernel's
//! interface, e.g. `vcan3`); each comes with its own name → global bus mapping. Only the
//! order within a bus is compared: frames of different buses are concurrent, and the two
//! tools need not interleave them alike.

use std::collections::BTreeMap;

use fpu_firmware::wire::CanFrame;

use super::candump::parse_line;

/// One log's frames by global bus, each with its 1-based line.
pub type ByBus = BTreeMap<usize, Vec<(usize, CanFrame)>>;

/// The frames of a candump log by bus; `bus_of` names the bus of an interface. An
/// unreadable line or an interface of no bus is an error naming the line.
pub fn frames_by_bus(log: &str, bus_of: impl Fn(&str) -> Option<usize>) -> Result<ByBus, String> {
    let mut by_bus = ByBus::new();
    for (i, text) in log.lines().enumerate() {
        if text.trim().is_empty() {
            continue;
        }
        let l = parse_line(text).map_err(|e| format!("line {}: {e}", i + 1))?;
        let bus = bus_of(&l.interface).ok_or_else(|| {
            format!(
                "line {}: interface {} is none of the grid's buses",
                i + 1,
                l.interface
            )
        })?;
        by_bus.entry(bus).or_default().push((i + 1, l.frame));
    }
    Ok(by_bus)
}

/// `id#data`, as candump writes a frame.
fn text(f: &CanFrame) -> String {
    let data: String = f.payload().iter().map(|b| format!("{b:02X}")).collect();
    format!("{:03X}#{data}", f.raw_id())
}

/// Checks that `ours` and `reference` hold the same frames in the same order on every
/// bus; the frames per bus on success. The error names the bus (by `name`), the first
/// frame that differs and its line in each log.
pub fn same_frames_per_bus(
    ours: &ByBus,
    reference: &ByBus,
    name: impl Fn(usize) -> String,
) -> Result<BTreeMap<usize, usize>, String> {
    let empty = Vec::new();
    let mut agreed = BTreeMap::new();
    for &bus in ours.keys().chain(reference.keys()) {
        let a = ours.get(&bus).unwrap_or(&empty);
        let b = reference.get(&bus).unwrap_or(&empty);
        for k in 0..a.len().max(b.len()) {
            match (a.get(k), b.get(k)) {
                (Some(x), Some(y)) if x.1 == y.1 => {}
                (Some(x), Some(y)) => {
                    return Err(format!(
                        "bus {}: frame {} differs: ours (line {}) {}, the reference (line {}) {}",
                        name(bus),
                        k + 1,
                        x.0,
                        text(&x.1),
                        y.0,
                        text(&y.1)
                    ));
                }
                (Some(x), None) => {
                    return Err(format!(
                        "bus {}: ours has {} frames, the reference {}; the first extra: line {} {}",
                        name(bus),
                        a.len(),
                        b.len(),
                        x.0,
                        text(&x.1)
                    ));
                }
                (None, Some(y)) => {
                    return Err(format!(
                        "bus {}: ours has {} frames, the reference {}; the first missing: reference line {} {}",
                        name(bus),
                        a.len(),
                        b.len(),
                        y.0,
                        text(&y.1)
                    ));
                }
                (None, None) => unreachable!("k is below the longer length"),
            }
        }
        agreed.insert(bus, a.len());
    }
    Ok(agreed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::parse_bus_name;

    fn vcan(name: &str) -> Option<usize> {
        name.strip_prefix("vcan")?.parse().ok()
    }

    const OURS: &str = "(1.000001) gw0-can0 301#0107\n(1.000002) gw0-can1 302#0107\n\
                        (1.000003) gw0-can0 381#0100\n(1.000004) gw0-can1 382#\n";

    #[test]
    fn same_frames_per_bus_whatever_the_interleaving_and_times() {
        let real = "(9.5) vcan1 302#0107\n(9.6) vcan0 301#0107\n\n\
                    (9.7) vcan1 382#\n(9.8) vcan0 381#0100 R\n";
        let real = real.replace(".5)", ".500000)").replace(".6)", ".600000)");
        let real = real.replace(".7)", ".700000)").replace(".8)", ".800000)");
        let ours = frames_by_bus(OURS, parse_bus_name).unwrap();
        let theirs = frames_by_bus(&real, vcan).unwrap();
        let agreed = same_frames_per_bus(&ours, &theirs, |b| b.to_string()).unwrap();
        assert_eq!(agreed, BTreeMap::from([(0, 2), (1, 2)]));
    }

    #[test]
    fn a_frame_out_of_order_or_missing_is_named_with_its_lines() {
        let ours = frames_by_bus(OURS, parse_bus_name).unwrap();
        let swapped = "(1.000000) vcan0 381#0100\n(1.000000) vcan0 301#0107\n\
                       (1.000000) vcan1 302#0107\n(1.000000) vcan1 382#\n";
        let e = same_frames_per_bus(&ours, &frames_by_bus(swapped, vcan).unwrap(), |b| {
            format!("gw0-can{b}")
        })
        .unwrap_err();
        assert_eq!(
            e,
            "bus gw0-can0: frame 1 differs: ours (line 1) 301#0107, the reference (line 1) 381#0100"
        );
        let short = "(1.000000) vcan0 301#0107\n(1.000000) vcan0 381#0100\n\
                     (1.000000) vcan1 302#0107\n";
        let e = same_frames_per_bus(&ours, &frames_by_bus(short, vcan).unwrap(), |b| {
            b.to_string()
        })
        .unwrap_err();
        assert!(
            e.contains("bus 1: ours has 2 frames, the reference 1"),
            "{e}"
        );
        assert!(e.contains("line 4 382#"), "{e}");
    }

    #[test]
    fn an_interface_of_no_bus_or_a_bad_line_is_an_error() {
        let e = frames_by_bus("(1.000000) can7 301#01\n", vcan).unwrap_err();
        assert_eq!(e, "line 1: interface can7 is none of the grid's buses");
        let e = frames_by_bus("\n301#01\n", vcan).unwrap_err();
        assert!(e.starts_with("line 2: not a candump -l line"), "{e}");
    }
}
