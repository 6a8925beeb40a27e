//! The `fps` command line: one module per command (`cmd`), and what only the command line
//! needs — the live view in the browser, progress bars, fault campaigns, soaks, the
//! firmware developers' single commands and conformance suite, CAN trace decoding. The
//! flows it runs (observations, scenarios, replay, reports, controller sessions) are the
//! `fps_app` crate's, shared with the Python package and the integration tests.

pub mod campaign; // randomised fault campaigns: generated runs, invariants, shrinking
pub mod capture_files; // capture file names when one command writes several
pub mod cmd; // one module per command: its options and what it runs
pub mod conformance; // the command × state table of spec §5.2 through the gateways
pub mod fpu; // one command to one FPU (or a bus), every reply decoded
pub mod progress; // progress bars on a terminal (indicatif), for `fps_app::progress`
pub mod soak; // many observations in a row on one grid, controller and database
pub mod sync_svg; // the sync-timing histogram as SVG
pub mod trace; // CAN traces (driver logs, captures) as one decoded timeline, to pcapng
pub mod web; // the live view in the browser (axum), for `fps_app::view`
