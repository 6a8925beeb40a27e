//! `fps status`: the controller's view of a grid on external gateways.

use fps_app::session::ops;

use super::common::External;

/// `fps status`'s options.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub grid: External,
    /// Print JSON (everything, by driver id, as the controller holds it).
    #[arg(long)]
    pub json: bool,
    /// Also print every FPU's position (steps and degrees) and state.
    #[arg(long)]
    pub positions: bool,
}

/// Runs `fps status`.
pub fn run(args: Args) -> Result<(), String> {
    let Args {
        grid,
        json,
        positions,
    } = args;
    if let Some(note) = fps_app::report::outputs::check_db(&grid.db, "--db", true)? {
        eprintln!("fps: {note}");
    }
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
