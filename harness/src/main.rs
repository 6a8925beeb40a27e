//! `fps`: the MOONS-like fibre positioner system from the command line. The commands are
//! in `harness::cmd`, one module each; this is the top-level parser and dispatch.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use harness::cmd;

#[derive(Parser)]
#[command(
    name = "fps",
    version,
    about = "Fibre positioner system: simulated observations, planning, verification"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// A full observation through the FPS controller: start (status database recall),
    /// initialise, datum, conflict check, plan, verify, upload, SYNC execute, metrology,
    /// reverse. By default on the in-process simulator in virtual time.
    Observe(cmd::observe::Args),
    /// A night of observation blocks on one controller session and one status database:
    /// paths planned ahead or live, measurement and correction before every exposure as
    /// the plate drifts, repeated targets kept without reversing, failed blocks
    /// recovered, every FPU home at the end; a table per block and for the night.
    Night(cmd::night::Args),
    /// A soak: many observations in a row (each a different generated field, each
    /// followed by the way home) on one simulated grid, one controller and one status
    /// database, in virtual time; a line of figures per observation (wall time, RSS,
    /// database size, on-target counts, contacts), then whether they stayed flat.
    Soak(harness::soak::Args),
    /// Plan a target file (or a generated field) into a verified path file.
    Plan(cmd::plan::Args),
    /// Choose from a catalogue which object each FPU takes (STARE, or XSWITCH pairs for
    /// one nod of the field), conflict-checked and planned, re-offering what the planner
    /// could not bring; writes the target file `fps plan` and `fps observe` read, and a
    /// report by priority.
    Assign(cmd::assign::Args),
    /// Randomised fault campaign: generated runs (grid, operations, faults at random
    /// times) judged by the invariants; failures shrunk to scenario files.
    Campaign(harness::campaign::cli::CampaignArgs),
    /// Sync-timing campaign: SYNC-triggered starts of every FPU, the spread of their
    /// first step pulses per run, a histogram, runs over a threshold flagged.
    SyncTest(cmd::sync_test::Args),
    /// Serve the simulated grid to external clients in real time (the real MOONS grid
    /// driver, or any EtherCAN client): 3 gateways of 5 CAN buses each (15 buses) on TCP
    /// ports PORT..PORT+2, and its metrology camera on PORT+3 (`--metrology-port`).
    Sim(cmd::sim::Args),
    /// The controller's view of a grid: what start finds in the status database and the
    /// firmware (interrupted moves and uploads, mismatches), the FPS flags, positions.
    Status(cmd::status::Args),
    /// Initialise, then move every FPU by the same angles (a calibration move).
    Calibrate(cmd::calibrate::Args),
    /// Recover from any state: measure UNKNOWN FPUs with the metrology camera (restored
    /// in the database), free collisions and limit breaches, enable aborted FPUs, move to
    /// SAFE and near the datum with verified moves, find the datum.
    Recover(cmd::recover::Args),
    /// Run a scenario (TOML: grid, move, fault timeline, expectations) through the FPS
    /// controller on the simulator in virtual time; exit status 1 if an expectation fails.
    /// The library is in harness/scenarios.
    Scenario(cmd::scenario::Args),
    /// Re-run a recorded scenario on a fresh simulator and compare every frame: reports the
    /// first divergence (exit status 1), or that the run was reproduced exactly.
    Replay(cmd::replay::Args),
    /// Send one command to one FPU (or a CAN broadcast to one bus) through the gateways
    /// and print every decoded reply and message, with no driver-side checks. Commands:
    /// ping, reset, version, serial, write-serial SN, lock, unlock, enable-move,
    /// datum [cw|acw|auto] [both|alpha|beta] [no-timeout], segment A B [first] [last]
    /// [confirm], execute, abort, reverse, repeat, free-beta cw|acw, free-alpha cw|acw,
    /// protect-beta, protect-alpha, reset-steps A B, ustep L, ticks N, steps MIN MAX,
    /// register ADDR, integrity.
    Fpu(cmd::fpu::Args),
    /// The command × state conformance suite of spec §5.2 through the gateways: every
    /// command in every state an operator can set up, a pass/fail table; exit status 1 on
    /// any failure. Uses up to 24 FPUs at once (the same small moves from the datum).
    Conformance(cmd::conformance::Args),
    /// Decode CAN traces as one timeline: the real grid driver's TX/RX trace logs
    /// (LOG_TRACE_CAN_MESSAGES) and our own captures (pcapng, candump -l); optionally
    /// convert them to pcapng for Wireshark (tools/wireshark/moons_fpu.lua).
    Trace(cmd::trace::Args),
    /// Verify a path file independently (exact contact test, limits, motor rules).
    Verify(cmd::verify::Args),
}

fn run(cli: Cli) -> Result<(), String> {
    match cli.command {
        Command::Observe(args) => cmd::observe::run(args),
        Command::Night(args) => cmd::night::run(args),
        Command::Soak(args) => harness::soak::main(args),
        Command::Plan(args) => cmd::plan::run(args),
        Command::Assign(args) => cmd::assign::run(args),
        Command::Campaign(args) => harness::campaign::cli::run(args),
        Command::SyncTest(args) => cmd::sync_test::run(args),
        Command::Sim(args) => cmd::sim::run(args),
        Command::Status(args) => cmd::status::run(args),
        Command::Calibrate(args) => cmd::calibrate::run(args),
        Command::Recover(args) => cmd::recover::run(args),
        Command::Scenario(args) => cmd::scenario::run(args),
        Command::Replay(args) => cmd::replay::run(args),
        Command::Fpu(args) => cmd::fpu::run(args),
        Command::Conformance(args) => cmd::conformance::run(args),
        Command::Trace(args) => cmd::trace::run(args),
        Command::Verify(args) => cmd::verify::run(args),
    }
}

/// A closed pipe on stdout (`fps … | head`) ends the process quietly, as it does any Unix
/// tool; Rust's runtime ignores SIGPIPE, and every print would panic instead.
fn quiet_on_closed_pipe() {
    #[cfg(unix)]
    // SAFETY: restoring a signal's default disposition before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Standard output that cannot be written for another reason (`fps … > /dev/full`, a
/// disk full, a closed pipe where SIGPIPE is ignored) ends the command with one line
/// naming it and exit status 1, not a panic and its backtrace: `println!` panics on a
/// failed write, and this hook turns that panic (only that one) into the message.
fn quiet_on_failed_output() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let text = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if let Some(why) = text.strip_prefix("failed printing to stdout: ") {
            if why.contains("Broken pipe") {
                std::process::exit(0);
            }
            eprintln!("fps: standard output: {why}");
            std::process::exit(1);
        }
        default(info);
    }));
}

fn main() -> ExitCode {
    quiet_on_closed_pipe();
    quiet_on_failed_output();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("fps: {e}");
            ExitCode::FAILURE
        }
    }
}
