//! The driver on byte streams: one connection per gateway (TCP for real gateways, an
//! in-memory pipe for the simulator in virtual time), reader tasks feeding the core, and
//! waiting on the core's pending commands against tokio's clock.

use std::net::SocketAddr;
use std::time::Duration;

use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio::sync::mpsc;
use tokio::time::Instant;

use super::core::{Driver, DriverConfig, Event};
use super::error::DriverError;
use planner::model::rules::Limits;

/// What a reader task hands the driver.
enum Incoming {
    Bytes(usize, Vec<u8>),
    Closed(usize),
}

/// How often the driver repeats an upload (spec §6.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UploadPolicy {
    /// Passes that re-send, from segment 0, the FPUs a confirmed round found wrong or
    /// silent (the MOONS driver: 10 restarts of everyone, then 5 repeats of the call).
    pub max_resend: u32,
}

impl Default for UploadPolicy {
    fn default() -> Self {
        UploadPolicy { max_resend: 15 }
    }
}

type Writer = Box<dyn AsyncWrite + Send + Unpin>;

/// How far the running operation is, for progress displays: `done` of `total` (segments
/// of an upload, FPUs whose motion or datum search finished).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Progress {
    /// The operation: "upload", "motion", "datum".
    pub what: &'static str,
    /// Done so far.
    pub done: u64,
    /// Of.
    pub total: u64,
}

/// A connected grid.
pub struct GridDriver {
    /// The core (mirrors, pending commands, framing).
    pub core: Driver,
    /// The motor rules waveforms are checked against before upload.
    pub limits: Limits,
    /// Resend and retry counts of uploads.
    pub upload: UploadPolicy,
    writers: Vec<Option<Writer>>,
    /// The reader tasks, one per gateway, ended when the driver is dropped.
    readers: Vec<tokio::task::AbortHandle>,
    incoming: mpsc::UnboundedReceiver<Incoming>,
    start: Instant,
    progress: tokio::sync::watch::Sender<Progress>,
    /// While waiting: the operation whose progress is the number of FPUs no longer
    /// waiting for a command of this code.
    tracking: Option<(&'static str, fpu_firmware::wire::Code, u64)>,
}

/// A driver dropped (its controller gone: stopped, or killed mid-operation) closes its
/// connections at once. Each reader task holds its connection's read half, so without
/// this a connection outlived its driver until its gateway next sent something — never,
/// for a gateway without power — and a successor's replies on the same gateways could go
/// to it instead (the in-process simulator drained them into the dead connection: every
/// FPU silent at a restart, even those still moving), or a gateway that takes one client
/// refused the successor.
impl Drop for GridDriver {
    fn drop(&mut self) {
        for reader in &self.readers {
            reader.abort();
        }
    }
}

impl GridDriver {
    /// Connects to every gateway over TCP (in the driver's gateway order) and sends the
    /// SYNC configuration.
    pub async fn connect_tcp(
        addresses: &[SocketAddr],
        config: DriverConfig,
    ) -> Result<GridDriver, DriverError> {
        let need = Driver::new(config).gateways();
        if addresses.len() < need {
            return Err(DriverError::InsufficientGateways {
                need,
                given: addresses.len(),
            });
        }
        let mut streams = Vec::new();
        for (gateway, addr) in addresses.iter().enumerate().take(need) {
            let stream = TcpStream::connect(addr)
                .await
                .map_err(|e| DriverError::NoConnection {
                    gateway,
                    reason: format!("{addr}: {e}"),
                })?;
            let _ = stream.set_nodelay(true);
            streams.push(stream);
        }
        GridDriver::over(streams, config).await
    }

