//! `fps soak`: many observations in a row on one status database, watching what must
//! stay flat over a night — wall time, this process's memory, the database's size on
//! disk and the on-target counts.
//!
//! One in-process simulated grid and one controller (one [`Session`]) serve every
//! observation, as at the telescope, where the FPS software runs from dusk to dawn: a
//! leak in the controller, the driver or the simulator grows here, where a fresh
//! process per observation would hide it. (Restarts on a database that lives on are what
//! every `fps` command on external gateways and the crash scenarios exercise.)
//! Observation i observes the generated field of seed S + i, planned with the same seed,
//! in virtual time; each ends with its way home, the move reversed, and the next one's
//! initialisation finds the datum again.

pub mod figures;
pub mod process;
pub mod summary;

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;

pub use figures::Figures;
use fps_app::observe::{self, ObserveOptions, Session};
use fps_app::setup::{Instrument, Planner};
pub use summary::Summary;

/// `fps soak`'s options.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// Observations in a row (1..=10000).
    #[arg(long, default_value_t = 100, value_parser = fps_app::bounds::parse_observations)]
    pub observations: usize,
    /// Seed of the simulator and of the first field; observation i observes the field
    /// of seed S + i.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Only the N FPUs nearest the field centre (default: the whole generated grid).
    #[arg(long, value_parser = fps_app::bounds::parse_fpus)]
    pub fpus: Option<usize>,
    /// Density of the generated fields (targets per arcmin², 0 < D ≤ 100).
    #[arg(long, default_value_t = 5.0, allow_negative_numbers = true, value_parser = fps_app::bounds::parse_density)]
    pub density: f64,
    /// Planner: scrooge or dnf.
    #[arg(long, default_value_t = Planner::Scrooge)]
    pub planner: Planner,
    /// Status database directory, used by every observation (default: a fresh
    /// temporary one). An existing database is recalled as at any start.
    #[arg(long)]
    pub db: Option<PathBuf>,
    /// Health-log entries kept per FPU in the status database. Each observation adds
    /// one (its datum), so the database grows until the log is full, then levels off.
    #[arg(long, default_value_t = controller::db::HEALTH_KEEP, value_parser = fps_app::bounds::parse_keep)]
    pub health_keep: usize,
    /// Write every observation's figures and the summary as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// What `--json` writes.
#[derive(Debug, Serialize)]
struct Report<'a> {
    layout: &'a str,
    fpus: usize,
    seed: u64,
    density: f64,
    health_keep: usize,
    observations: &'a [Figures],
    summary: &'a Summary,
}

/// The soak's grid: the generated one, or its `fpus` central FPUs.
fn instrument(fpus: Option<usize>) -> Result<Arc<Instrument>, String> {
    let inst = Instrument::load(None)?;
    Ok(Arc::new(match fpus {
        Some(n) => Instrument::of(inst.layout.patch(n).map_err(|e| format!("--fpus {e}"))?)?,
        None => inst,
    }))
}

