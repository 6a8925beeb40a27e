//! Real-time mode: each gateway listens on TCP, virtual time follows the wall clock.
//!
//! One task owns the grid. Socket tasks hand it the bytes they read; every millisecond it
//! advances the simulation to the wall clock and writes what each gateway produced back to
//! its connection. One client per gateway, as on the hardware: a second connection is
//! accepted and closed at once (and logged), so the client sees a clean refusal.

use std::net::SocketAddr;
use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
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
    for g in 0..grid.gateways() {
        let port = if base_port == 0 {
            0
        } else {
            base_port + g as u16
        };
        listeners.push(TcpListener::bind((bind, port)).await?);
    }
    Ok(listeners)
}

/// Serves the grid on the listeners until `stop` fires (or forever).
pub async fn serve<B: Backend>(
    mut grid: B,
    listeners: Vec<TcpListener>,
    mut stop: tokio::sync::oneshot::Receiver<()>,
) -> B {
    let (tx, mut rx) = mpsc::unbounded_channel::<ToGrid>();
    for (gateway, listener) in listeners.into_iter().enumerate() {
        tokio::spawn(accept_loop(gateway, listener, tx.clone()));
    }
    let mut clients: Vec<Option<mpsc::UnboundedSender<Vec<u8>>>> = vec![None; grid.gateways()];
    let start = Instant::now();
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
        let tx = tx.clone();
        let busy = busy.clone();
        tokio::spawn(async move {
            connection(gateway, stream, tx).await;
            busy.store(false, std::sync::atomic::Ordering::SeqCst);
        });
    }
}

async fn connection(gateway: usize, stream: TcpStream, tx: mpsc::UnboundedSender<ToGrid>) {
    let (mut read, mut write) = stream.into_split();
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
    let writer = tokio::spawn(async move {
        while let Some(bytes) = out_rx.recv().await {
            if write.write_all(&bytes).await.is_err() {
                break;
            }
        }
    });
    let mut buf = [0u8; 4096];
    loop {
        match read.read(&mut buf).await {
            Ok(0) | Err(_) => break,
            Ok(n) => {
                if tx
                    .send(ToGrid::Bytes {
                        gateway,
                        bytes: buf[..n].to_vec(),
                    })
                    .is_err()
                {
                    break;
                }
            }
        }
    }
    let _ = tx.send(ToGrid::Closed { gateway });
    writer.abort();
}
