//! The `fps` command line's library: loading layouts and targets, planning, the
//! observation cycle through the FPS controller (on the in-process simulator in virtual or
//! real time, or on external gateways), soaks of many observations in a row,
//! sync-timing campaigns, and their reports.

pub mod address;
pub mod bounds;
pub mod campaign;
pub mod capture_files;
pub mod conformance;
pub mod fpu;
pub mod ids;
pub mod invariants;
pub mod link;
pub mod observe;
pub mod ops;
pub mod outputs;
pub mod pathclaims;
pub mod place;
pub mod population;
pub mod process;
pub mod progress;
pub mod record;
pub mod replay;
pub mod report;
pub mod scenario;
pub mod scenario_check;
pub mod scenario_report;
pub mod scenario_run;
pub mod setup;
pub mod soak;
pub mod status_text;
pub mod sync;
pub mod sync_svg;
pub mod tap;
pub mod trace;
pub mod way_out;
pub mod web;
pub mod words;
