//! Captures on external gateways: the controller's TCP streams, read as the CAN frames
//! they carry.
//!
//! On real hardware (or an `fps sim` in another process) the buses are out of reach, but
//! every frame the gateway puts on a bus was sent to it on its TCP stream, and every
//! frame it heard comes back on it. So `--capture` / `--candump` on `fps observe
//! --gateways`, `fps fpu` and `fps conformance` decode the EtherCAN framing of both
//! directions (frames for the buses as "from the gateway", the rest as "from an FPU"),
//! stamped with the wall clock when this process saw them; with `--capture-tcp` the
//! messages themselves too. Pseudo-addresses (DELY, SYNC)
//! carry no CAN frame and are not captured; a SYNC-triggered EXECUTE shows only through
//! the FPUs' replies.

use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};

use controller::driver::{Driver, DriverConfig, DriverError, GridDriver};
use focal_plane::canmap::BUSES_PER_GATEWAY;
use fpu_firmware::ethercan::Decoder;
use fpu_firmware::wire::CanFrame;
use gateway_sim::capture::{CaptureArgs, Captured, Direction, Fate, FrameSink, GatewayMessage};
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::TcpStream;

type Shared = Arc<Mutex<Box<dyn FrameSink>>>;

/// The capture of a tapped connection (nothing when none was asked for).
#[derive(Default)]
pub struct Tap {
    sink: Option<Shared>,
    describe: String,
}

impl Tap {
    /// Writes the capture files out.
    pub fn finish(&self) -> Result<(), String> {
        match &self.sink {
            Some(s) => s
                .lock()
                .expect("capture lock")
                .finish()
                .map_err(|e| format!("capture {}: {e}", self.describe)),
            None => Ok(()),
        }
    }
}

/// A stream to gateway `gateway` whose traffic goes to the capture too.
pub struct Tapped<S> {
    inner: S,
    gateway: usize,
    sink: Shared,
    to_gateway: Decoder,
    from_gateway: Decoder,
}

/// Wall-clock time in simulator ticks (100 ns) since the Unix epoch.
fn now_ticks() -> u64 {
    gateway_sim::capture::wall_epoch_ns() / 100
}

impl<S> Tapped<S> {
    fn feed(&mut self, bytes: &[u8], outgoing: bool) {
        let at = now_ticks();
        let mut sink = self.sink.lock().expect("capture lock");
        let decoder = if outgoing {
            &mut self.to_gateway
        } else {
            &mut self.from_gateway
        };
        for &b in bytes {
            let Some(raw) = decoder.push(b) else {
                continue;
            };
            if sink.wants_gateway_messages() {
                sink.gateway_message(&GatewayMessage {
                    at,
                    gateway: self.gateway,
                    to_gateway: outgoing,
                    raw: raw.to_vec(),
                });
            }
            // Raw message: bus, CAN id (LE), payload; only real buses carry CAN frames.
            if raw.len() < 3 || raw[0] as usize >= BUSES_PER_GATEWAY {
                continue;
            }
            let id = u16::from_le_bytes([raw[1], raw[2]]);
            let Some(frame) = CanFrame::from_parts(id, &raw[3..]) else {
                continue;
            };
            sink.frame(&Captured {
                at,
                bus: self.gateway * BUSES_PER_GATEWAY + raw[0] as usize,
                frame,
                from: if outgoing {
                    Direction::FromGateway
                } else {
                    Direction::FromFpu
                },
                fate: Fate::Delivered,
            });
        }
    }
}

impl<S: AsyncRead + Unpin> AsyncRead for Tapped<S> {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<std::io::Result<()>> {
        let before = buf.filled().len();
        let r = Pin::new(&mut self.inner).poll_read(cx, buf);
        if let Poll::Ready(Ok(())) = r {
            let new = buf.filled()[before..].to_vec();
            self.feed(&new, false);
        }
        r
    }
}

impl<S: AsyncWrite + Unpin> AsyncWrite for Tapped<S> {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<std::io::Result<usize>> {
        let r = Pin::new(&mut self.inner).poll_write(cx, buf);
        if let Poll::Ready(Ok(n)) = r {
            self.feed(&buf[..n], true);
        }
        r
    }
    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.inner).poll_flush(cx)
    }
    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }
}

/// Connects like [`GridDriver::connect_tcp`], with the streams tapped when `capture` asks
/// for files.
pub async fn connect_tcp(
    addresses: &[SocketAddr],
    config: DriverConfig,
    capture: &CaptureArgs,
) -> Result<(GridDriver, Tap), String> {
    if !capture.wanted() {
        let d = GridDriver::connect_tcp(addresses, config)
            .await
            .map_err(|e| e.to_string())?;
        return Ok((d, Tap::default()));
    }
    let need = Driver::new(config).gateways();
    if addresses.len() < need {
        return Err(DriverError::InsufficientGateways {
            need,
            given: addresses.len(),
        }
        .to_string());
    }
    // Timestamps are wall-clock ticks already: no epoch to add.
    let sink: Shared = Arc::new(Mutex::new(
        capture
            .open(need * BUSES_PER_GATEWAY, 0)?
            .expect("a capture was asked for"),
    ));
    let mut streams = Vec::new();
    for (gateway, addr) in addresses.iter().enumerate().take(need) {
        let stream = TcpStream::connect(addr).await.map_err(|e| {
            DriverError::NoConnection {
                gateway,
                reason: format!("{addr}: {e}"),
            }
            .to_string()
        })?;
        let _ = stream.set_nodelay(true);
        streams.push(Tapped {
            inner: stream,
            gateway,
            sink: sink.clone(),
            to_gateway: Decoder::new(),
            from_gateway: Decoder::new(),
        });
    }
    let d = GridDriver::over(streams, config)
        .await
        .map_err(|e| e.to_string())?;
    Ok((
        d,
        Tap {
            sink: Some(sink),
            describe: capture.describe(),
        },
    ))
}
