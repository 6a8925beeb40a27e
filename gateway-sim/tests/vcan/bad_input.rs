//! Interfaces the backend cannot use give errors that say what to do, never a panic.
//! The checks before any socket run on any Linux host; a missing interface too (on a
//! kernel without CAN the socket itself fails; in the VM, which runs these as well, the
//! name does, and the error says how to make one); an interface that is down only in
//! the VM.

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
    let text = e.to_string();
    assert!(
        text.starts_with("cannot open CAN interface nosuchcan0: "),
        "{e}"
    );
    if let VcanError::Open { error, .. } = &e
        && error.raw_os_error() == Some(19)
    {
        assert!(
            text.ends_with("(no CAN interface of that name: `ip link add dev nosuchcan0 type vcan` and `ip link set nosuchcan0 up` make one)"),
            "{e}"
        );
    }
}

#[test]
#[ignore = "needs Linux CAN: run inside the VM by .ci/vm/vm-test.sh"]
fn an_interface_that_is_down_is_named_with_how_to_bring_it_up() {
    let name = "downcan0";
    if let Ok(stale) = socketcan::CanInterface::open(name) {
        let _ = stale.delete();
    }
    let i = socketcan::CanInterface::create_vcan(name, None).expect("create vcan");
    let layout = focal_plane::grid::moons_like().central(3);
    let mut grid = VcanGrid::new(&layout, GridConfig::default(), &[name.to_string()])
        .expect("a down interface opens; it fails on use");
    let e = grid
        .run_for(std::time::Duration::from_millis(50))
        .expect_err("a down interface");
    let _ = i.delete();
    assert_eq!(
        e.to_string(),
        "CAN interface downcan0: Network is down (os error 100) (bring it up: `ip link set downcan0 up`)"
    );
}
