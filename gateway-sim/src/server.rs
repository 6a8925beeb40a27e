//! Serving the gateways: on TCP (real-time mode) or on any byte streams (in-memory pipes).
//!
//! One task owns the grid. Connection tasks hand it the bytes they read; every millisecond
//! it advances the simulation to tokio's clock and writes what each gateway produced back
//! to its connection. On TCP one client per gateway, as on the hardware: a second
//! connection is accepted and closed at once (and logged), so the client sees a clean
//! refusal. Under a paused tokio clock (`start_paused`) with in-memory streams the whole
//! exchange runs in virtual time: the clock jumps whenever every task waits.

use std::net::SocketAddr;
use std::time::Duration;

use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::mpsc;
use tokio::time::{Instant, MissedTickBehavior};

use crate::backend::Backend;

enum ToGrid {
    Connected {
        gateway: usize,
        out: mpsc::UnboundedSender<Vec<u8>>,
    },
    Bytes {
        gateway: usize,
        bytes: Vec<u8>,
    },
    Closed {
        gateway: usize,
    },
}

/// Where the gateways listen.
pub struct Listening {
    /// One address per gateway.
    pub addresses: Vec<SocketAddr>,
}

/// Binds one listener per gateway: `base_port + g` on `bind`, or ephemeral ports when
/// `base_port` is 0.
pub async fn bind(
    grid: &impl Backend,
    bind: std::net::IpAddr,
    base_port: u16,
) -> std::io::Result<Vec<TcpListener>> {
    let mut listeners = Vec::new();
    let gateways = grid.gateways();
    for g in 0..gateways {
        // Gateway g on base + g: a base too close to 65535 would wrap round to port 0
        // (ephemeral) and 1, so it is refused; errors name the port that failed.
        let port = if base_port == 0 {
            0
        } else {
            u16::try_from(usize::from(base_port) + g).map_err(|_| {
                std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    format!(
                        "port {base_port}: gateways 0..{gateways} need ports {base_port}..{}, past 65535; give a port of at most {}",
                        usize::from(base_port) + gateways - 1,
                        65536 - gateways
                    ),
                )
            })?
        };
        let listener = TcpListener::bind((bind, port)).await.map_err(|e| {
            std::io::Error::new(e.kind(), format!("{bind}:{port} (gateway {g}): {e}"))
        })?;
        listeners.push(listener);
    }
    Ok(listeners)
}

/// Serves the grid on the listeners until `stop` fires (or forever).
pub async fn serve<B: Backend>(
    grid: B,
    listeners: Vec<TcpListener>,
    stop: tokio::sync::oneshot::Receiver<()>,
) -> B {
    let (tx, rx) = mpsc::unbounded_channel::<ToGrid>();
    for (gateway, listener) in listeners.into_iter().enumerate() {
        tokio::spawn(accept_loop(gateway, listener, tx.clone()));
    }
    run(grid, rx, stop).await
}

/// Serves the grid on already connected byte streams, one per gateway in order (e.g. the
/// server ends of `tokio::io::duplex` pipes), until `stop` fires or every stream closed.
pub async fn serve_streams<B, S>(
    grid: B,
    streams: Vec<S>,
    stop: tokio::sync::oneshot::Receiver<()>,
) -> B
where
    B: Backend,
    S: AsyncRead + AsyncWrite + Send + 'static,
{
    let (tx, rx) = mpsc::unbounded_channel::<ToGrid>();
    for (gateway, stream) in streams.into_iter().enumerate().take(grid.gateways()) {
        tokio::spawn(connection(gateway, stream, tx.clone()));
    }
    drop(tx);
    run(grid, rx, stop).await
}

