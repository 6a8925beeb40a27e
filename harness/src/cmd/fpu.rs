//! `fps fpu`: one command to one FPU (or a broadcast to a bus), every reply decoded.

use std::path::PathBuf;

use super::common::Gateway;

/// `fps fpu`'s options.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub grid: Gateway,
    /// Driver id of the FPU.
    #[arg(long, conflicts_with = "broadcast")]
    pub fpu: Option<usize>,
    /// Broadcast to GATEWAY:BUS instead (buses 0..4 of each gateway: 15 buses behind
    /// the 3 gateways of the default grid).
    #[arg(long, value_parser = parse_bus)]
    pub broadcast: Option<(usize, u8)>,
    /// Status database: before the command is sent, the FPU's serial number is
    /// checked against where the database last saw it (gateways given in another
    /// order answer as "FPU N" from another FPU). Without it only a cheap check runs:
    /// each gateway must answer with the number of FPUs the layout puts there (the
    /// MOONS grid: 380, 380, 302), which cannot tell gateways of the same population
    /// apart (0 and 1 swapped).
    #[arg(long, conflicts_with = "broadcast")]
    pub db: Option<PathBuf>,
    /// The command and its arguments.
    #[arg(required = true, num_args = 1.., allow_hyphen_values = true)]
    pub command: Vec<String>,
}

/// Runs `fps fpu`.
pub fn run(args: Args) -> Result<(), String> {
    let Args {
        grid,
        fpu,
        broadcast,
        db,
        command,
    } = args;
    let request = crate::fpu::parse(&command)?;
    // The serial check needs the database a controller kept: a fresh one would pass it.
    if let Some(d) = &db {
        fps_app::report::outputs::check_db(d, "--db", false)?;
    }
    let to = match (fpu, broadcast) {
        (Some(f), _) => crate::fpu::Target::Fpu(f),
        (_, Some((g, b))) => crate::fpu::Target::Bus(g, b),
        _ => return Err("give --fpu ID or --broadcast GATEWAY:BUS".into()),
    };
    let (rt, mut d, tap) = grid.connect()?;
    match (&db, fpu) {
        (Some(db), Some(f)) => {
            rt.block_on(crate::fpu::place::check(&mut d, f, db, &grid.gateways))?
        }
        _ => rt.block_on(crate::fpu::population::check(&mut d, &grid.gateways))?,
    }
    let sent = rt.block_on(crate::fpu::send(&mut d, to, request))?;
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

/// `GATEWAY:BUS`, buses 0..4.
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
