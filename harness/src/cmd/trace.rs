//! `fps trace`: CAN traces decoded as one timeline, optionally converted to pcapng.

use std::path::PathBuf;

/// `fps trace`'s options.
#[derive(clap::Args)]
pub struct Args {
    /// Trace files (several are merged by time: e.g. a driver's TX and RX logs).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Only frames to or from this driver FPU id (and broadcasts on its bus).
    #[arg(long)]
    pub fpu: Option<usize>,
    /// Only this command or message (CONFIG_MOTION, ping_fpu, finished-motion, …).
    #[arg(long, value_parser = crate::trace::parse_command)]
    pub command: Option<u8>,
    /// From this time: seconds since the first frame, or a Unix time (≥ 10⁹ s).
    #[arg(long, value_parser = fps_app::bounds::parse_seconds)]
    pub from: Option<f64>,
    /// Up to this time (same).
    #[arg(long, value_parser = fps_app::bounds::parse_seconds)]
    pub to: Option<f64>,
    /// FPUs of the grid, for the gateway of TX lines (default: what the driver's
    /// control log states, else the generated MOONS-like grid's).
    #[arg(long, value_parser = fps_app::bounds::parse_fpus)]
    pub fpus: Option<usize>,
    /// Write the CAN frames (all of them, unfiltered) to this pcapng file instead of
    /// printing the timeline (which is then printed only if a filter, `--fpu`,
    /// `--command`, `--from` or `--to`, asks for part of it).
    #[arg(long, value_name = "OUT.pcapng")]
    pub to_pcapng: Option<PathBuf>,
}

/// Runs `fps trace`.
pub fn run(args: Args) -> Result<(), String> {
    let Args {
        files,
        fpu,
        command,
        from,
        to,
        fpus,
        to_pcapng,
    } = args;
    let mut entries = Vec::new();
    let mut stated = None;
    for (i, f) in files.iter().enumerate() {
        let r = crate::trace::sources::read(f, i)?;
        stated = stated.or(r.fpus);
        entries.extend(r.entries);
    }
    if entries.is_empty() {
        return Err(format!(
            "no CAN frames or gateway messages in {}",
            files
                .iter()
                .map(|f| f.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    entries.sort_by_key(|e| e.ns);
    let n = fpus
        .or(stated)
        .unwrap_or_else(|| focal_plane::grid::moons_like().units.len());
    crate::trace::gateways::resolve(&mut entries, n);
    let filtered = fpu.is_some() || command.is_some() || from.is_some() || to.is_some();
    let filter = crate::trace::Filter {
        fpu,
        command,
        from,
        to,
    };
    if let Some(out) = to_pcapng {
        let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
        let file = std::fs::File::create(&out).map_err(|e| format!("{}: {e}", out.display()))?;
        let k = crate::trace::to_pcapng::write(std::io::BufWriter::new(file), &entries, &names)
            .map_err(|e| format!("{}: {e}", out.display()))?;
        println!("wrote {} ({k} CAN frames)", out.display());
        if !filtered {
            return Ok(());
        }
    }
    // A reader that stops early (`| head`) ends the timeline, not the program.
    use std::io::Write;
    let mut stdout = std::io::BufWriter::new(std::io::stdout().lock());
    let lines = crate::trace::timeline(&entries, &filter);
    if lines.is_empty() {
        // (Not an error: the files held frames, the filter kept none; but not silent.)
        eprintln!(
            "fps trace: none of the {} entries read passes the filter",
            entries.len()
        );
    }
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
