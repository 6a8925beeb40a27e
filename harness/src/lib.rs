//! The `fps` command line (filled by the harness issue).
