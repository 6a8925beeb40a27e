//! Interfaces the backend cannot use give errors that say what to do, never a panic.
//! Runs on any Linux host (the checks before any socket, and a missing interface: on a
//! kernel without CAN the socket itself fails, inside the VM the name does).

use gateway_sim::GridConfig;
use gateway_sim::vcan::{VcanError, VcanGrid};

fn error(fpus: usize, interfaces: &[&str]) -> VcanError {
    let layout = focal_plane::grid::moons_like().central(fpus);
    let names: Vec<String> = interfaces.iter().map(|s| s.to_string()).collect();
    match VcanGrid::new(&layout, GridConfig::default(), &names) {
        Ok(_) => panic!("{interfaces:?} accepted for {fpus} FPUs"),
        Err(e) => e,
    }
}

#[test]
fn too_few_interfaces_are_refused_with_how_many() {
    // 1062 FPUs fill 14 buses of 76 (the 15th is empty).
    let e = error(1062, &["vcan0", "vcan1"]);
    assert!(
        matches!(
            e,
            VcanError::Interfaces {
                needed: 14,
                given: 2
            }
        ),
        "{e:?}"
    );
    assert_eq!(
        e.to_string(),
        "14 buses need 14 CAN interfaces (--interfaces, one per bus, gateway 0 bus 0 first), 2 given"
    );
}

#[test]
fn one_interface_for_two_buses_is_refused() {
    let names: Vec<String> = (0..15)
        .map(|b| format!("vcan{}", if b == 7 { 2 } else { b }))
        .collect();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    let e = error(1062, &names);
    assert_eq!(
        e.to_string(),
        "CAN interface vcan2 is given for buses 2 and 7: each bus needs its own (their FPUs' CAN ids would collide)"
    );
}

#[test]
fn a_missing_interface_is_named() {
    let e = error(3, &["nosuchcan0"]);
    let VcanError::Open { interface, .. } = &e else {
        panic!("{e:?}")
    };
    assert_eq!(interface, "nosuchcan0");
    assert!(
        e.to_string()
            .starts_with("cannot open CAN interface nosuchcan0: "),
        "{e}"
    );
}
