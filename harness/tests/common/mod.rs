//! An `fps sim` process for tests that talk to the simulator over TCP in real time.

#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};

/// The `fps` binary.
pub fn fps() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fps"))
}

/// Whether a process whose reader went away ended as a Unix tool does: by SIGPIPE (the
/// default disposition `fps` restores), or successfully.
pub fn ended_quietly_on_a_closed_pipe(status: std::process::ExitStatus) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        if status.signal() == Some(libc::SIGPIPE) {
            return true;
        }
    }
    status.success()
}

/// `fps sim --fpus N` on an ephemeral port, killed on drop.
pub struct Sim {
    child: Child,
    /// Gateway 0's address.
    pub address: String,
    /// Every gateway's address, in order.
    pub gateways: Vec<String>,
    /// The metrology camera's address.
    pub camera: String,
}

impl Sim {
    /// Starts it and waits for its addresses (the camera's is printed last).
    pub fn start(fpus: &str) -> Sim {
        Sim::start_with(fpus, &[])
    }

    /// The same with more arguments of `fps sim` (`--faults FILE`, …).
    pub fn start_with(fpus: &str, more: &[&std::ffi::OsStr]) -> Sim {
        let child = fps()
            .args(["sim", "--fpus", fpus, "--port", "0", "--log-level", "warn"])
            .args(more)
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        // Killed on drop from here on, also if it never prints what is awaited below.
        let mut sim = Sim {
            child,
            address: String::new(),
            gateways: Vec::new(),
            camera: String::new(),
        };
        // Read in a thread so that a simulator that never prints its camera fails the
        // test instead of hanging it; keep reading after, so that it never writes into
        // a closed pipe.
        let out = BufReader::new(sim.child.stdout.take().unwrap());
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in out.lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        let mut gateways = Vec::new();
        let mut camera = None;
        while camera.is_none() {
            let line = rx
                .recv_timeout(std::time::Duration::from_secs(30))
                .expect("the simulator prints its gateways' and camera's addresses within 30 s");
            if let Some((_, a)) = line.split_once(" listening on ") {
                if line.starts_with("gateway ") {
                    gateways.push(a.trim().to_string());
                } else if line.starts_with("metrology camera") {
                    camera = Some(a.trim().to_string());
                }
            }
        }
        std::thread::spawn(move || rx.into_iter().for_each(drop));
        sim.address = gateways
            .first()
            .cloned()
            .expect("the simulator prints its address");
        sim.gateways = gateways;
        sim.camera = camera.expect("the loop ends with the camera's address");
        sim
    }

    /// All gateways, comma-separated, for `--gateways`.
    pub fn all(&self) -> String {
        self.gateways.join(",")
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

/// Runs `cmd` with its output captured, killing it (and failing the test) if it has not
/// finished within `secs` seconds: a hang is a failure, not a slow pass.
pub fn within(cmd: &mut Command, secs: u64) -> std::process::Output {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(secs);
    while child.try_wait().unwrap().is_none() {
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!(
                "still running after {secs} s: {cmd:?}\n{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// Runs `cmd` (bounded as in [`within`]), asserts that it failed and that its standard
/// error names every one of `words`, and returns the standard error.
pub fn refused(cmd: &mut Command, secs: u64, words: &[&str]) -> String {
    let out = within(cmd, secs);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        !out.status.success(),
        "{cmd:?} succeeded:\n{}\n{err}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert!(
        !err.contains("panicked"),
        "{cmd:?} panicked instead of refusing:\n{err}"
    );
    for w in words {
        assert!(err.contains(w), "{cmd:?}: `{w}` not named in:\n{err}");
    }
    err
}

/// Spawns `cmd` and returns once a line of its log contains `pattern`.
pub fn spawn_until(mut cmd: Command, pattern: &'static str) -> Child {
    let mut child = cmd
        .args(["--log-level", "debug"])
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let err = BufReader::new(child.stderr.take().unwrap());
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut seen = Vec::new();
        for line in err.lines().map_while(Result::ok) {
            if line.contains(pattern) {
                let _ = tx.send(Ok(()));
            }
            seen.push(line);
        }
        let _ = tx.send(Err(seen.join("\n")));
    });
    match rx.recv_timeout(std::time::Duration::from_secs(60)) {
        Ok(Ok(())) => child,
        Ok(Err(log)) => panic!("no log line with {pattern:?}:\n{log}"),
        Err(_) => panic!("no log line with {pattern:?} within a minute"),
    }
}
