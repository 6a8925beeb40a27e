//! The simulated metrology camera on the network: every exposure measures the true fibre
//! and beta-arm target of each FPU (the world's arm angles, hidden offsets and lost
//! steps included) with the camera's seeded noise, in the protocol of
//! [`focal_plane::metrology::wire`]. It listens next to the gateways so that a
//! controller recovers a simulated grid the way it would a real one.
//!
//! Any number of clients may connect (the camera only looks). A malformed request gets
//! an `ERR` line and never stops the server.

use std::net::IpAddr;
use std::sync::{Arc, Mutex};

use focal_plane::metrology::{Sighting, wire};
use tokio::io::{AsyncBufRead, AsyncBufReadExt, AsyncRead, AsyncWrite, AsyncWriteExt, BufReader};
use tokio::net::TcpListener;

use crate::backend::Backend;

/// The camera's repeatability (mm): MOONS measures fibres to ~12 µm.
pub const SIGMA_MM: f64 = 0.012;

/// The camera's port when none is given: the one after the last gateway's
/// (`base_port + gateways`, 4703 on the default grid), or ephemeral with base 0.
pub fn default_port(base_port: u16, gateways: usize) -> Result<u16, String> {
    if base_port == 0 {
        return Ok(0);
    }
    u16::try_from(usize::from(base_port) + gateways).map_err(|_| {
        format!(
            "port {base_port}: the metrology camera would listen on {}, past 65535; give --metrology-port",
            usize::from(base_port) + gateways
        )
    })
}

/// Binds the camera's listener, naming the port if it fails.
pub async fn bind(bind: IpAddr, port: u16) -> Result<TcpListener, String> {
    TcpListener::bind((bind, port))
        .await
        .map_err(|e| format!("{bind}:{port} (metrology camera): {e}"))
}

/// Serves the camera of `grid` (`fpus` FPUs) on `listener` for ever.
pub async fn serve<B: Backend + Send + 'static>(
    grid: Arc<Mutex<B>>,
    fpus: usize,
    listener: TcpListener,
    sigma_mm: f64,
) {
    loop {
        let Ok((stream, peer)) = listener.accept().await else {
            continue;
        };
        tracing::info!(%peer, "metrology client connected");
        let grid = grid.clone();
        tokio::spawn(async move {
            connection(&grid, fpus, stream, sigma_mm).await;
            tracing::info!(%peer, "metrology client disconnected");
        });
    }
}

/// One client: the greeting, then one reply per request until it quits or closes.
pub async fn connection<B: Backend, S: AsyncRead + AsyncWrite>(
    grid: &Mutex<B>,
    fpus: usize,
    stream: S,
    sigma_mm: f64,
) {
    let (read, mut write) = tokio::io::split(stream);
    let mut read = BufReader::new(read);
    if write
        .write_all(wire::greeting(fpus).as_bytes())
        .await
        .is_err()
    {
        return;
    }
    loop {
        let line = match read_line(&mut read, wire::MAX_LINE).await {
            Ok(Some(line)) => line,
            Ok(None) => return,
            Err(Overlong(n)) => {
                let why = format!(
                    "request longer than {} bytes (at least {n}): closing",
                    wire::MAX_LINE
                );
                let _ = write.write_all(wire::error_line(&why).as_bytes()).await;
                return;
            }
        };
        let reply = match wire::parse_request(&line) {
            Ok(wire::Request::Quit) => return,
            Ok(wire::Request::Measure) => exposure(grid, sigma_mm),
            Err(why) => wire::error_line(&why),
        };
        if write.write_all(reply.as_bytes()).await.is_err() {
            return;
        }
    }
}

/// One exposure as its reply.
fn exposure<B: Backend>(grid: &Mutex<B>, sigma_mm: f64) -> String {
    let measured = match grid.lock() {
        Ok(mut g) => g.metrology(sigma_mm),
        Err(_) => Err("the simulator stopped".to_string()),
    };
    match measured {
        Ok(points) => {
            let seen: Vec<Option<Sighting>> = points
                .into_iter()
                .map(|[fibre, target]| {
                    Some(Sighting {
                        fibre,
                        target: Some(target),
                    })
                })
                .collect();
            wire::encode_measurement(&seen)
        }
        Err(why) => wire::error_line(&why),
    }
}

/// A request line longer than allowed (bytes read so far).
struct Overlong(usize);

/// Reads one line without its newline (`None` at the end of the stream); a line longer
/// than `max` is an error before it is all read, so a client cannot make the server
/// buffer without bound.
async fn read_line<R: AsyncBufRead + Unpin>(
    read: &mut R,
    max: usize,
) -> Result<Option<Vec<u8>>, Overlong> {
    let mut line = Vec::new();
    loop {
        let buf = match read.fill_buf().await {
            Ok(b) => b,
            Err(_) => return Ok(None),
        };
        if buf.is_empty() {
            return Ok((!line.is_empty()).then_some(line));
        }
        let (take, done) = match buf.iter().position(|&b| b == b'\n') {
            Some(i) => (i, true),
            None => (buf.len(), false),
        };
        line.extend_from_slice(&buf[..take]);
        read.consume(take + usize::from(done));
        if line.len() > max {
            return Err(Overlong(line.len()));
        }
        if done {
            return Ok(Some(line));
        }
    }
}
