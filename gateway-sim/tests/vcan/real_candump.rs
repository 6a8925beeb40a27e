//! The real `candump` of can-utils, run beside a test as the reference for our
//! `--candump` writer: `candump -l any` in a directory of its own, stopped with SIGINT
//! (so it flushes its log), its log read back.
//!
//! The VM puts candump on PATH and sets `VMTEST_CANDUMP=required`; elsewhere a missing
//! candump skips the comparison with a message.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A running candump.
pub struct RealCandump {
    child: Child,
    dir: PathBuf,
}

/// Whether `/proc/PID/fd` shows an open socket (candump has made its CAN socket).
fn has_socket(pid: u32) -> bool {
    std::fs::read_dir(format!("/proc/{pid}/fd")).is_ok_and(|fds| {
        fds.flatten().any(|fd| {
            std::fs::read_link(fd.path()).is_ok_and(|l| l.to_string_lossy().starts_with("socket:"))
        })
    })
}

impl RealCandump {
    /// Starts candump on every CAN interface, logging into `dir`; `None` if there is
    /// no candump and none is required (the caller says it skips).
    pub fn start(dir: &Path) -> Option<RealCandump> {
        std::fs::create_dir_all(dir).expect("candump's directory");
        let required = std::env::var("VMTEST_CANDUMP").is_ok_and(|v| v == "required");
        let out = std::fs::File::create(dir.join("stdout")).expect("candump's stdout");
        // -l: log file in the working directory; -d: report frames the kernel dropped
        // for it; -r: a receive buffer for a whole upload round of 15 buses.
        let child = match Command::new("candump")
            .args(["-l", "-d", "-r", "16777216", "any"])
            .current_dir(dir)
            .stdout(out)
            .stderr(Stdio::inherit())
            .spawn()
        {
            Ok(c) => c,
            Err(e) if !required && e.kind() == std::io::ErrorKind::NotFound => return None,
            Err(e) => panic!("cannot run candump (can-utils, required in the VM): {e}"),
        };
        let ready = Instant::now() + Duration::from_secs(30);
        while !has_socket(child.id()) {
            assert!(Instant::now() < ready, "candump made no socket in 30 s");
            std::thread::sleep(Duration::from_millis(20));
        }
        // Between its socket and its bind: a moment more.
        std::thread::sleep(Duration::from_millis(300));
        Some(RealCandump {
            child,
            dir: dir.to_path_buf(),
        })
    }

    /// Lets candump read what is still queued for it, stops it and returns its log and
    /// what it printed (its drop reports).
    pub fn stop(mut self) -> (String, String) {
        std::thread::sleep(Duration::from_millis(500));
        let status = Command::new("kill")
            .args(["-INT", &self.child.id().to_string()])
            .status()
            .expect("kill");
        assert!(status.success(), "kill -INT candump: {status}");
        let exit = self.child.wait().expect("candump exits");
        let logs: Vec<PathBuf> = std::fs::read_dir(&self.dir)
            .expect("candump's directory")
            .flatten()
            .map(|e| e.path())
            .filter(|p| {
                p.file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with("candump-"))
            })
            .collect();
        assert_eq!(
            logs.len(),
            1,
            "candump ({exit}) should leave one candump-*.log in {}: {logs:?}",
            self.dir.display()
        );
        let log = std::fs::read_to_string(&logs[0]).expect("candump's log");
        let printed = std::fs::read_to_string(self.dir.join("stdout")).unwrap_or_default();
        (log, printed)
    }
}
