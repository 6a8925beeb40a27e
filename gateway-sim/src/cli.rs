//! The simulator's command line, shared by the `gateway-sim` binary and `fps sim`: the
//! simulated grid as a server for external clients (the MOONS grid driver, or our
//! controller), in real time.

use std::net::IpAddr;
use std::path::PathBuf;

use clap::Parser;
use focal_plane::layout::Layout;

use crate::{Backend, Grid, GridConfig, server};

/// Simulated MOONS fibre positioner hardware: EtherCAN gateways on TCP, CAN buses, and an
/// FPU running the real firmware for every positioner of the layout.
#[derive(Parser, Debug, Clone)]
#[command(version, about)]
pub struct Args {
    /// ESO PAF layout file (default: the built-in MOONS-like grid).
    #[arg(long)]
    pub layout: Option<PathBuf>,
    /// Simulate only the N positioners nearest the field centre.
    #[arg(long)]
    pub fpus: Option<usize>,
    /// Address to listen on (loopback by default).
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: IpAddr,
    /// TCP port of gateway 0; gateway g listens on PORT + g (0: ephemeral ports).
    #[arg(long, default_value_t = 4700)]
    pub port: u16,
    /// TCP port of the metrology camera (protocol: README, "The metrology camera";
    /// default: the port after the last gateway's, PORT + 3 on the default grid; 0
    /// with --port 0: ephemeral).
    #[arg(long)]
    pub metrology_port: Option<u16>,
    /// Seed of every random draw (gateway jitter, metrology noise).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// CAN backend: the in-process bus model (timing, arbitration), or Linux SocketCAN with
    /// the gateway and every FPU on real interfaces (see --interfaces).
    #[arg(long, default_value = "in-process", value_parser = ["in-process", "socketcan"])]
    pub backend: String,
    /// SocketCAN interfaces, one per bus in order (gateway 0 bus 0 first), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "vcan0")]
    pub interfaces: Vec<String>,
    /// Fault script to play against the grid: one fault per line, `at MS KIND ARGS` or
    /// `on CODE[+MS] KIND ARGS`, `#` comments. The format and every kind of fault are
    /// documented in the README, section "Fault scripts".
    #[arg(long)]
    pub faults: Option<PathBuf>,
    /// Log level (error, warn, info, debug, trace).
    #[arg(long, default_value = "info")]
    pub log_level: tracing::Level,
    /// Captures of every CAN frame (written out when the simulator stops with Ctrl-C).
    #[command(flatten)]
    pub capture: crate::capture::CaptureArgs,
}

/// Logs to standard error at `level`, in colour only on a terminal and when `NO_COLOR`
/// is unset (no-color.org): a log piped into a file or another program stays plain text.
pub fn init_logging(level: tracing::Level) {
    tracing_subscriber::fmt()
        .with_max_level(level)
        .with_target(false)
        .with_ansi(colour_wanted(
            std::io::IsTerminal::is_terminal(&std::io::stderr()),
            std::env::var_os("NO_COLOR").as_deref(),
        ))
        .with_writer(std::io::stderr)
        .init();
}

/// Whether to colour the log: on a terminal, unless `NO_COLOR` is set to anything
/// non-empty.
pub fn colour_wanted(terminal: bool, no_color: Option<&std::ffi::OsStr>) -> bool {
    terminal && no_color.is_none_or(|v| v.is_empty())
}

/// Something handed the in-process grid once it is built and its capture set, before it
/// is served: a live view that samples it while it runs.
pub type OnGrid = Box<dyn FnOnce(&std::sync::Arc<std::sync::Mutex<Grid>>)>;

/// Serves the grid `args` describe until Ctrl-C.
pub async fn run(args: Args) -> Result<(), String> {
    run_watched(args, None).await
}

