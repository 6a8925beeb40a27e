//! The flows the `fps` command line, the Python package (`moons_fps`) and the
//! integration tests share: an observation through the FPS controller, scenario runs and
//! their invariants, recording and replay, reports, and controller sessions on external
//! gateways. No command-line parsing, web server or terminal drawing here: a live view
//! and progress bars come in through [`view::View`] and [`progress::Progress`].

pub mod address; // gateway and live-view addresses as users give them
pub mod assign; // target allocation from a catalogue: which object each FPU takes (STARE, XSWITCH)
pub mod bounds; // allowed ranges of numeric options and scenario keys
pub mod night; // a night of observation blocks on one session: tracking, repeats, recovery
pub mod observe; // one observation: start, datum, plan or a path file, verify, move, metrology, corrections, way home
pub mod pace; // holding virtual time to a wall-clock speed for a live view
pub mod progress; // what the flows report progress through (no-op: `Silent`)
pub mod record; // recordings of a run's simulator inputs and CAN frames
pub mod replay; // re-running a recording and comparing every frame
pub mod report; // report folders, SVG pictures, text for people (ids, words, status)
pub mod scenario; // scenario files, their checks, runs, invariants and reports
pub mod session; // connecting to grids: in-process links, TCP taps, controller sessions
pub mod setup; // the instrument model as the command line names it
pub mod sync; // sync-timing campaigns: spread of SYNC-triggered starts
pub mod view; // what the flows show a live view
