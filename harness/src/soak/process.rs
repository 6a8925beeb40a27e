//! This process's memory and CPU time as the kernel counts them (`/proc/self/status`,
//! `/proc/self/stat`): what a soak watches to tell a leak or a slow-down from a steady
//! state — CPU time because on a shared machine the wall clock counts the neighbours'
//! work too. Only Linux has the files; elsewhere the figures are absent rather than made
//! up.

/// Resident memory now and at its peak (KiB).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Resident {
    /// `VmRSS`: resident set size now.
    pub rss_kb: u64,
    /// `VmHWM`: the resident set's high-water mark.
    pub hwm_kb: u64,
    /// `RssFile`: of the resident set, pages of mapped files (the status database's
    /// LMDB map among them); `RssAnon` is the rest, the heap.
    pub file_kb: Option<u64>,
}

/// The two figures read from a `/proc/PID/status` text; `None` if either is missing.
pub fn parse(status: &str) -> Option<Resident> {
    let field = |name: &str| -> Option<u64> {
        status
            .lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|rest| rest.trim().trim_end_matches("kB").trim().parse().ok())
    };
    Some(Resident {
        rss_kb: field("VmRSS:")?,
        hwm_kb: field("VmHWM:")?,
        file_kb: field("RssFile:"),
    })
}

/// This process's figures, if the system has `/proc/self/status`.
pub fn resident() -> Option<Resident> {
    parse(&std::fs::read_to_string("/proc/self/status").ok()?)
}

/// Clock ticks per second of `/proc/PID/stat`'s times: `USER_HZ`, 100 on every Linux
/// architecture (it is part of the kernel's user-space interface).
const USER_HZ: f64 = 100.0;

/// User plus system CPU time (s) from a `/proc/PID/stat` line.
pub fn parse_cpu_s(stat: &str) -> Option<f64> {
    // The command name (field 2) is in parentheses and may hold spaces: count after it.
    let (_, rest) = stat.rsplit_once(')')?;
    let fields: Vec<&str> = rest.split_whitespace().collect();
    // Fields 14 and 15 (utime, stime) of the line; `rest` starts at field 3.
    let tick = |k: usize| fields.get(k - 3)?.parse::<u64>().ok();
    Some((tick(14)? + tick(15)?) as f64 / USER_HZ)
}

/// This process's CPU time so far (s), all threads.
pub fn cpu_s() -> Option<f64> {
    parse_cpu_s(&std::fs::read_to_string("/proc/self/stat").ok()?)
}

#[cfg(test)]
mod tests {
    #[test]
    fn reads_the_cpu_times_after_the_name() {
        let stat = "4242 (fps soak) R 1 2 3 4 5 6 7 8 9 10 250 50 0 0 20 0 1 0";
        assert_eq!(super::parse_cpu_s(stat), Some(3.0));
        assert_eq!(super::parse_cpu_s("4242 (fps"), None);
    }

    #[test]
    fn reads_the_kernels_lines() {
        let text = "Name:\tfps\nVmHWM:\t  123456 kB\nVmRSS:\t   98765 kB\nRssFile:\t 765 kB\n";
        let r = super::parse(text).unwrap();
        assert_eq!((r.rss_kb, r.hwm_kb, r.file_kb), (98765, 123456, Some(765)));
        assert_eq!(super::parse("Name:\tfps\n"), None);
    }
}
