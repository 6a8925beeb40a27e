//! `fps conformance`: the command × state conformance suite of spec §5.2 through the gateways.

use std::path::PathBuf;

use super::common::Gateway;

/// `fps conformance`'s options.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub grid: Gateway,
    /// FPUs to use (driver ids; default: the first 24).
    #[arg(long, value_delimiter = ',')]
    pub under: Vec<usize>,
    /// Write every cell as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Runs `fps conformance`.
pub fn run(args: Args) -> Result<(), String> {
    let Args { grid, under, json } = args;
    if let Some(p) = &json {
        fps_app::report::outputs::check_file(p, "--json")?;
    }
    let (rt, mut d, tap) = grid.connect()?;
    let fpus: Vec<usize> = if under.is_empty() {
        (0..d.core.fpus.len().min(24)).collect()
    } else {
        under
    };
    let cells = rt.block_on(crate::conformance::run(&mut d, &fpus))?;
    drop(d);
    tap.finish()?;
    print!("{}", crate::conformance::table(&cells));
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
