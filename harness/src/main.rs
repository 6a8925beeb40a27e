//! `fps`: the MOONS-like fibre positioner system from the command line.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use fps_app::observe::{self, Gateways, ObserveOptions};
use fps_app::session::ops;
use fps_app::setup::{Instrument, Planner};
use fps_app::sync;
use fps_app::{report, scenario};
use gateway_sim::capture::CaptureArgs;
use planner::check::pathfile::{Outcome, PathFile};
use planner::model::ranges::Ranges;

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

/// Where the layout and the targets come from, and how to plan.
#[derive(clap::Args)]
struct Field {
    /// PAF layout (default: the generated MOONS-like grid).
    #[arg(long)]
    layout: Option<PathBuf>,
    /// Target file (default: a generated STARE field).
    #[arg(long)]
    targets: Option<PathBuf>,
    /// Density of the generated field (targets per arcmin², 0 < D ≤ 100).
    #[arg(long, default_value_t = 5.0, allow_negative_numbers = true, value_parser = fps_app::bounds::parse_density)]
    density: f64,
    /// Planner: scrooge or dnf.
    #[arg(long, default_value_t = Planner::Scrooge)]
    planner: Planner,
    /// Seed of the field, the simulator and the planner.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Travel ranges plans keep to: `driver` (the MOONS grid driver's default safe
    /// ranges, spec §6.1: alpha −180.2..159°, beta −179.3..141°, within the layout's
    /// limits) or `mechanical` (the layout's limits; the real driver refuses such paths).
    /// With a status database, its per-FPU limits replace the driver's defaults.
    #[arg(long, default_value = "driver")]
    ranges: Ranges,
}

