//! `gateway-sim`: the simulated grid as a server for external clients (the MOONS grid
//! driver, or our controller), in real time.

use clap::Parser;
use gateway_sim::cli::{self, Args};

#[tokio::main(flavor = "current_thread")]
async fn main() {
    let args = Args::parse();
    cli::init_logging(args.log_level);
    if let Err(e) = cli::run(args).await {
        eprintln!("gateway-sim: {e}");
        std::process::exit(2);
    }
}
