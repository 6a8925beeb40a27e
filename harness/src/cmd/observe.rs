//! `fps observe`: a full observation through the FPS controller, on the in-process simulator or external gateways, and its report.

use std::path::PathBuf;

use fps_app::observe::{self, Gateways, ObserveOptions};
use fps_app::report;
use gateway_sim::capture::CaptureArgs;

use super::common::{Field, GridSize};

/// `fps observe`'s options.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub field: Field,
    /// Report folder, checked before the observation starts. It receives four files:
    /// summary.json (the numbers printed, what start found, the controller's journal),
    /// paths.json (the verified path file, `fps verify` reads it), focal-plane.svg
    /// (every FPU at its end position, coloured by outcome) and paths.svg (the
    /// planned fibre tracks).
    #[arg(long, default_value = "fps-report")]
    pub report: PathBuf,
    /// Status database directory (default: a fresh temporary one). A second
    /// controller on the same directory is refused.
    #[arg(long)]
    pub db: Option<PathBuf>,
    /// External gateways, comma-separated host:port in gateway order (real hardware
    /// or `fps sim`), in real time; no metrology camera unless `--metrology` is given.
    #[arg(long, value_delimiter = ',', value_parser = fps_app::address::parse_gateway)]
    pub gateways: Vec<std::net::SocketAddr>,
    /// Metrology camera on external gateways, HOST:PORT (`fps sim` serves one on the
    /// port after its gateways'): every FPU is measured before planning (UNKNOWN ones
    /// restored, as `fps recover --metrology` does) and again after the move.
    #[arg(long, requires = "gateways", value_parser = fps_app::address::parse_gateway)]
    pub metrology: Option<std::net::SocketAddr>,
    /// Run the in-process simulator in real time instead of virtual time.
    #[arg(long)]
    pub real_time: bool,
    /// Take the counts of FPUs the database does not know as true (needed on
    /// external gateways without metrology; never used for FPUs that contradict it).
    #[arg(long)]
    pub adopt_counts: bool,
    /// Log level of the controller's journal (error, warn, info, debug, trace).
    #[arg(long, default_value = "warn")]
    pub log_level: tracing::Level,
    /// Record the run (the simulator's inputs and every CAN frame) for `fps replay`.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Health-log entries kept per FPU in the status database (the oldest go first).
    #[arg(long, default_value_t = controller::db::HEALTH_KEEP, value_parser = fps_app::bounds::parse_keep)]
    pub health_keep: usize,
    /// Captures of every CAN frame (on external gateways: of the TCP streams).
    #[command(flatten)]
    pub capture: CaptureArgs,
    /// Serve a live view of the run in the browser at ADDR (HOST:PORT, or a bare PORT
    /// on 127.0.0.1): the focal plane, FPU states, FPS states, bus load, events. The run
    /// waits for the first browser; in virtual time the page sets its speed (real time
    /// by default, `?speed=0` in the address for as fast as possible).
    #[arg(long, value_name = "ADDR", value_parser = fps_app::address::parse_web)]
    pub web: Option<std::net::SocketAddr>,
    /// Correction moves after the blind move, each from a fresh metrology measurement
    /// (seed Figure 12); 0 for the blind move only. Needs a camera (on external gateways
    /// without `--metrology` the default is 0).
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=10))]
    pub corrections: Option<u8>,
    /// Metrology exposures averaged for each measurement after a move (1 to 20): the
    /// camera's noise and seeing average down.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(1..=20))]
    pub exposures: u8,
    /// The in-process simulator's positioning error model: `moons` (gearbox curves,
    /// repeatability, backlash, camera noise and turbulence sized to the MOONS test
    /// rig and DESI's camera; the default) or `none` (exact mechanics, the camera's
    /// 12 µm noise). External gateways have their own mechanics.
    #[arg(long, value_enum)]
    pub errors: Option<Errors>,
    /// A path file planned earlier (`fps plan --out`, the Python package): executed
    /// instead of planning the targets. It must start where the grid is (at the datum
    /// after initialisation) and is verified again before anything moves.
    #[arg(long, conflicts_with_all = ["targets", "density"])]
    pub paths: Option<PathBuf>,
    /// A catalogue (CSV as `fps assign` reads it) assigned in STARE to the FPUs instead of
    /// a target file; `fps assign` has the other options (XSWITCH, sky fibres, RA/Dec).
    /// (Boxed: the arguments stay small enough for clippy's large_enum_variant.)
    #[arg(long, conflicts_with_all = ["targets", "density", "paths", "record"], value_parser = boxed_path)]
    pub catalogue: Option<Box<PathBuf>>,
    /// Gearbox calibration tables (seed §5.2): `stored` (the status database's, where it
    /// has them; a fresh database has none), `measure` (with the camera, from the datum,
    /// before the observation; stored in the database), or `ignore`. With tables the
    /// planners turn each target into the counts that truly put the fibre there.
    #[arg(long, default_value = "stored", value_parser = fps_app::observe::Tables::parse)]
    pub tables: fps_app::observe::Tables,
}

