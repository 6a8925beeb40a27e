//! What a soak records after each observation: the observation's own counts, this
//! process's memory, and the status database's size on disk.

use std::path::Path;

use serde::Serialize;

/// The figures of one observation of a soak.
#[derive(Debug, Clone, Serialize)]
pub struct Figures {
    /// 1, 2, … in the order run.
    pub index: usize,
    /// Seed of its field and its plan.
    pub seed: u64,
    /// Wall time of the observation (s).
    pub wall_s: f64,
    /// CPU time this process spent on it (s; `None` where `/proc/self/stat` is missing).
    pub cpu_s: Option<f64>,
    /// Virtual time of the observation (s): datum, upload, move, reverse.
    pub virtual_s: f64,
    /// Resident memory after it (KiB; `None` where `/proc/self/status` is missing).
    pub rss_kb: Option<u64>,
    /// Peak resident memory so far (KiB).
    pub hwm_kb: Option<u64>,
    /// Of the resident memory, mapped files' pages (KiB): the database's map among them.
    pub rss_file_kb: Option<u64>,
    /// Size of the database's `data.mdb` file (bytes).
    pub db_file_bytes: u64,
    /// Bytes of the LMDB pages in use (last page + 1, times the page size; `None` if
    /// the meta pages could not be read).
    pub db_used_bytes: Option<u64>,
    /// Bytes of the pages the FPU records hold (each with its last waveform).
    pub db_records_bytes: Option<u64>,
    /// Bytes of the pages the health log holds. With the records, the live data; the
    /// rest of the used pages are free ones LMDB keeps for its copy-on-write writes.
    pub db_health_bytes: Option<u64>,
    /// Health-log entries of the first FPU (every FPU gets the same ones here).
    pub health_entries: usize,
    /// Targets in the field.
    pub targets: usize,
    /// FPUs planned for.
    pub planned: usize,
    /// FPUs the plan puts on target.
    pub reached: usize,
    /// Of those, the ones the camera saw within the on-target tolerance.
    pub on_target: usize,
    /// Contacts the simulated world saw during this observation.
    pub contacts: usize,
    /// FPUs back at step counts 0 / 0 after the way home.
    pub back_at_datum: usize,
}

/// The database's size on disk: the file, and the pages its newest meta page says are
/// in use (the file can be longer than what is used; it never shrinks).
pub fn database_size(dir: &Path) -> (u64, Option<u64>) {
    let file = dir.join("data.mdb");
    let len = std::fs::metadata(&file).map_or(0, |m| m.len());
    let used = controller::dbfile::check(&file)
        .ok()
        .flatten()
        .map(|m| (m.last_page + 1) * m.page_size);
    (len, used)
}

fn mib(kb: Option<u64>) -> String {
    kb.map_or("?".into(), |k| format!("{:.1}", k as f64 / 1024.0))
}

impl Figures {
    /// Bytes of the live data: the records' and the health log's pages.
    pub fn tables(&self) -> Option<u64> {
        Some(self.db_records_bytes? + self.db_health_bytes?)
    }

    /// The line printed for it.
    pub fn line(&self, health_keep: usize) -> String {
        let mb = |b: u64| b as f64 / (1024.0 * 1024.0);
        format!(
            "observation {:>4} (seed {}): wall {:.2} s (CPU {} s), RSS {} MiB (peak {}, files {}), data.mdb {:.2} MiB ({} MiB of pages used, {} MiB in the tables, health log {}/{health_keep} per FPU), on target {} of {} reached ({} planned, {} targets), contacts {}",
            self.index,
            self.seed,
            self.wall_s,
            self.cpu_s.map_or("?".into(), |s| format!("{s:.2}")),
            mib(self.rss_kb),
            mib(self.hwm_kb),
            mib(self.rss_file_kb),
            mb(self.db_file_bytes),
            self.db_used_bytes
                .map_or("?".into(), |b| format!("{:.2}", mb(b))),
            self.tables()
                .map_or("?".into(), |b| format!("{:.2}", mb(b))),
            self.health_entries,
            self.on_target,
            self.reached,
            self.planned,
            self.targets,
            self.contacts
        )
    }
}
