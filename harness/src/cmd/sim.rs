//! `fps sim`: the simulated grid served to external clients in real time.

/// `fps sim`'s options.
#[derive(clap::Args)]
// Not the group id `Args`: the simulator's flattened options already take it.
#[group(id = "fps_sim")]
pub struct Args {
    #[command(flatten)]
    pub args: gateway_sim::cli::Args,
    /// Serve a live view of the simulated grid in the browser at ADDR (HOST:PORT, or a
    /// bare PORT on 127.0.0.1): every FPU's true arm positions and state, bus load,
    /// commands, error replies and faults as clients drive it.
    #[arg(long, value_name = "ADDR", value_parser = fps_app::address::parse_web)]
    pub web: Option<std::net::SocketAddr>,
}

/// Runs `fps sim`.
pub fn run(args: Args) -> Result<(), String> {
    let Args { args, web } = args;
    gateway_sim::cli::init_logging(args.log_level);
    let web = web
        .map(|a| crate::web::Web::start(a, false))
        .transpose()?
        .map(std::sync::Arc::new);
    let watch = web.clone().map(|w| -> gateway_sim::cli::OnGrid {
        Box::new(move |grid| {
            w.attach(grid, "fps sim");
            println!("live view at {}", w.url());
        })
    });
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| e.to_string())?
        .block_on(gateway_sim::cli::run_watched(args, watch))
}
