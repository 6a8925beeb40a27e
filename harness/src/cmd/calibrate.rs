//! `fps calibrate`: a calibration move of every FPU by the same angles, on external gateways.

use fps_app::session::ops;

use super::common::{External, GridSize};

/// `fps calibrate`'s options.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub grid: External,
    /// Alpha turn (degrees, −360..=360).
    #[arg(long, allow_negative_numbers = true, value_parser = fps_app::bounds::parse_turn_deg)]
    pub alpha_deg: f64,
    /// Beta turn (degrees, −360..=360).
    #[arg(long, allow_negative_numbers = true, value_parser = fps_app::bounds::parse_turn_deg)]
    pub beta_deg: f64,
    /// Take the counts of FPUs the database does not know as true.
    #[arg(long)]
    pub adopt_counts: bool,
    /// Metrology camera (HOST:PORT): measure every FPU first (UNKNOWN ones restored).
    #[arg(long, value_parser = fps_app::address::parse_gateway)]
    pub metrology: Option<std::net::SocketAddr>,
}

/// Runs `fps calibrate`.
pub fn run(args: Args) -> Result<(), String> {
    let Args {
        grid,
        alpha_deg,
        beta_deg,
        adopt_counts,
        metrology,
    } = args;
    if let Some(note) = fps_app::report::outputs::check_db(&grid.db, "--db", true)? {
        eprintln!("fps: {note}");
    }
    let inst = grid.instrument()?;
    let delta = focal_plane::kinematics::turn_steps(alpha_deg, beta_deg);
    let at = grid
        .block_on(ops::calibrate(
            &inst,
            &grid.gateways,
            &grid.db(),
            adopt_counts,
            delta,
            metrology,
            &*crate::progress::bars(),
        ))
        .map_err(|e| GridSize::explain(e, inst.layout.units.len()))?;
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
