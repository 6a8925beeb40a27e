//! The vcan interfaces a test runs on: made fresh (a stale one of an earlier run is
//! deleted first), brought up, and deleted again when the test is done.

use socketcan::CanInterface;

/// Interfaces `PREFIX0` … `PREFIX{n-1}`, up, deleted on drop.
pub struct Vcans {
    /// Their names, bus order.
    pub names: Vec<String>,
    made: Vec<CanInterface>,
}

impl Vcans {
    /// Makes `n` interfaces; panics with why (the VM runs as root with the CAN modules
    /// loaded; elsewhere this is what fails).
    pub fn make(prefix: &str, n: usize) -> Vcans {
        let names: Vec<String> = (0..n).map(|i| format!("{prefix}{i}")).collect();
        let made = names
            .iter()
            .map(|name| {
                if let Ok(stale) = CanInterface::open(name) {
                    let _ = stale.delete();
                }
                let i = CanInterface::create_vcan(name, None).unwrap_or_else(|e| {
                    panic!("create vcan {name} (needs root and the vcan module): {e}")
                });
                i.bring_up()
                    .unwrap_or_else(|e| panic!("bring up {name}: {e}"));
                i
            })
            .collect();
        Vcans { names, made }
    }

    /// The bus of an interface name (its place in the list).
    pub fn bus_of(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }
}

impl Drop for Vcans {
    fn drop(&mut self) {
        for i in self.made.drain(..) {
            let _ = i.delete();
        }
    }
}