    /// Drives the grid over connected byte streams, one per gateway in order.
    pub async fn over<S>(streams: Vec<S>, config: DriverConfig) -> Result<GridDriver, DriverError>
    where
        S: AsyncRead + AsyncWrite + Send + 'static,
    {
        let mut core = Driver::new(config);
        if streams.len() < core.gateways() {
            return Err(DriverError::InsufficientGateways {
                need: core.gateways(),
                given: streams.len(),
            });
        }
        let (tx, incoming) = mpsc::unbounded_channel();
        let mut writers: Vec<Option<Writer>> = Vec::new();
        let mut readers = Vec::new();
        for (gateway, stream) in streams.into_iter().enumerate().take(core.gateways()) {
            let (mut read, write) = tokio::io::split(stream);
            writers.push(Some(Box::new(write)));
            let tx = tx.clone();
            let reader = tokio::spawn(async move {
                let mut buf = vec![0u8; 8192];
                loop {
                    match read.read(&mut buf).await {
                        Ok(0) | Err(_) => {
                            let _ = tx.send(Incoming::Closed(gateway));
                            break;
                        }
                        Ok(n) => {
                            if tx
                                .send(Incoming::Bytes(gateway, buf[..n].to_vec()))
                                .is_err()
                            {
                                break;
                            }
                        }
                    }
                }
            });
            readers.push(reader.abort_handle());
        }
        core.connect();
        let mut d = GridDriver {
            core,
            limits: Limits::default(),
            upload: UploadPolicy::default(),
            writers,
            readers,
            incoming,
            start: Instant::now(),
            progress: tokio::sync::watch::Sender::new(Progress::default()),
            tracking: None,
        };
        d.flush().await?;
        Ok(d)
    }

    /// Progress of the running operation (a display reads it; nothing waits on it).
    pub fn progress(&self) -> tokio::sync::watch::Receiver<Progress> {
        self.progress.subscribe()
    }

    pub(super) fn report(&self, what: &'static str, done: u64, total: u64) {
        self.progress.send_replace(Progress { what, done, total });
    }

    /// Reports, while waiting, how many of `total` FPUs no longer wait for `code`.
    pub(super) fn track(
        &mut self,
        what: &'static str,
        code: fpu_firmware::wire::Code,
        total: usize,
    ) {
        self.tracking = Some((what, code, total as u64));
        self.report(what, 0, total as u64);
    }

    fn tick_progress(&self) {
        if let Some((what, code, total)) = self.tracking {
            let waiting = self.core.fpus.iter().filter(|m| m.is_pending(code)).count() as u64;
            let done = total.saturating_sub(waiting);
            if self.progress.borrow().done != done {
                self.report(what, done, total);
            }
        }
    }

    /// Milliseconds since the driver connected (tokio's clock: virtual when paused).
    pub fn now_ms(&self) -> u64 {
        self.start.elapsed().as_millis() as u64
    }

    /// Writes what the core queued.
    pub(super) async fn flush(&mut self) -> Result<(), DriverError> {
        for g in 0..self.writers.len() {
            let out = self.core.take_outgoing(g);
            if out.is_empty() {
                continue;
            }
            let Some(w) = self.writers[g].as_mut() else {
                return Err(lost(g, "connection closed"));
            };
            w.write_all(&out)
                .await
                .map_err(|e| lost(g, &e.to_string()))?;
            w.flush().await.map_err(|e| lost(g, &e.to_string()))?;
        }
        Ok(())
    }

    fn take(&mut self, msg: Incoming) -> Result<(), DriverError> {
        match msg {
            Incoming::Bytes(g, bytes) => {
                self.core.receive(g, &bytes);
                Ok(())
            }
            Incoming::Closed(g) => {
                self.writers[g] = None;
                Err(match self.core.not_a_gateway(g) {
                    Some(heard) => lost(
                        g,
                        &format!(
                            "the peer closed the connection after {heard}: it does not speak the EtherCAN gateway protocol — is this address a gateway? (`fps sim` prints its gateways')"
                        ),
                    ),
                    None => lost(g, "the gateway closed the connection"),
                })
            }
        }
    }

    /// Sends what is queued and processes replies until nothing is pending (expiring
    /// overdue commands on the way); then reports the FPUs whose commands timed out.
    pub async fn settle(&mut self) -> Result<(), DriverError> {
        self.core.events.clear();
        self.settle_keeping_events().await
    }

