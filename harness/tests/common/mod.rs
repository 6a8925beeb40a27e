//! An `fps sim` process for tests that talk to the simulator over TCP in real time.

#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};

/// The `fps` binary.
pub fn fps() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fps"))
}

/// `fps sim --fpus N` on an ephemeral port, killed on drop.
pub struct Sim {
    child: Child,
    /// Gateway 0's address.
    pub address: String,
}

impl Sim {
    /// Starts it and waits for its address.
    pub fn start(fpus: &str) -> Sim {
        let mut child = fps()
            .args(["sim", "--fpus", fpus, "--port", "0", "--log-level", "warn"])
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let out = BufReader::new(child.stdout.take().unwrap());
        let mut address = None;
        for line in out.lines() {
            let line = line.unwrap();
            if let Some(a) = line.strip_prefix("gateway 0 listening on ") {
                address = Some(a.trim().to_string());
                break;
            }
        }
        Sim {
            child,
            address: address.expect("the simulator prints its address"),
        }
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Runs `cmd`, asserts that it succeeded (showing its standard error if not), and returns
/// its standard output.
pub fn succeed(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}