/// Runs the soak (inside a paused tokio runtime: [`observe::virtual_runtime`]), handing
/// each observation's figures to `each` as soon as they are taken.
pub async fn run(
    args: &Args,
    inst: &Arc<Instrument>,
    mut each: impl FnMut(&Figures),
) -> Result<Vec<Figures>, String> {
    let options = ObserveOptions {
        planner: args.planner,
        seed: args.seed,
        db: args.db.clone(),
        health_keep: args.health_keep,
        ..ObserveOptions::default()
    };
    // Every field is checked before the first moves: one no FPU can take would stop
    // the soak half-way.
    last_seed(args)?;
    let fields: Vec<(u64, focal_plane::targets::TargetSet)> = (0..args.observations)
        .map(|i| {
            let seed = args.seed + i as u64;
            let set = inst.targets(None, args.density, seed)?;
            observe::nothing_to_move(inst, &set)
                .map_err(|e| format!("field of seed {seed}: {e}"))?;
            Ok((seed, set))
        })
        .collect::<Result<_, String>>()?;
    let mut session = Session::open(inst, &options)
        .await
        .map_err(|e| e.to_string())?;
    let mut out = Vec::with_capacity(fields.len());
    for (i, (seed, set)) in fields.iter().enumerate() {
        let wall = Instant::now();
        let cpu = crate::soak::process::cpu_s();
        let contacts = session.contacts().unwrap_or(0);
        let cycle = session
            .observe(fps_app::observe::Arrival::Targets(set), &options, *seed)
            .await
            .map_err(|e| format!("observation {} (seed {seed}): {e}", i + 1))?;
        let wall_s = wall.elapsed().as_secs_f64();
        let cpu_s = cpu.zip(crate::soak::process::cpu_s()).map(|(a, b)| b - a);
        let memory = crate::soak::process::resident();
        let (db_file_bytes, db_used_bytes) = figures::database_size(&session.db_dir);
        let c = &session.c;
        let pages = c.db.pages().ok();
        let health_entries = match c.serials.first() {
            Some(s) => c.db.health_log(s).map_err(|e| e.to_string())?.len(),
            None => 0,
        };
        let p = &cycle.phases;
        let f = Figures {
            index: i + 1,
            seed: *seed,
            wall_s,
            cpu_s,
            virtual_s: p.datum + p.upload + p.execute + p.reverse,
            rss_kb: memory.map(|m| m.rss_kb),
            hwm_kb: memory.map(|m| m.hwm_kb),
            rss_file_kb: memory.and_then(|m| m.file_kb),
            db_file_bytes,
            db_used_bytes,
            db_records_bytes: pages.map(|p| p.records * p.page_size),
            db_health_bytes: pages.map(|p| p.health * p.page_size),
            health_entries,
            targets: set.targets.len(),
            planned: cycle.problem.assigned(),
            reached: cycle.plan.reached(),
            on_target: cycle.metrology.as_ref().map_or(0, |m| m.on_target),
            contacts: session.contacts().unwrap_or(0) - contacts,
            back_at_datum: cycle.back_at_datum,
        };
        each(&f);
        out.push(f);
    }
    session.close(&options).await.map_err(|e| e.to_string())?;
    Ok(out)
}

/// The seed of the last observation (observation i has seed S + i): past `u64::MAX` is
/// an error naming the options, never a wrap to seed 0.
fn last_seed(args: &Args) -> Result<u64, String> {
    args.seed
        .checked_add(args.observations.saturating_sub(1) as u64)
        .ok_or_else(|| {
            format!(
                "--seed {} with --observations {}: the last observation's seed would pass {}; give a smaller --seed",
                args.seed,
                args.observations,
                u64::MAX
            )
        })
}

/// `fps soak`: the soak, a line per observation, the summary; exit status 1 on contacts
/// or when CPU time, memory, the database or the on-target share did not stay flat.
pub fn main(args: Args) -> Result<(), String> {
    if let Some(p) = &args.json {
        fps_app::report::outputs::check_file(p, "--json")?;
    }
    if let Some(d) = &args.db
        && let Some(note) = fps_app::report::outputs::check_db(d, "--db", true)?
    {
        eprintln!("fps: {note}");
    }
    let last = last_seed(&args)?;
    let inst = instrument(args.fpus)?;
    println!(
        "soak: {} observations of {} FPUs ({}), fields of seeds {}..={}, density {}, one status database{}",
        args.observations,
        inst.layout.units.len(),
        inst.layout.source,
        args.seed,
        last,
        args.density,
        args.db
            .as_ref()
            .map_or(" (temporary)".into(), |d| format!(" in {}", d.display()))
    );
    let runtime = observe::virtual_runtime().map_err(|e| e.to_string())?;
    let figures = runtime.block_on(run(&args, &inst, |f| {
        println!("{}", f.line(args.health_keep))
    }))?;
    let summary = summary::summarise(&figures, args.health_keep);
    for line in summary.lines() {
        println!("{line}");
    }
    if let Some(p) = &args.json {
        let report = Report {
            layout: &inst.layout.source,
            fpus: inst.layout.units.len(),
            seed: args.seed,
            density: args.density,
            health_keep: args.health_keep,
            observations: &figures,
            summary: &summary,
        };
        let text = serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?;
        fps_app::report::outputs::write(p, &text)?;
        println!("wrote {}", p.display());
    }
    let contacts: usize = figures.iter().map(|f| f.contacts).sum();
    if contacts > 0 {
        return Err(format!("{contacts} contacts in the simulated world"));
    }
    if summary.failed() {
        return Err("a figure that must stay flat did not (the verdicts above)".into());
    }
    Ok(())
}