/// [`run`], with `watch` given the in-process grid before serving starts (the SocketCAN
/// backend has no in-process grid to give: refused).
pub async fn run_watched(args: Args, watch: Option<OnGrid>) -> Result<(), String> {
    let layout = match &args.layout {
        // (A layout error starts with the file and line already.)
        Some(p) => Layout::read(p).map_err(|e| e.to_string())?,
        None => focal_plane::grid::moons_like(),
    };
    let layout = match args.fpus {
        Some(n) => layout.patch(n).map_err(|e| format!("--fpus {e}"))?,
        None => layout,
    };
    let config = GridConfig {
        seed: args.seed,
        ..GridConfig::default()
    };
    let faults = match &args.faults {
        None => Vec::new(),
        Some(path) => {
            let script = std::fs::read_to_string(path)
                .map_err(|e| e.to_string())
                .and_then(|t| {
                    let grid = crate::ScriptGrid::of(
                        &layout,
                        crate::grid::gateway_count(layout.units.len(), &config),
                    );
                    crate::parse_script_for(&t, &grid).map_err(|e| e.to_string())
                });
            match script {
                Ok(f) => {
                    println!(
                        "gateway-sim: {} faults scheduled from {}",
                        f.len(),
                        path.display()
                    );
                    f
                }
                Err(e) => return Err(format!("{}: {e}", path.display())),
            }
        }
    };
    if args.backend == "socketcan" {
        if watch.is_some() {
            return Err(
                "a live view needs the in-process backend (the SocketCAN one keeps its FPUs' state out of reach)".into(),
            );
        }
        #[cfg(target_os = "linux")]
        {
            let grid = crate::vcan::VcanGrid::new(&layout, config, &args.interfaces)
                .map_err(|e| e.to_string())?;
            return serve_grid(
                grid,
                &args,
                faults,
                layout.units.len(),
                &layout.source,
                |_| {},
            )
            .await;
        }
        #[cfg(not(target_os = "linux"))]
        return Err("the SocketCAN backend needs Linux".into());
    }
    let source = layout.source.clone();
    let n = layout.units.len();
    let grid = Grid::new(layout, config).map_err(|e| e.to_string())?;
    match watch {
        None => serve_grid(grid, &args, faults, n, &source, |_| {}).await,
        Some(watch) => {
            let shared = std::sync::Arc::new(std::sync::Mutex::new(grid));
            serve_grid(shared, &args, faults, n, &source, |g| watch(g)).await
        }
    }
}

async fn serve_grid<B: Backend + Send + 'static>(
    mut grid: B,
    args: &Args,
    faults: Vec<(crate::Trigger, crate::Fault)>,
    fpus: usize,
    source: &str,
    ready: impl FnOnce(&B),
) -> Result<(), String> {
    for (trigger, fault) in faults {
        grid.schedule_fault(trigger, fault);
    }
    // Real time: frames carry the wall clock (the grid's clock starts at 0 with serving).
    let epoch = crate::capture::wall_epoch_ns().saturating_sub(grid.now() * 100);
    if let Some(sink) = args.capture.open(grid.buses(), epoch)? {
        grid.set_capture(sink)?;
    }
    let listeners = server::bind(&grid, args.bind, args.port)
        .await
        .map_err(|e| format!("cannot listen on --port {}: {e}", args.port))?;
    let camera_port = match args.metrology_port {
        Some(p) => p,
        None => crate::camera::default_port(args.port, grid.gateways())?,
    };
    let camera = crate::camera::bind(args.bind, camera_port)
        .await
        .map_err(|e| format!("cannot listen on --metrology-port {camera_port}: {e}"))?;
    ready(&grid);
    println!(
        "gateway-sim: {fpus} FPUs of {source} on {} gateways, {} backend",
        grid.gateways(),
        args.backend
    );
    for (g, l) in listeners.iter().enumerate() {
        if let Ok(a) = l.local_addr() {
            println!("gateway {g} listening on {a}");
        }
    }
    if let Ok(a) = camera.local_addr() {
        println!("metrology camera listening on {a}");
    }
    // The camera looks at the grid the gateways drive: both share it.
    let grid = std::sync::Arc::new(std::sync::Mutex::new(grid));
    let looking = tokio::spawn(crate::camera::serve(
        grid.clone(),
        fpus,
        camera,
        crate::camera::SIGMA_MM,
    ));
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel();
    let serving = server::serve(grid, listeners, stop_rx);
    tokio::pin!(serving);
    let mut grid = tokio::select! {
        g = &mut serving => g,
        _ = tokio::signal::ctrl_c() => {
            println!("gateway-sim: stopped");
            let _ = stop_tx.send(());
            serving.await
        }
    };
    looking.abort();
    if let Some(mut sink) = grid.take_capture() {
        sink.finish()
            .map_err(|e| format!("capture {}: {e}", args.capture.describe()))?;
        println!("gateway-sim: capture written ({})", args.capture.describe());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::colour_wanted;

    #[test]
    fn colour_only_on_a_terminal_without_no_color() {
        assert!(colour_wanted(true, None));
        assert!(colour_wanted(true, Some("".as_ref())));
        assert!(!colour_wanted(true, Some("1".as_ref())));
        assert!(!colour_wanted(false, None));
    }
}
