//! `fps night`: a night of observation blocks on one controller session and one status
//! database, and its table (per block and for the night).

use std::path::PathBuf;

use fps_app::night;
use fps_app::observe::{self, Gateways, ObserveOptions};

use super::common::GridSize;

/// `fps night`'s options.
#[derive(clap::Args)]
pub struct Args {
    /// The night file (TOML): the night's settings and its `[[block]]`s, in order; each
    /// a target file, a generated field or a path file planned earlier, with its
    /// exposures, drift and faults (see the README's "A night" section).
    pub night: PathBuf,
    /// Where the night's report goes: night.json (every block's figures), checked before
    /// the night starts.
    #[arg(long, default_value = "fps-night")]
    pub report: PathBuf,
    /// Status database directory (default: a fresh temporary one).
    #[arg(long)]
    pub db: Option<PathBuf>,
    /// External gateways, comma-separated HOST:PORT in gateway order (real hardware or
    /// `fps sim`), in real time. The night's `errors` and faults are then refused.
    #[arg(long, value_delimiter = ',', value_parser = fps_app::address::parse_gateway)]
    pub gateways: Vec<std::net::SocketAddr>,
    /// Metrology camera on external gateways, HOST:PORT.
    #[arg(long, requires = "gateways", value_parser = fps_app::address::parse_gateway)]
    pub metrology: Option<std::net::SocketAddr>,
    /// Serve a live view of the night at ADDR (HOST:PORT, or a bare PORT on 127.0.0.1);
    /// the night waits for the first browser.
    #[arg(long, value_name = "ADDR", value_parser = fps_app::address::parse_web)]
    pub web: Option<std::net::SocketAddr>,
    /// Log level of the controller's journal (error, warn, info, debug, trace).
    #[arg(long, default_value = "warn")]
    pub log_level: tracing::Level,
    /// The grid's size (`--fpus N`, as `fps sim --fpus N` serves it); the night file's
    /// `fpus` says the same, and the two must agree when both are given.
    #[command(flatten)]
    pub size: GridSize,
}

/// Runs `fps night`.
pub fn run(args: Args) -> Result<(), String> {
    gateway_sim::cli::init_logging(args.log_level);
    let plan = night::read(&args.night)?;
    let external = !args.gateways.is_empty();
    if external && args.web.is_some() {
        return Err("--web shows the in-process simulator; on external gateways run the view on the simulator's side (`fps sim --web ADDR`)".into());
    }
    if let Some(b) = plan
        .blocks
        .iter()
        .find(|b| external && !b.faults.is_empty())
    {
        return Err(format!(
            "{}: block `{}` injects faults, which only the in-process simulator takes",
            args.night.display(),
            b.name
        ));
    }
    fps_app::report::outputs::check_dir(&args.report, "--report")?;
    if let Some(d) = &args.db
        && let Some(note) = fps_app::report::outputs::check_db(d, "--db", true)?
    {
        eprintln!("fps: {note}");
    }
    let web = args
        .web
        .map(|a| crate::web::Web::start(a, !external))
        .transpose()?
        .map(std::sync::Arc::new);
    let errors = match (plan.errors.as_str(), external) {
        ("moons", false) => gateway_sim::ErrorModel::moons(),
        _ => gateway_sim::ErrorModel::none(),
    };
    let margin_um = if errors.mechanics_on() {
        observe::MOONS_MARGIN_UM
    } else {
        0.0
    };
    let mut inst = fps_app::setup::Instrument::load(plan.layout.as_deref())?;
    match (args.size.fpus, plan.fpus) {
        (Some(given), Some(file)) if given != file => {
            return Err(format!(
                "--fpus {given}, but {} says `fpus = {file}`: give one, or the same number",
                args.night.display()
            ));
        }
        (Some(_), _) => inst = fps_app::setup::Instrument::of(args.size.layout(inst.layout)?)?,
        (None, Some(n)) => {
            let layout = inst.layout.patch(n).map_err(|e| format!("`fpus`: {e}"))?;
            inst = fps_app::setup::Instrument::of(layout)?;
        }
        (None, None) => {}
    }
    let inst = inst.with_margin(margin_um / 1000.0)?;
    let options = ObserveOptions {
        seed: plan.seed,
        db: args.db,
        gateways: if external {
            Gateways::Tcp(args.gateways)
        } else {
            Gateways::Simulated
        },
        metrology: args.metrology,
        progress: crate::progress::bars(),
        web: web
            .clone()
            .map(|w| w as std::sync::Arc<dyn fps_app::view::View>),
        lost_steps_mm: errors.mechanics_on().then_some(0.3),
        errors,
        corrections: plan.corrections,
        exposures: plan.exposures_averaged,
        tables: plan.tables.clone(),
        ..ObserveOptions::default()
    };
    if let Some(w) = &web {
        w.wait_for_viewer();
    }
    let runtime = if external {
        observe::real_time_runtime()
    } else {
        observe::virtual_runtime()
    }
    .map_err(|e| e.to_string())?;
    let inst = std::sync::Arc::new(inst);
    let result = runtime.block_on(night::run(&inst, &plan, &options));
    if let Some(w) = &web {
        w.finish(&match &result {
            Ok(r) => format!(
                "{} blocks, {} of {} FPUs home",
                r.blocks.len(),
                r.back_at_datum,
                r.fpus
            ),
            Err(e) => format!("stopped: {e}"),
        });
    }
    let report = result.map_err(|e| GridSize::explain(e.to_string(), inst.layout.units.len()))?;
    println!(
        "night of {} blocks ({}), {} FPUs",
        plan.blocks.len(),
        args.night.display(),
        report.fpus
    );
    print!("{}", report.table());
    let path = args.report.join("night.json");
    let text = serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?;
    std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))?;
    println!("  report: {}", path.display());
    report.verdict()
}