/// The grid's own task: bytes in, clock forward, bytes out.
async fn run<B: Backend>(
    mut grid: B,
    mut rx: mpsc::UnboundedReceiver<ToGrid>,
    mut stop: tokio::sync::oneshot::Receiver<()>,
) -> B {
    let mut clients: Vec<Option<mpsc::UnboundedSender<Vec<u8>>>> = vec![None; grid.gateways()];
    let start = Instant::now();
    let base = grid.now();
    let wall_ticks = |start: Instant| base + wall_ticks(start);
    let mut tick = tokio::time::interval(Duration::from_millis(1));
    tick.set_missed_tick_behavior(MissedTickBehavior::Skip);
    loop {
        tokio::select! {
            _ = &mut stop => break,
            msg = rx.recv() => match msg {
                Some(ToGrid::Connected { gateway, out }) => {
                    if clients[gateway].is_some() {
                        tracing::warn!(gateway, "second client refused");
                        continue;
                    }
                    tracing::info!(gateway, "client connected");
                    clients[gateway] = Some(out);
                }
                Some(ToGrid::Bytes { gateway, bytes }) => {
                    grid.catch_up(wall_ticks(start));
                    grid.client_send(gateway, &bytes);
                }
                Some(ToGrid::Closed { gateway }) => {
                    tracing::info!(gateway, "client disconnected");
                    clients[gateway] = None;
                }
                None => break,
            },
            _ = tick.tick() => {
                grid.catch_up(wall_ticks(start));
                for g in grid.take_disconnects() {
                    // Dropping the sender ends the writer; the reader side notices the
                    // closed socket.
                    if clients[g].take().is_some() {
                        tracing::warn!(gateway = g, "fault: client connection dropped");
                    }
                }
                for (g, client) in clients.iter().enumerate() {
                    let bytes = grid.client_take(g);
                    if let (Some(out), false) = (client, bytes.is_empty()) {
                        let _ = out.send(bytes);
                    }
                }
            }
        }
    }
    grid
}

fn wall_ticks(start: Instant) -> u64 {
    (start.elapsed().as_nanos() / 100) as u64
}

async fn accept_loop(gateway: usize, listener: TcpListener, tx: mpsc::UnboundedSender<ToGrid>) {
    let busy = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    loop {
        let Ok((stream, peer)) = listener.accept().await else {
            continue;
        };
        if busy.swap(true, std::sync::atomic::Ordering::SeqCst) {
            tracing::warn!(gateway, %peer, "refusing a second client: one client per gateway");
            drop(stream);
            continue;
        }
        let _ = stream.set_nodelay(true);
        let stream: TcpStream = stream;
        let tx = tx.clone();
        let busy = busy.clone();
        tokio::spawn(async move {
            connection(gateway, stream, tx).await;
            busy.store(false, std::sync::atomic::Ordering::SeqCst);
        });
    }
}

/// One client connection: what it sends goes to the grid, what the grid sends back is
/// written to it. When the grid drops its sender (a TCP-disconnect fault) the whole
/// connection ends, so the client sees the stream close.
async fn connection<S: AsyncRead + AsyncWrite>(
    gateway: usize,
    stream: S,
    tx: mpsc::UnboundedSender<ToGrid>,
) {
    let (mut read, mut write) = tokio::io::split(stream);
    let (out_tx, mut out_rx) = mpsc::unbounded_channel::<Vec<u8>>();
    if tx
        .send(ToGrid::Connected {
            gateway,
            out: out_tx,
        })
        .is_err()
    {
        return;
    }
    let mut buf = [0u8; 4096];
    loop {
        tokio::select! {
            got = read.read(&mut buf) => match got {
                Ok(0) | Err(_) => break,
                Ok(n) => {
                    let bytes = buf[..n].to_vec();
                    if tx.send(ToGrid::Bytes { gateway, bytes }).is_err() {
                        break;
                    }
                }
            },
            out = out_rx.recv() => match out {
                Some(bytes) => {
                    if write.write_all(&bytes).await.is_err() {
                        break;
                    }
                }
                None => break,
            },
        }
    }
    let _ = write.shutdown().await;
    let _ = tx.send(ToGrid::Closed { gateway });
}

/// The simulator behind in-memory pipes: the client ends (one per gateway, for the
/// controller) and the task serving the grid on the other ends until `stop` fires. Under
/// a paused tokio clock this runs in virtual time.
pub fn in_memory<B: Backend + Send + 'static>(
    grid: B,
    stop: tokio::sync::oneshot::Receiver<()>,
) -> (Vec<tokio::io::DuplexStream>, tokio::task::JoinHandle<B>) {
    let (clients, servers): (Vec<_>, Vec<_>) = (0..grid.gateways())
        .map(|_| tokio::io::duplex(1 << 16))
        .unzip();
    (clients, tokio::spawn(serve_streams(grid, servers, stop)))
}
