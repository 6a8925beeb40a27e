//! Which entries of a timeline to print (`--fpu`, `--command`, `--from`, `--to`), and the
//! timeline itself.

use focal_plane::canmap::CanAddress;

use super::describe;
use super::entry::Entry;

/// Which entries to print.
#[derive(Debug, Clone, Default)]
pub struct Filter {
    /// Only frames to or from this driver FPU id (broadcasts on its bus included).
    pub fpu: Option<usize>,
    /// Only this command or message (`CONFIG_MOTION`, `config-motion`, `ping_fpu` …).
    pub command: Option<u8>,
    /// From this time (seconds: Unix time if ≥ 10⁹, else since the first entry).
    pub from: Option<f64>,
    /// Up to this time (same).
    pub to: Option<f64>,
}

/// Seconds as given to `--from`/`--to`, as nanoseconds since the Unix epoch.
fn at_ns(s: f64, first_ns: u64) -> u64 {
    let ns = (s.max(0.0) * 1e9) as u64;
    if s >= 1e9 { ns } else { first_ns + ns }
}

impl Filter {
    /// Whether `e` passes.
    pub fn keeps(&self, e: &Entry, first_ns: u64) -> bool {
        if let Some(f) = self.fpu {
            let addr = CanAddress::of(f);
            let on_its_bus = addr.is_some_and(|a| {
                e.node() == Some(0)
                    && e.interface.is_none()
                    && e.bus == a.bus
                    && e.gateway.gateway().is_none_or(|g| g == a.gateway as usize)
            });
            if e.fpu() != Some(f) && !on_its_bus {
                return false;
            }
        }
        if let Some(c) = self.command
            && e.code() != Some(c)
        {
            return false;
        }
        if let Some(s) = self.from
            && e.ns < at_ns(s, first_ns)
        {
            return false;
        }
        if let Some(s) = self.to
            && e.ns > at_ns(s, first_ns)
        {
            return false;
        }
        true
    }
}

/// The code of a command or message name, however it is spelt (`CONFIG_MOTION`,
/// `config-motion`, `ConfigMotion`); the error lists the names.
pub fn parse_command(s: &str) -> Result<u8, String> {
    let key = |n: &str| n.replace(['_', '-'], "").to_ascii_lowercase();
    (1..=30u8)
        .find(|&c| key(describe::code_name(c)) == key(s))
        .ok_or_else(|| {
            let all: Vec<&str> = (1..=30).map(describe::code_name).collect();
            format!(
                "`{s}` is not a command or message; one of {}",
                all.join(", ")
            )
        })
}

/// The timeline, one line per entry that passes `filter`.
pub fn timeline(entries: &[Entry], filter: &Filter) -> Vec<String> {
    let first = entries.iter().map(|e| e.ns).min().unwrap_or(0);
    entries
        .iter()
        .filter(|e| filter.keeps(e, first))
        .map(|e| describe::line(e, first))
        .collect()
}
