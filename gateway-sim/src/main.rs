//! `gateway-sim`: the simulated grid as a server for external clients (the MOONS grid
//! driver, or our controller), in real time.

use std::net::IpAddr;
use std::path::PathBuf;

use clap::Parser;
use focal_plane::layout::Layout;
use gateway_sim::{Grid, GridConfig, server};

/// Simulated MOONS fibre positioner hardware: EtherCAN gateways on TCP, CAN buses, and an
/// FPU running the real firmware for every positioner of the layout.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Args {
    /// ESO PAF layout file (default: the built-in MOONS-like grid).
    #[arg(long)]
    layout: Option<PathBuf>,
    /// Simulate only the N positioners nearest the field centre.
    #[arg(long)]
    fpus: Option<usize>,
    /// Address to listen on (loopback by default).
    #[arg(long, default_value = "127.0.0.1")]
    bind: IpAddr,
    /// TCP port of gateway 0; gateway g listens on PORT + g (0: ephemeral ports).
    #[arg(long, default_value_t = 4700)]
    port: u16,
    /// Seed of every random draw (gateway jitter, metrology noise).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// CAN backend: only the in-process bus model is built so far.
    #[arg(long, default_value = "in-process", value_parser = ["in-process"])]
    backend: String,
    /// Fault script to play against the grid (see `gateway_sim::parse_script`).
    #[arg(long)]
    faults: Option<PathBuf>,
    /// Log level (error, warn, info, debug, trace).
    #[arg(long, default_value = "info")]
    log_level: tracing::Level,
}

#[tokio::main(flavor = "current_thread")]
async fn main() {
    let args = Args::parse();
    tracing_subscriber::fmt()
        .with_max_level(args.log_level)
        .with_target(false)
        .init();
    let layout = match &args.layout {
        Some(p) => match Layout::read(p) {
            Ok(l) => l,
            Err(e) => {
                eprintln!("gateway-sim: {e}");
                std::process::exit(2);
            }
        },
        None => focal_plane::grid::moons_like(),
    };
    let layout = match args.fpus {
        Some(n) => layout.central(n),
        None => layout,
    };
    let config = GridConfig {
        seed: args.seed,
        ..GridConfig::default()
    };
    let mut grid = match Grid::new(layout, config) {
        Ok(g) => g,
        Err(e) => {
            eprintln!("gateway-sim: {e}");
            std::process::exit(2);
        }
    };
    if let Some(path) = &args.faults {
        let script = std::fs::read_to_string(path)
            .map_err(|e| e.to_string())
            .and_then(|t| gateway_sim::parse_script(&t).map_err(|e| e.to_string()));
        match script {
            Ok(faults) => {
                println!(
                    "gateway-sim: {} faults scheduled from {}",
                    faults.len(),
                    path.display()
                );
                for (trigger, fault) in faults {
                    grid.schedule_fault(trigger, fault);
                }
            }
            Err(e) => {
                eprintln!("gateway-sim: {}: {e}", path.display());
                std::process::exit(2);
            }
        }
    }
    let listeners = match server::bind(&grid, args.bind, args.port).await {
        Ok(l) => l,
        Err(e) => {
            eprintln!(
                "gateway-sim: cannot listen on {}:{}: {e}",
                args.bind, args.port
            );
            std::process::exit(2);
        }
    };
    println!(
        "gateway-sim: {} FPUs of {} on {} gateways",
        grid.nodes.len(),
        grid.layout.source,
        grid.gateways.len()
    );
    for (g, l) in listeners.iter().enumerate() {
        if let Ok(a) = l.local_addr() {
            println!("gateway {g} listening on {a}");
        }
    }
    let (_stop_tx, stop_rx) = tokio::sync::oneshot::channel();
    let stop = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    tokio::select! {
        _ = server::serve(grid, listeners, stop_rx) => {}
        _ = stop => println!("gateway-sim: stopped"),
    }
}
