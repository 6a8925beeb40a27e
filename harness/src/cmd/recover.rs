//! `fps recover`: recovery from any state, on external gateways.

use fps_app::session::ops;

use super::common::{External, GridSize};

/// `fps recover`'s options.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub grid: External,
    /// Metrology camera, HOST:PORT (`fps sim` serves one on the port after its
    /// gateways'): every FPU is measured first. Needed when FPUs are UNKNOWN.
    #[arg(long, value_parser = fps_app::address::parse_gateway)]
    pub metrology: Option<std::net::SocketAddr>,
    /// Print what was done as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `fps recover`.
pub fn run(args: Args) -> Result<(), String> {
    let Args {
        grid,
        metrology,
        json,
    } = args;
    if let Some(note) = fps_app::report::outputs::check_db(&grid.db, "--db", true)? {
        eprintln!("fps: {note}");
    }
    let inst = grid.instrument()?;
    let r = grid
        .block_on(ops::recover(
            &inst,
            &grid.gateways,
            &grid.db(),
            metrology,
            &*crate::progress::bars(),
        ))
        .map_err(|e| GridSize::explain(e, inst.layout.units.len()))?;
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
