//! This process's memory as the kernel counts it (`/proc/self/status`): what a soak
//! watches to tell a leak from a steady state. Only Linux has the file; elsewhere the
//! figures are absent rather than made up.

/// Resident memory now and at its peak (KiB).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Resident {
    /// `VmRSS`: resident set size now.
    pub rss_kb: u64,
    /// `VmHWM`: the resident set's high-water mark.
    pub hwm_kb: u64,
}

/// The two figures read from a `/proc/PID/status` text; `None` if either is missing.
pub fn parse(status: &str) -> Option<Resident> {
    let field = |name: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|rest| rest.trim().trim_end_matches("kB").trim().parse().ok())
    };
    Some(Resident {
        rss_kb: field("VmRSS:")?,
        hwm_kb: field("VmHWM:")?,
    })
}

/// This process's figures, if the system has `/proc/self/status`.
pub fn now() -> Option<Resident> {
    parse(&std::fs::read_to_string("/proc/self/status").ok()?)
}

#[cfg(test)]
mod tests {
    #[test]
    fn reads_the_kernels_lines() {
        let text = "Name:\tfps\nVmHWM:\t  123456 kB\nVmRSS:\t   98765 kB\nThreads:\t1\n";
        let r = super::parse(text).unwrap();
        assert_eq!((r.rss_kb, r.hwm_kb), (98765, 123456));
        assert_eq!(super::parse("Name:\tfps\n"), None);
    }
}