    /// As [`GridDriver::settle`], keeping the events gathered so far (the caller looks at
    /// every reply of a batch in `core.events`).
    pub async fn settle_events(&mut self) -> Result<(), DriverError> {
        self.settle_keeping_events().await
    }

    /// As [`GridDriver::settle`], keeping the events gathered so far.
    pub(super) async fn settle_keeping_events(&mut self) -> Result<(), DriverError> {
        self.settle_until(|_| false).await?;
        if let Some((what, _, total)) = self.tracking.take() {
            self.report(what, total, total);
        }
        let timed_out = self.timed_out();
        if !timed_out.is_empty() {
            return Err(DriverError::Timeout(timed_out));
        }
        let overflowed = self.overflowed();
        if !overflowed.is_empty() {
            return Err(DriverError::CanOverflow(overflowed));
        }
        Ok(())
    }

    /// Sends what is queued and processes replies until nothing is pending, or until
    /// `stop` says so of the core after a batch of replies: `Ok(true)` then, with
    /// commands still pending (the caller acts, then settles).
    pub(super) async fn settle_until(
        &mut self,
        mut stop: impl FnMut(&Driver) -> bool,
    ) -> Result<bool, DriverError> {
        loop {
            self.flush().await?;
            self.core.set_time(self.now_ms());
            self.core.expire();
            if self.core.idle() {
                return Ok(false);
            }
            if stop(&self.core) {
                return Ok(true);
            }
            let deadline = self.core.next_deadline_ms().unwrap_or(self.now_ms() + 1);
            let at = self.start + Duration::from_millis(deadline);
            tokio::select! {
                msg = self.incoming.recv() => match msg {
                    Some(m) => self.take(m)?,
                    None => return Err(lost(0, "every connection closed")),
                },
                _ = tokio::time::sleep_until(at) => {}
            }
            // Take whatever else has arrived before looking at the clock again.
            while let Ok(m) = self.incoming.try_recv() {
                self.take(m)?;
            }
            self.tick_progress();
        }
    }

    /// FPUs that warned of a CAN buffer overflow since the events were last cleared.
    pub(super) fn overflowed(&self) -> Vec<usize> {
        let mut v: Vec<usize> = self
            .core
            .events
            .iter()
            .filter_map(|e| match e {
                Event::Reply { fpu, reply }
                    if reply.message()
                        == Some(fpu_firmware::wire::MessageCode::WarnCanOverflow) =>
                {
                    Some(*fpu)
                }
                _ => None,
            })
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    }

    /// FPUs whose commands timed out since the events were last cleared.
    pub(super) fn timed_out(&self) -> Vec<usize> {
        let mut v: Vec<usize> = self
            .core
            .events
            .iter()
            .filter_map(|e| match e {
                Event::Timeout { fpu, .. } => Some(*fpu),
                _ => None,
            })
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    }

    /// Processes replies for `ms` of the driver's clock (pending commands keep their
    /// deadlines), e.g. to let a motion run before aborting it.
    pub async fn run_for(&mut self, ms: u64) -> Result<(), DriverError> {
        let until = self.start + Duration::from_millis(self.now_ms() + ms);
        loop {
            self.flush().await?;
            tokio::select! {
                msg = self.incoming.recv() => match msg {
                    Some(m) => self.take(m)?,
                    None => return Err(lost(0, "every connection closed")),
                },
                _ = tokio::time::sleep_until(until) => break,
            }
        }
        self.core.set_time(self.now_ms());
        self.core.expire();
        Ok(())
    }
}

fn lost(gateway: usize, reason: &str) -> DriverError {
    DriverError::NoConnection {
        gateway,
        reason: reason.to_string(),
    }
}

impl GridDriver {
    /// Sends the SYNC configuration again (a gateway that lost power forgot it).
    pub async fn configure_sync(&mut self) -> Result<(), DriverError> {
        self.core.connect();
        self.flush().await
    }
}