#[derive(Subcommand)]
enum Command {
    /// A full observation through the FPS controller: start (status database recall),
    /// initialise, datum, conflict check, plan, verify, upload, SYNC execute, metrology,
    /// reverse. By default on the in-process simulator in virtual time.
    Observe {
        #[command(flatten)]
        field: Field,
        /// Report folder, checked before the observation starts. It receives four files:
        /// summary.json (the numbers printed, what start found, the controller's journal),
        /// paths.json (the verified path file, `fps verify` reads it), focal-plane.svg
        /// (every FPU at its end position, coloured by outcome) and paths.svg (the
        /// planned fibre tracks).
        #[arg(long, default_value = "fps-report")]
        report: PathBuf,
        /// Status database directory (default: a fresh temporary one). A second
        /// controller on the same directory is refused.
        #[arg(long)]
        db: Option<PathBuf>,
        /// External gateways, comma-separated host:port in gateway order (real hardware
        /// or `fps sim`), in real time; no metrology camera unless `--metrology` is given.
        #[arg(long, value_delimiter = ',', value_parser = fps_app::address::parse_gateway)]
        gateways: Vec<std::net::SocketAddr>,
        /// Metrology camera on external gateways, HOST:PORT (`fps sim` serves one on the
        /// port after its gateways'): every FPU is measured before planning (UNKNOWN ones
        /// restored, as `fps recover --metrology` does) and again after the move.
        #[arg(long, requires = "gateways", value_parser = fps_app::address::parse_gateway)]
        metrology: Option<std::net::SocketAddr>,
        /// Run the in-process simulator in real time instead of virtual time.
        #[arg(long)]
        real_time: bool,
        /// Take the counts of FPUs the database does not know as true (needed on
        /// external gateways without metrology; never used for FPUs that contradict it).
        #[arg(long)]
        adopt_counts: bool,
        /// Log level of the controller's journal (error, warn, info, debug, trace).
        #[arg(long, default_value = "warn")]
        log_level: tracing::Level,
        /// Record the run (the simulator's inputs and every CAN frame) for `fps replay`.
        #[arg(long)]
        record: Option<PathBuf>,
        /// Health-log entries kept per FPU in the status database (the oldest go first).
        #[arg(long, default_value_t = controller::db::HEALTH_KEEP, value_parser = fps_app::bounds::parse_keep)]
        health_keep: usize,
        /// Captures of every CAN frame (on external gateways: of the TCP streams).
        #[command(flatten)]
        capture: CaptureArgs,
        /// Serve a live view of the run in the browser at ADDR (HOST:PORT, or a bare PORT
        /// on 127.0.0.1): the focal plane, FPU states, FPS states, bus load, events. The run
        /// waits for the first browser; in virtual time the page sets its speed (real time
        /// by default, `?speed=0` in the address for as fast as possible).
        #[arg(long, value_name = "ADDR", value_parser = fps_app::address::parse_web)]
        web: Option<std::net::SocketAddr>,
    },
    /// A soak: many observations in a row (each a different generated field, each
    /// followed by the way home) on one simulated grid, one controller and one status
    /// database, in virtual time; a line of figures per observation (wall time, RSS,
    /// database size, on-target counts, contacts), then whether they stayed flat.
    Soak(harness::soak::Args),
    /// Plan a target file (or a generated field) into a verified path file.
    Plan {
        #[command(flatten)]
        field: Field,
        /// Path file to write (checked before planning).
        #[arg(long, default_value = "paths.json")]
        out: PathBuf,
        /// Also write an SVG of the end configuration here.
        #[arg(long)]
        svg: Option<PathBuf>,
    },
    /// Randomised fault campaign: generated runs (grid, operations, faults at random
    /// times) judged by the invariants; failures shrunk to scenario files.
    Campaign(harness::campaign::cli::CampaignArgs),
    /// Sync-timing campaign: SYNC-triggered starts of every FPU, the spread of their
    /// first step pulses per run, a histogram, runs over a threshold flagged.
    SyncTest {
        /// SYNC-triggered starts (1..=100000).
        #[arg(long, default_value_t = 300, value_parser = fps_app::bounds::parse_runs)]
        runs: usize,
        /// Flag runs whose spread exceeds this (ms, 0 < T ≤ 1000).
        #[arg(long, default_value_t = 1.0, value_parser = fps_app::bounds::parse_threshold_ms)]
        threshold_ms: f64,
        /// Break the trigger line to gateway 1 or 2.
        #[arg(long, value_parser = fps_app::bounds::parse_broken_line)]
        broken_line: Option<usize>,
        /// PAF layout (default: the generated MOONS-like grid).
        #[arg(long)]
        layout: Option<PathBuf>,
        /// Seed of the simulator.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Report folder (sync.json, sync-histogram.svg).
        #[arg(long, default_value = "fps-report")]
        report: PathBuf,
        /// Run the simulator in real time and time each start by the wall clock when the
        /// process handled it: the spread of this process itself, scheduling included.
        #[arg(long)]
        real_time: bool,
        /// Captures of every CAN frame of the campaign.
        #[command(flatten)]
        capture: CaptureArgs,
    },
    /// Serve the simulated grid to external clients in real time (the real MOONS grid
    /// driver, or any EtherCAN client): 3 gateways of 5 CAN buses each (15 buses) on TCP
    /// ports PORT..PORT+2, and its metrology camera on PORT+3 (`--metrology-port`).
    Sim {
        #[command(flatten)]
        args: gateway_sim::cli::Args,
        /// Serve a live view of the simulated grid in the browser at ADDR (HOST:PORT, or a
        /// bare PORT on 127.0.0.1): every FPU's true arm positions and state, bus load,
        /// commands, error replies and faults as clients drive it.
        #[arg(long, value_name = "ADDR", value_parser = fps_app::address::parse_web)]
        web: Option<std::net::SocketAddr>,
    },
    /// The controller's view of a grid: what start finds in the status database and the
    /// firmware (interrupted moves and uploads, mismatches), the FPS flags, positions.
    Status {
        #[command(flatten)]
        grid: External,
        /// Print JSON (everything, by driver id, as the controller holds it).
        #[arg(long)]
        json: bool,
        /// Also print every FPU's position (steps and degrees) and state.
        #[arg(long)]
        positions: bool,
    },
    /// Initialise, then move every FPU by the same angles (a calibration move).
    Calibrate {
        #[command(flatten)]
        grid: External,
        /// Alpha turn (degrees, −360..=360).
        #[arg(long, allow_negative_numbers = true, value_parser = fps_app::bounds::parse_turn_deg)]
        alpha_deg: f64,
        /// Beta turn (degrees, −360..=360).
        #[arg(long, allow_negative_numbers = true, value_parser = fps_app::bounds::parse_turn_deg)]
        beta_deg: f64,
        /// Take the counts of FPUs the database does not know as true.
        #[arg(long)]
        adopt_counts: bool,
        /// Metrology camera (HOST:PORT): measure every FPU first (UNKNOWN ones restored).
        #[arg(long, value_parser = fps_app::address::parse_gateway)]
        metrology: Option<std::net::SocketAddr>,
    },
    /// Recover from any state: measure UNKNOWN FPUs with the metrology camera (restored
    /// in the database), free collisions and limit breaches, enable aborted FPUs, move to
    /// SAFE and near the datum with verified moves, find the datum.
    Recover {
        #[command(flatten)]
        grid: External,
        /// Metrology camera, HOST:PORT (`fps sim` serves one on the port after its
        /// gateways'): every FPU is measured first. Needed when FPUs are UNKNOWN.
        #[arg(long, value_parser = fps_app::address::parse_gateway)]
        metrology: Option<std::net::SocketAddr>,
        /// Print what was done as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Run a scenario (TOML: grid, move, fault timeline, expectations) through the FPS
    /// controller on the simulator in virtual time; exit status 1 if an expectation fails.
    /// The library is in harness/scenarios.
    Scenario {
        /// Scenario files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Record the run (the simulator's inputs and every frame) for `fps replay`; with
        /// several files, one recording per file named after it in this folder.
        #[arg(long)]
        record: Option<PathBuf>,
        /// Write each outcome (NAME.json, FPUs by layout and driver id) into this folder,
        /// and a collision snapshot (NAME-snapshot.svg) where the error named FPUs.
        #[arg(long)]
        report: Option<PathBuf>,
        /// Captures of every CAN frame; with several files, one per file (the file's
        /// name gets the scenario's name: cap.pcapng → cap-pincer.pcapng).
        #[command(flatten)]
        capture: CaptureArgs,
        /// Serve a live view of the run in the browser at ADDR (HOST:PORT, or a bare PORT
        /// on 127.0.0.1): the focal plane, FPU states, FPS states, bus load, events. The run
        /// waits for the first browser; in virtual time the page sets its speed (real time
        /// by default, `?speed=0` in the address for as fast as possible).
        #[arg(long, value_name = "ADDR", value_parser = fps_app::address::parse_web)]
        web: Option<std::net::SocketAddr>,
    },
    /// Re-run a recorded scenario on a fresh simulator and compare every frame: reports the
    /// first divergence (exit status 1), or that the run was reproduced exactly.
    Replay {
        /// A recording written by `fps scenario --record`.
        recording: PathBuf,
    },
    /// Send one command to one FPU (or a CAN broadcast to one bus) through the gateways
    /// and print every decoded reply and message, with no driver-side checks. Commands:
    /// ping, reset, version, serial, write-serial SN, lock, unlock, enable-move,
    /// datum [cw|acw|auto] [both|alpha|beta] [no-timeout], segment A B [first] [last]
    /// [confirm], execute, abort, reverse, repeat, free-beta cw|acw, free-alpha cw|acw,
    /// protect-beta, protect-alpha, reset-steps A B, ustep L, ticks N, steps MIN MAX,
    /// register ADDR, integrity.
    Fpu {
        #[command(flatten)]
        grid: Gateway,
        /// Driver id of the FPU.
        #[arg(long, conflicts_with = "broadcast")]
        fpu: Option<usize>,
        /// Broadcast to GATEWAY:BUS instead (buses 0..4 of each gateway: 15 buses behind
        /// the 3 gateways of the default grid).
        #[arg(long, value_parser = parse_bus)]
        broadcast: Option<(usize, u8)>,
        /// Status database: before the command is sent, the FPU's serial number is
        /// checked against where the database last saw it (gateways given in another
        /// order answer as "FPU N" from another FPU). Without it only a cheap check runs:
        /// each gateway must answer with the number of FPUs the layout puts there (the
        /// MOONS grid: 380, 380, 302), which cannot tell gateways of the same population
        /// apart (0 and 1 swapped).
        #[arg(long, conflicts_with = "broadcast")]
        db: Option<PathBuf>,
        /// The command and its arguments.
        #[arg(required = true, num_args = 1.., allow_hyphen_values = true)]
        command: Vec<String>,
    },
    /// The command × state conformance suite of spec §5.2 through the gateways: every
    /// command in every state an operator can set up, a pass/fail table; exit status 1 on
    /// any failure. Uses up to 24 FPUs at once (the same small moves from the datum).
    Conformance {
        #[command(flatten)]
        grid: Gateway,
        /// FPUs to use (driver ids; default: the first 24).
        #[arg(long, value_delimiter = ',')]
        under: Vec<usize>,
        /// Write every cell as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Decode CAN traces as one timeline: the real grid driver's TX/RX trace logs
    /// (LOG_TRACE_CAN_MESSAGES) and our own captures (pcapng, candump -l); optionally
    /// convert them to pcapng for Wireshark (tools/wireshark/moons_fpu.lua).
    Trace {
        /// Trace files (several are merged by time: e.g. a driver's TX and RX logs).
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Only frames to or from this driver FPU id (and broadcasts on its bus).
        #[arg(long)]
        fpu: Option<usize>,
        /// Only this command or message (CONFIG_MOTION, ping_fpu, finished-motion, …).
        #[arg(long, value_parser = harness::trace::parse_command)]
        command: Option<u8>,
        /// From this time: seconds since the first frame, or a Unix time (≥ 10⁹ s).
        #[arg(long, value_parser = fps_app::bounds::parse_seconds)]
        from: Option<f64>,
        /// Up to this time (same).
        #[arg(long, value_parser = fps_app::bounds::parse_seconds)]
        to: Option<f64>,
        /// FPUs of the grid, for the gateway of TX lines (default: what the driver's
        /// control log states, else the generated MOONS-like grid's).
        #[arg(long, value_parser = fps_app::bounds::parse_fpus)]
        fpus: Option<usize>,
        /// Write the CAN frames (all of them, unfiltered) to this pcapng file.
        #[arg(long, value_name = "OUT.pcapng")]
        to_pcapng: Option<PathBuf>,
    },
    /// Verify a path file independently (exact contact test, limits, motor rules).
    Verify {
        /// The path file.
        paths: PathBuf,
        /// PAF layout it was planned for (default: the layout the path file names, the
        /// generated grid or a layout file found at that path).
        #[arg(long)]
        layout: Option<PathBuf>,
        /// Travel ranges the paths must keep to: `driver` (default) or `mechanical`.
        #[arg(long, default_value = "driver")]
        ranges: Ranges,
    },
}

/// Gateways to talk to directly (no status database).
#[derive(clap::Args)]
struct Gateway {
    /// Gateways, comma-separated HOST:PORT in gateway order (HOST an address or a name).
    #[arg(long, value_delimiter = ',', required = true, value_parser = fps_app::address::parse_gateway)]
    gateways: Vec<std::net::SocketAddr>,
    /// FPUs in the grid (driver ids 0..N; default: the generated MOONS-like grid's).
    #[arg(long, value_parser = fps_app::bounds::parse_fpus)]
    fpus: Option<usize>,
    /// Captures of every CAN frame on the TCP streams to the gateways.
    #[command(flatten)]
    capture: CaptureArgs,
}

type Connected = (
    tokio::runtime::Runtime,
    controller::driver::GridDriver,
    fps_app::session::tap::Tap,
);

impl Gateway {
    fn connect(&self) -> Result<Connected, String> {
        let n = self
            .fpus
            .unwrap_or_else(|| focal_plane::grid::moons_like().units.len());
        let rt = observe::real_time_runtime().map_err(|e| e.to_string())?;
        let (d, tap) = rt.block_on(fps_app::session::tap::connect_tcp(
            &self.gateways,
            controller::driver::DriverConfig::new(n),
            &self.capture,
        ))?;
        Ok((rt, d, tap))
    }
}

fn parse_bus(s: &str) -> Result<(usize, u8), String> {
    let (g, b) = s.split_once(':').ok_or("GATEWAY:BUS, e.g. 0:3")?;
    let g = g
        .parse()
        .map_err(|_| format!("gateway `{g}` is not a number"))?;
    let b: u8 = b
        .parse()
        .map_err(|_| format!("bus `{b}` is not a number"))?;
    if b > 4 {
        return Err(format!("bus {b}: a gateway has buses 0..4"));
    }
    Ok((g, b))
}

/// A grid on external gateways, and the controller's status database.
#[derive(clap::Args)]
struct External {
    /// Gateways, comma-separated HOST:PORT in gateway order (HOST an address or a name).
    #[arg(long, value_delimiter = ',', required = true, value_parser = fps_app::address::parse_gateway)]
    gateways: Vec<std::net::SocketAddr>,
    /// Status database directory.
    #[arg(long)]
    db: PathBuf,
    /// PAF layout (default: the generated MOONS-like grid).
    #[arg(long)]
    layout: Option<PathBuf>,
    /// Only the N positioners nearest the field centre (as `fps sim --fpus`).
    #[arg(long)]
    fpus: Option<usize>,
    /// Log level of the controller's journal (error, warn, info, debug, trace).
    #[arg(long, default_value = "info")]
    log_level: tracing::Level,
    /// Health-log entries kept per FPU in the status database (the oldest go first).
    #[arg(long, default_value_t = controller::db::HEALTH_KEEP, value_parser = fps_app::bounds::parse_keep)]
    health_keep: usize,
}

impl External {
    fn db(&self) -> ops::Db {
        ops::Db {
            dir: self.db.clone(),
            health_keep: self.health_keep,
        }
    }

    fn instrument(&self) -> Result<std::sync::Arc<Instrument>, String> {
        gateway_sim::cli::init_logging(self.log_level);
        let inst = Instrument::load(self.layout.as_deref())?;
        let inst = match self.fpus {
            Some(n) => Instrument::of(inst.layout.patch(n).map_err(|e| format!("--fpus {e}"))?)?,
            None => inst,
        };
        Ok(std::sync::Arc::new(inst))
    }

    fn block_on<T>(
        &self,
        f: impl std::future::Future<Output = Result<T, String>>,
    ) -> Result<T, String> {
        observe::real_time_runtime()
            .map_err(|e| e.to_string())?
            .block_on(f)
    }
}

impl Field {
    fn load(&self) -> Result<(Instrument, focal_plane::targets::TargetSet), String> {
        let inst = Instrument::load_with(self.layout.as_deref(), self.ranges.clone())?;
        let set = inst.targets(self.targets.as_deref(), self.density, self.seed)?;
        Ok((inst, set))
    }
}

fn run(cli: Cli) -> Result<(), String> {
    match cli.command {
        Command::Observe {
            field,
            report: dir,
            db,
            gateways,
            metrology,
            real_time,
            adopt_counts,
            log_level,
            record,
            health_keep,
            capture,
            web,
        } => {
            gateway_sim::cli::init_logging(log_level);
            if web.is_some() && !gateways.is_empty() {
                return Err("--web shows the in-process simulator; on external gateways run the view on the simulator's side (`fps sim --web ADDR`)".into());
            }
            // The view's address is taken first: a busy port stops the command before
            // anything is written or run.
            let web = web
                .map(|a| harness::web::Web::start(a, !real_time))
                .transpose()?
                .map(std::sync::Arc::new);
            let view = web
                .clone()
                .map(|w| w as std::sync::Arc<dyn fps_app::view::View>);
            fps_app::report::outputs::check_dir(&dir, "--report")?;
            if let Some(r) = &record {
                fps_app::report::outputs::check_file(r, "--record")?;
            }
            let (inst, set) = field.load()?;
            let external = !gateways.is_empty();
            let options = ObserveOptions {
                planner: field.planner,
                seed: field.seed,
                db,
                gateways: if external {
                    Gateways::Tcp(gateways)
                } else {
                    Gateways::Simulated
                },
                metrology,
                adopt_counts,
                progress: harness::progress::bars(),
                record: record.as_ref().map(|_| fps_app::record::Source::Observe {
                    layout: field
                        .layout
                        .as_ref()
                        .map(|p| std::fs::canonicalize(p).unwrap_or_else(|_| p.clone())),
                    central: None,
                    seed: field.seed,
                }),
                health_keep,
                capture_epoch_ns: if real_time && !external {
                    gateway_sim::capture::wall_epoch_ns()
                } else {
                    0
                },
                capture: capture.clone(),
                web: view,
                ..ObserveOptions::default()
            };
            if let Some(w) = &web {
                w.wait_for_viewer();
            }
            let runtime = if real_time || external {
                observe::real_time_runtime()
            } else {
                observe::virtual_runtime()
            }
            .map_err(|e| e.to_string())?;
            let inst = std::sync::Arc::new(inst);
            let result = runtime.block_on(observe::observe(inst.clone(), &set, &options));
            if let Some(w) = &web {
                w.finish(&match &result {
                    Ok((o, _, _)) => format!(
                        "{} of {} planned FPUs on target, {} back at the datum",
                        o.reached, o.planned, o.back_at_datum
                    ),
                    Err(e) => format!("stopped: {e}"),
                });
            }
            let (obs, problem, plan) = result.map_err(|e| e.to_string())?;
            let v = &obs.virtual_s;
            println!("observation of {} FPUs ({})", obs.fpus, obs.layout);
            println!(
                "  targets {}: {} dropped in conflict, {} beyond reach, {} planned",
                obs.targets, obs.conflict_rejected, obs.unreachable, obs.planned
            );
            println!(
                "  on target {} of {} planned ({:.2} %){}",
                obs.reached,
                obs.planned,
                100.0 * obs.reached as f64 / obs.planned.max(1) as f64,
                obs.pairs.map_or(String::new(), |(b, n)| format!(
                    ", XSWITCH pairs both on target {b} of {n}"
                ))
            );
            println!(
                "  planning {:.2} s, verification {:.2} s ({:?}, {} segments)",
                obs.planning_s, obs.verification_s, obs.planner, obs.segments
            );
            let st = &obs.start;
            if !(st.interrupted_moves.is_empty()
                && st.interrupted_uploads.is_empty()
                && st.mismatched.is_empty())
            {
                println!(
                    "  start: {} interrupted moves (ended inside their envelopes), {} interrupted uploads discarded, {} FPUs contradicting the database (measured)",
                    st.interrupted_moves.len(),
                    st.interrupted_uploads.len(),
                    st.mismatched.len()
                );
            }
            println!(
                "  {} time: start {:.2} s, initialise {:.2} s, upload {:.2} s, move {:.2} s, reverse {:.2} s, total {:.2} s",
                if real_time || external {
                    "wall"
                } else {
                    "virtual"
                },
                v.initialise,
                v.datum,
                v.upload,
                v.execute,
                v.reverse,
                v.total
            );
            match &obs.metrology {
                Some(m) => println!(
                    "  metrology: {} of {} within 50 µm, mean {:.1} µm, max {:.1} µm; {}back at datum {}; time-outs {}",
                    m.on_target,
                    m.measured,
                    m.mean_um,
                    m.max_um,
                    obs.contacts
                        .map_or(String::new(), |k| format!("contacts {k}; ")),
                    obs.back_at_datum,
                    obs.timeouts
                ),
                None => println!(
                    "  no metrology camera; back at datum {}; time-outs {}",
                    obs.back_at_datum, obs.timeouts
                ),
            }
            println!(
                "  wall time {:.2} s ({:.1}× real time)",
                obs.wall_s,
                v.total / obs.wall_s.max(1e-9),
            );
            let written = report::write(&dir, &inst, &obs, &problem, &plan)?;
            println!("  report: {}", fps_app::report::outputs::listed(&written));
            if capture.wanted() {
                println!("  capture written ({})", capture.describe());
            }
            if let (Some(path), Some(rec)) = (&record, &obs.recording) {
                let text = serde_json::to_string(rec).map_err(|e| e.to_string())?;
                std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))?;
                println!(
                    "  recorded {} frames to {}",
                    rec.frames.len(),
                    path.display()
                );
            } else if record.is_some() {
                println!("  nothing recorded: recording needs the in-process simulator");
            }
            if let Some(k) = obs.contacts.filter(|&k| k > 0) {
                return Err(format!("{k} contacts in the simulated world"));
            }
            Ok(())
        }
        Command::Soak(args) => harness::soak::main(args),
        Command::Plan { field, out, svg } => {
            fps_app::report::outputs::check_file(&out, "--out")?;
            if let Some(p) = &svg {
                fps_app::report::outputs::check_file(p, "--svg")?;
            }
            let (inst, set) = field.load()?;
            observe::nothing_to_move(&inst, &set).map_err(|e| e.to_string())?;
            let planner = field.planner;
            let problem = inst.problem(&set);
            let plan = inst
                .plan(&problem, planner, field.seed)
                .map_err(|e| e.to_string())?;
            let (conflict, beyond_reach) = report::dropped(&problem);
            println!(
                "{planner:?}: {} of {} planned FPUs on target ({} targets: {} dropped in conflict, {} beyond reach), {} segments within {}, planning {:.2} s, verification {:.2} s",
                plan.reached(),
                problem.assigned(),
                set.targets.len(),
                conflict,
                beyond_reach,
                plan.mv.segments(),
                inst.ranges.name(),
                plan.planning.as_secs_f64(),
                plan.verification.as_secs_f64()
            );
            let file = plan.to_path_file(&inst.layout, &problem, &inst.layout.source);
            fps_app::report::outputs::write(&out, &file.to_json())?;
            let mut written = vec![out];
            if let Some(p) = svg {
                let title = report::plan_title(&inst, &problem, &plan, planner);
                fps_app::report::outputs::write(
                    &p,
                    &report::focal_plane_svg(&inst, &problem, &plan, &title),
                )?;
                written.push(p);
            }
            println!("wrote {}", fps_app::report::outputs::listed(&written));
            Ok(())
        }
        Command::Campaign(a) => harness::campaign::cli::run(a),
        Command::SyncTest {
            runs,
            threshold_ms,
            broken_line,
            layout,
            seed,
            report: dir,
            real_time,
            capture,
        } => {
            fps_app::report::outputs::check_dir(&dir, "--report")?;
            let inst = Instrument::load(layout.as_deref())?;
            let options = sync::SyncOptions {
                runs,
                threshold_us: threshold_ms * 1000.0,
                broken_line,
                seed,
                capture: capture.clone(),
            };
            let c = if real_time {
                observe::real_time_runtime()
                    .map_err(|e| e.to_string())?
                    .block_on(sync::campaign_real_time(&inst, &options))
            } else {
                sync::campaign(&inst, &options)
            }
            .map_err(|e| e.to_string())?;
            for r in c.runs.iter().filter(|r| r.flagged).take(20) {
                println!(
                    "run {}: spread {:.1} µs, {} started, {} did not start",
                    r.run, r.spread_us, r.started, r.missing
                );
            }
            println!(
                "{} runs of {} FPUs: worst spread {:.1} µs, median {:.1} µs, mean {:.1} µs; {} runs flagged (over {threshold_ms} ms or FPUs not started)",
                c.runs.len(),
                c.fpus,
                c.worst_us,
                c.median_us,
                c.mean_us,
                c.flagged
            );
            print!("{}", sync::histogram_text(&c));
            if capture.wanted() {
                println!("capture written ({})", capture.describe());
            }
            let json = dir.join("sync.json");
            let svg = dir.join("sync-histogram.svg");
            fps_app::report::outputs::write(
                &json,
                &serde_json::to_string_pretty(&c).map_err(|e| e.to_string())?,
            )?;
            fps_app::report::outputs::write(&svg, &harness::sync_svg::histogram(&c))?;
            println!("wrote {}", fps_app::report::outputs::listed(&[json, svg]));
            if c.flagged > 0 {
                return Err(format!("{} of {} runs flagged", c.flagged, c.runs.len()));
            }
            Ok(())
        }
        Command::Sim { args, web } => {
            gateway_sim::cli::init_logging(args.log_level);
            let web = web
                .map(|a| harness::web::Web::start(a, false))
                .transpose()?
                .map(std::sync::Arc::new);
            let watch = web.clone().map(|w| -> gateway_sim::cli::OnGrid {
                Box::new(move |grid| {
                    w.attach(grid, "fps sim");
                    println!("live view at {}", w.url());
                })
            });
            tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
                .map_err(|e| e.to_string())?
                .block_on(gateway_sim::cli::run_watched(args, watch))
        }
        Command::Status {
            grid,
            json,
            positions,
        } => {
            let inst = grid.instrument()?;
            let s = grid.block_on(ops::status(&inst, &grid.gateways, &grid.db()))?;
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&s).map_err(|e| e.to_string())?
                );
            } else {
                print!(
                    "{}",
                    fps_app::report::status_text::table(&inst.layout, &s, positions)
                );
            }
            Ok(())
        }
        Command::Calibrate {
            grid,
            alpha_deg,
            beta_deg,
            adopt_counts,
            metrology,
        } => {
            let inst = grid.instrument()?;
            let delta = focal_plane::kinematics::turn_steps(alpha_deg, beta_deg);
            let at = grid.block_on(ops::calibrate(
                &inst,
                &grid.gateways,
                &grid.db(),
                adopt_counts,
                delta,
                metrology,
                &*harness::progress::bars(),
            ))?;
            match at.first() {
                Some(p) if at.iter().all(|q| q == p) => println!(
                    "calibration move done: {} FPUs, all at {}",
                    at.len(),
                    fps_app::report::words::steps(*p)
                ),
                _ => println!(
                    "calibration move done: {} FPUs, not all at the same counts (`fps status --positions` lists them)",
                    at.len()
                ),
            }
            Ok(())
        }
        Command::Recover {
            grid,
            metrology,
            json,
        } => {
            let inst = grid.instrument()?;
            let r = grid.block_on(ops::recover(
                &inst,
                &grid.gateways,
                &grid.db(),
                metrology,
                &*harness::progress::bars(),
            ))?;
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&r).map_err(|e| e.to_string())?
                );
                return Ok(());
            }
            if let Some(m) = &r.measured {
                println!(
                    "metrology: {} FPUs restored, {} corrected",
                    m.restored.len(),
                    m.corrected.len()
                );
            }
            println!("recovered: {}", fps_app::report::words::fps_states(&r.fps));
            Ok(())
        }
        Command::Scenario {
            files,
            record,
            report: out,
            capture,
            web,
        } => {
            let web = web.map(|a| harness::web::Web::start(a, true)).transpose()?;
            if let Some(dir) = &out {
                fps_app::report::outputs::check_dir(dir, "--report")?;
            }
            if let Some(r) = &record {
                if files.len() == 1 && r.extension().is_some() {
                    fps_app::report::outputs::check_file(r, "--record")?;
                } else {
                    fps_app::report::outputs::check_dir(r, "--record")?;
                }
            }
            let runtime = observe::virtual_runtime().map_err(|e| e.to_string())?;
            if let Some(w) = &web {
                w.wait_for_viewer();
            }
            let mut failed = 0;
            for file in &files {
                let (s, text) = fps_app::scenario::check::load(file)?;
                let base = file.parent().unwrap_or(std::path::Path::new("."));
                let stem = file
                    .file_stem()
                    .map_or("scenario".into(), |s| s.to_string_lossy().into_owned());
                let this_capture = if files.len() > 1 {
                    harness::capture_files::per_file(&capture, &stem)
                } else {
                    capture.clone()
                };
                let (o, rec) = match runtime.block_on(fps_app::scenario::run::run_with(
                    &s,
                    &text,
                    base,
                    record.is_some(),
                    &this_capture,
                    web.as_ref().map(|w| w as &dyn fps_app::view::View),
                )) {
                    Ok(r) => r,
                    Err(e) => {
                        println!("{}: ERROR — {e}", file.display());
                        failed += 1;
                        continue;
                    }
                };
                println!(
                    "{}: {} — move {}{}, {} unknown, recovered {}, {:.1} s virtual",
                    file.display(),
                    if o.passed() { "PASS" } else { "FAIL" },
                    o.result,
                    if o.named.is_empty() {
                        String::new()
                    } else {
                        format!(" ({} FPUs named)", o.named.len())
                    },
                    o.unknown,
                    o.recovered,
                    o.virtual_s
                );
                for f in &o.failures {
                    println!("  expected: {f}");
                }
                if let Some(w) = &web {
                    w.note(
                        "run",
                        format!(
                            "{}: {} — move {}",
                            s.name,
                            if o.passed() { "PASS" } else { "FAIL" },
                            o.result
                        ),
                    );
                }
                failed += usize::from(!o.passed());
                if this_capture.wanted() {
                    println!("  capture written ({})", this_capture.describe());
                }
                if let (Some(r), Some(rec)) = (&record, rec) {
                    let path = if files.len() == 1 && r.extension().is_some() {
                        r.clone()
                    } else {
                        std::fs::create_dir_all(r).map_err(|e| format!("{}: {e}", r.display()))?;
                        r.join(format!("{stem}.recording.json"))
                    };
                    let text = serde_json::to_string(&rec).map_err(|e| e.to_string())?;
                    std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))?;
                    println!(
                        "  recorded {} frames to {}",
                        rec.frames.len(),
                        path.display()
                    );
                }
                if let Some(dir) = &out {
                    let inst = scenario::instrument(&s, base)?;
                    let p = dir.join(format!("{stem}.json"));
                    let v = fps_app::scenario::report::json(&inst, &o);
                    let text = serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?;
                    fps_app::report::outputs::write(&p, &text)?;
                    let mut written = vec![p];
                    if !o.named.is_empty() && !o.after_move.is_empty() {
                        let title = format!("{}: {}", s.name, o.result);
                        let svg = report::snapshot_svg(&inst, &o.after_move, &o.named, &title);
                        let p = dir.join(format!("{stem}-snapshot.svg"));
                        fps_app::report::outputs::write(&p, &svg)?;
                        written.push(p);
                    }
                    println!("  report: {}", fps_app::report::outputs::listed(&written));
                }
            }
            if let Some(w) = &web {
                w.finish(&format!(
                    "{} of {} scenarios passed",
                    files.len() - failed,
                    files.len()
                ));
            }
            if failed > 0 {
                return Err(format!("{failed} of {} scenarios failed", files.len()));
            }
            Ok(())
        }
        Command::Replay { recording } => {
            let text = std::fs::read_to_string(&recording)
                .map_err(|e| format!("{}: {e}", recording.display()))?;
            let rec: fps_app::record::RunRecording = serde_json::from_str(&text)
                .map_err(|e| format!("{}: not a recording: {e}", recording.display()))?;
            match fps_app::replay::replay(&rec)
                .map_err(|e| format!("{}: {e}", recording.display()))?
            {
                Ok(n) => {
                    println!("{}: {n} frames replayed, identical", recording.display());
                    Ok(())
                }
                Err(d) => Err(format!(
                    "{}: first divergence at frame {}:\n  recorded: {}\n  replayed: {}",
                    recording.display(),
                    d.frame,
                    fps_app::report::words::maybe_frame(d.recorded.as_ref()),
                    fps_app::report::words::maybe_frame(d.replayed.as_ref())
                )),
            }
        }
        Command::Fpu {
            grid,
            fpu,
            broadcast,
            db,
            command,
        } => {
            let request = harness::fpu::parse(&command)?;
            let to = match (fpu, broadcast) {
                (Some(f), _) => harness::fpu::Target::Fpu(f),
                (_, Some((g, b))) => harness::fpu::Target::Bus(g, b),
                _ => return Err("give --fpu ID or --broadcast GATEWAY:BUS".into()),
            };
            let (rt, mut d, tap) = grid.connect()?;
            match (&db, fpu) {
                (Some(db), Some(f)) => {
                    rt.block_on(harness::fpu::place::check(&mut d, f, db, &grid.gateways))?
                }
                _ => rt.block_on(harness::fpu::population::check(&mut d, &grid.gateways))?,
            }
            let sent = rt.block_on(harness::fpu::send(&mut d, to, request))?;
            drop(d);
            tap.finish()?;
            for line in &sent.lines {
                println!("{line}");
            }
            if sent.answered() {
                Ok(())
            } else {
                Err(match sent.error {
                    Some(e) => format!("no answer: {e}"),
                    None => "no reply from the FPU".into(),
                })
            }
        }
        Command::Conformance { grid, under, json } => {
            if let Some(p) = &json {
                fps_app::report::outputs::check_file(p, "--json")?;
            }
            let (rt, mut d, tap) = grid.connect()?;
            let fpus: Vec<usize> = if under.is_empty() {
                (0..d.core.fpus.len().min(24)).collect()
            } else {
                under
            };
            let cells = rt.block_on(harness::conformance::run(&mut d, &fpus))?;
            drop(d);
            tap.finish()?;
            print!("{}", harness::conformance::table(&cells));
            let failed: Vec<_> = cells.iter().filter(|c| !c.pass).collect();
            for c in &failed {
                println!(
                    "FAIL {} in {} (FPU {}): expected {}, got {}",
                    c.command, c.state, c.fpu, c.expected, c.got
                );
            }
            if let Some(p) = json {
                let text = serde_json::to_string_pretty(&cells).map_err(|e| e.to_string())?;
                fps_app::report::outputs::write(&p, &text)?;
                println!("wrote {}", p.display());
            }
            if failed.is_empty() {
                println!("{} cells: all conform to spec §5.2", cells.len());
                Ok(())
            } else {
                Err(format!(
                    "{} of {} cells do not conform",
                    failed.len(),
                    cells.len()
                ))
            }
        }
        Command::Trace {
            files,
            fpu,
            command,
            from,
            to,
            fpus,
            to_pcapng,
        } => {
            let mut entries = Vec::new();
            let mut stated = None;
            for (i, f) in files.iter().enumerate() {
                let r = harness::trace::sources::read(f, i)?;
                stated = stated.or(r.fpus);
                entries.extend(r.entries);
            }
            entries.sort_by_key(|e| e.ns);
            let n = fpus
                .or(stated)
                .unwrap_or_else(|| focal_plane::grid::moons_like().units.len());
            harness::trace::gateways::resolve(&mut entries, n);
            let filter = harness::trace::Filter {
                fpu,
                command,
                from,
                to,
            };
            if let Some(out) = to_pcapng {
                let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
                let file =
                    std::fs::File::create(&out).map_err(|e| format!("{}: {e}", out.display()))?;
                let k = harness::trace::to_pcapng::write(
                    std::io::BufWriter::new(file),
                    &entries,
                    &names,
                )
                .map_err(|e| format!("{}: {e}", out.display()))?;
                eprintln!("fps trace: {k} CAN frames written to {}", out.display());
            }
            // A reader that stops early (`| head`) ends the timeline, not the program.
            use std::io::Write;
            let mut stdout = std::io::BufWriter::new(std::io::stdout().lock());
            let lines = harness::trace::timeline(&entries, &filter);
            let written = lines
                .iter()
                .try_for_each(|line| writeln!(stdout, "{line}"))
                .and_then(|()| stdout.flush());
            match written {
                Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
                    return Err(format!("standard output: {e}"));
                }
                _ => {}
            }
            Ok(())
        }
        Command::Verify {
            paths,
            layout,
            ranges,
        } => {
            let text =
                std::fs::read_to_string(&paths).map_err(|e| format!("{}: {e}", paths.display()))?;
            let file =
                PathFile::from_json(&text).map_err(|e| format!("{}: {e}", paths.display()))?;
            let (layout, said) = match layout {
                Some(p) => {
                    let said = format!("layout {} (--layout)", p.display());
                    (Some(p), said)
                }
                None => fps_app::report::pathclaims::named_layout(&file)
                    .map_err(|e| format!("{}: {e}", paths.display()))?,
            };
            println!("{said}");
            let inst = Instrument::load_with(layout.as_deref(), ranges)?;
            fps_app::report::pathclaims::check(&file, &inst.layout)
                .map_err(|e| format!("{}: {e}", paths.display()))?;
            let (start, mv) = file
                .to_move(&inst.layout)
                .map_err(|e| format!("{}: {e}", paths.display()))?;
            let claims = file.claims(&inst.layout);
            let report = inst.verifier.verify_claims(&start, &mv, &claims);
            let id = |i: usize| inst.layout.units[i].id;
            for (i, why) in &report.outcomes {
                println!("outcome: FPU {} {why}", id(*i));
            }
            for c in &report.collisions {
                println!(
                    "collision: FPUs {} and {} in segment {} at {:.2}",
                    id(c.a),
                    id(c.b),
                    c.segment,
                    c.at
                );
            }
            for (i, k) in &report.limits {
                let arms = &inst.verifier.arms()[*i];
                println!(
                    "limit breach: FPU {} leaves {} (alpha {:.1}..{:.1}°, beta {:.1}..{:.1}°) after segment {k}",
                    id(*i),
                    inst.ranges.name(),
                    arms.alpha_limits.0,
                    arms.alpha_limits.1,
                    arms.beta_limits.0,
                    arms.beta_limits.1
                );
            }
            for (i, v) in &report.rules {
                println!(
                    "motor rule {:?}: FPU {} segment {} {}",
                    v.rule,
                    id(*i),
                    v.segment,
                    if v.arm == 0 { "alpha" } else { "beta" }
                );
            }
            if let Some(s) = &report.shape {
                println!("shape: {s}");
            }
            if report.ok() {
                println!(
                    "{}: {} FPUs, {} segments: verified, no contact, within {}, both rule sets hold, every outcome label true ({} on target within {} µm)",
                    paths.display(),
                    mv.waveforms.len(),
                    mv.segments(),
                    inst.ranges.name(),
                    claims
                        .iter()
                        .filter(|c| c.outcome == Outcome::Reached)
                        .count(),
                    inst.layout.params.tolerance_um
                );
                Ok(())
            } else {
                Err(format!("{}: verification failed", paths.display()))
            }
        }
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

fn main() -> ExitCode {
    quiet_on_closed_pipe();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("fps: {e}");
            ExitCode::FAILURE
        }
    }
}