/// `--errors`: the in-process simulator's positioning error model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Errors {
    /// The MOONS test rig's errors.
    Moons,
    /// Exact mechanics.
    None,
}

fn boxed_path(s: &str) -> Result<Box<PathBuf>, String> {
    Ok(Box::new(PathBuf::from(s)))
}

/// Runs `fps observe`.
pub fn run(args: Args) -> Result<(), String> {
    let Args {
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
        corrections,
        exposures,
        errors,
        paths,
        catalogue,
        tables,
    } = args;
    gateway_sim::cli::init_logging(log_level);
    let external = !gateways.is_empty();
    if external && errors == Some(Errors::Moons) {
        return Err("--errors sets the in-process simulator's mechanics; external gateways have their own (`fps sim` serves exact ones)".into());
    }
    if external && corrections.is_some_and(|k| k > 0) && metrology.is_none() {
        return Err("--corrections needs a metrology camera: give --metrology HOST:PORT".into());
    }
    let paths = paths
        .map(|p| {
            let text =
                std::fs::read_to_string(&p).map_err(|e| format!("--paths {}: {e}", p.display()))?;
            planner::check::pathfile::PathFile::from_json(focal_plane::text::strip_bom(&text))
                .map_err(|e| format!("--paths {}: {e}", p.display()))
        })
        .transpose()?;
    if web.is_some() && !gateways.is_empty() {
        return Err("--web shows the in-process simulator; on external gateways run the view on the simulator's side (`fps sim --web ADDR`)".into());
    }
    // The view's address is taken first: a busy port stops the command before
    // anything is written or run.
    let web = web
        .map(|a| crate::web::Web::start(a, !real_time))
        .transpose()?
        .map(std::sync::Arc::new);
    let view = web
        .clone()
        .map(|w| w as std::sync::Arc<dyn fps_app::view::View>);
    fps_app::report::outputs::check_dir(&dir, "--report")?;
    if let Some(r) = &record {
        fps_app::report::outputs::check_file(r, "--record")?;
    }
    capture.check()?;
    if let Some(d) = &db
        && let Some(note) = fps_app::report::outputs::check_db(d, "--db", true)?
    {
        eprintln!("fps: {note}");
    }
    let (inst, set) = field.load(if errors == Some(Errors::None) || external {
        0.0
    } else {
        observe::MOONS_MARGIN_UM
    })?;
    let set = match &catalogue {
        Some(c) => super::assign::for_observe(&inst, c, field.seed)?,
        None => set,
    };
    let corrections = corrections.unwrap_or(u8::from(!external || metrology.is_some()));
    let errors = match errors {
        Some(Errors::None) => gateway_sim::ErrorModel::none(),
        _ if external => gateway_sim::ErrorModel::none(),
        _ => gateway_sim::ErrorModel::moons(),
    };
    let errors_on = errors.mechanics_on() || errors.camera.is_on();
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
        progress: crate::progress::bars(),
        record: record.as_ref().map(|_| fps_app::record::Source::Observe {
            layout: field
                .layout
                .as_ref()
                .map(|p| std::fs::canonicalize(p).unwrap_or_else(|_| p.clone())),
            central: field.size.fpus,
            seed: field.seed,
            errors: errors.clone(),
        }),
        health_keep,
        capture_epoch_ns: if real_time && !external {
            gateway_sim::capture::wall_epoch_ns()
        } else {
            0
        },
        capture: capture.clone(),
        web: view,
        // Uncalibrated gearboxes land blind moves up to ~0.2 mm off their counts.
        lost_steps_mm: errors_on.then_some(0.3),
        errors,
        corrections: corrections.into(),
        exposures: exposures.into(),
        tables,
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
    let result = runtime.block_on(observe::observe(
        inst.clone(),
        match &paths {
            Some(file) => observe::Arrival::Planned(file),
            None => observe::Arrival::Targets(&set),
        },
        &options,
    ));
    if let Some(w) = &web {
        w.finish(&match &result {
            Ok((o, _, _)) => format!(
                "{} of {} planned FPUs on target, {} back at the datum",
                o.reached, o.planned, o.back_at_datum
            ),
            Err(e) => format!("stopped: {e}"),
        });
    }
    let (obs, problem, plan) =
        result.map_err(|e| GridSize::explain(e.to_string(), inst.layout.units.len()))?;
    print_summary(&obs, real_time || external);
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

/// The observation's figures, as printed; `wall`: its times are wall-clock times.
fn print_summary(obs: &fps_app::observe::Observation, wall: bool) {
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
        if wall { "wall" } else { "virtual" },
        v.initialise,
        v.datum,
        v.upload,
        v.execute,
        v.reverse,
        v.total
    );
    println!("  {}", obs.tables.line());
    if let Some(m) = &obs.metrology {
        println!("  {}", accuracy_line("blind move", m));
    }
    for (k, r) in obs.corrected.iter().enumerate() {
        let mut line = accuracy_line(
            &format!(
                "after {} correction{}",
                k + 1,
                if k == 0 { "" } else { "s" }
            ),
            &r.metrology,
        );
        line.push_str(&format!(" ({} FPUs moved", r.corrected));
        if !r.uncorrectable.is_empty() {
            let ids: Vec<String> = r
                .uncorrectable
                .iter()
                .take(5)
                .map(|(id, _)| id.to_string())
                .collect();
            line.push_str(&format!(
                "; {} not corrected (out of reach, unseen or a neighbour too close): {}",
                r.uncorrectable.len(),
                ids.join(", ")
            ));
        }
        if !r.too_large.is_empty() {
            let ids: Vec<String> = r
                .too_large
                .iter()
                .take(5)
                .map(|(id, d)| format!("{id} ({d:.0} µm)"))
                .collect();
            line.push_str(&format!(
                "; {} too far to correct: {}",
                r.too_large.len(),
                ids.join(", ")
            ));
        }
        line.push(')');
        println!("  {line}");
    }
    match &obs.metrology {
        Some(m) => println!(
            "  metrology: {} of {} within 50 µm, mean {:.1} µm, max {:.1} µm; {}back at datum {}; time-outs {}",
            obs.corrected.last().map_or(m, |r| &r.metrology).on_target,
            m.measured,
            obs.corrected.last().map_or(m, |r| &r.metrology).mean_um,
            obs.corrected.last().map_or(m, |r| &r.metrology).max_um,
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
}

/// "blind move: true rms 35.1 µm, p95 70.2, max 98.0; measured rms 36.0 µm".
fn accuracy_line(what: &str, m: &fps_app::observe::Metrology) -> String {
    let measured = format!("measured rms {:.1} µm, max {:.1}", m.rms_um, m.max_um);
    match &m.truth {
        Some(t) => format!(
            "{what}: true rms {:.1} µm, p95 {:.1}, max {:.1}; {measured}",
            t.rms_um, t.p95_um, t.max_um
        ),
        None => format!("{what}: {measured}"),
    }
}
