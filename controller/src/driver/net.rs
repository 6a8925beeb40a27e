//! The driver on TCP: one connection per gateway, the core fed by reader tasks, and the
//! high-level operations of spec §7.3 as async functions with typed errors (§7.5).

use std::net::SocketAddr;
use std::time::Duration;

use fpu_firmware::wire::{ErrorCode, FpuState, Request};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio::net::tcp::OwnedWriteHalf;
use tokio::sync::mpsc;
use tokio::time::Instant;

use super::core::{Driver, DriverConfig};
use crate::plan::rules::{self, Limits, Violation};

/// Why an operation failed (the driver's error classes, spec §7.5).
#[derive(Debug, Clone, PartialEq)]
pub enum DriverError {
    /// A gateway could not be reached or dropped the connection (DE_NO_CONNECTION).
    NoConnection {
        /// Gateway.
        gateway: usize,
        /// Why.
        reason: String,
    },
    /// Replies did not come (DE_CAN_COMMAND_TIMEOUT_ERROR); the FPUs concerned.
    Timeout(Vec<usize>),
    /// FPUs reported a new collision (DE_NEW_COLLISION).
    Collision(Vec<usize>),
    /// FPUs breached their alpha limit (DE_NEW_LIMIT_BREACH).
    LimitBreach(Vec<usize>),
    /// FPUs ended aborted (DE_MOVEMENT_ABORTED).
    Aborted(Vec<usize>),
    /// An FPU is in a state that forbids the operation (DE_INVALID_FPU_STATE and kin).
    InvalidState {
        /// FPU.
        fpu: usize,
        /// Its state.
        state: FpuState,
    },
    /// A waveform breaks a motor rule (DE_INVALID_WAVEFORM_*); nothing was sent.
    InvalidWaveform {
        /// FPU.
        fpu: usize,
        /// The rule.
        violation: Violation,
    },
    /// Waveforms of different lengths (DE_INVALID_WAVEFORM_RAGGED).
    RaggedWaveforms,
    /// An FPU rejected a command with this error.
    Rejected {
        /// FPU.
        fpu: usize,
        /// The FPU's error code.
        error: ErrorCode,
    },
}

impl std::fmt::Display for DriverError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DriverError::NoConnection { gateway, reason } => {
                write!(f, "gateway {gateway}: no connection ({reason})")
            }
            DriverError::Timeout(v) => {
                write!(f, "no reply from {} FPU(s), first {:?}", v.len(), v.first())
            }
            DriverError::Collision(v) => write!(f, "collision on FPU(s) {v:?}"),
            DriverError::LimitBreach(v) => write!(f, "alpha limit breach on FPU(s) {v:?}"),
            DriverError::Aborted(v) => write!(f, "movement aborted on FPU(s) {v:?}"),
            DriverError::InvalidState { fpu, state } => write!(f, "FPU {fpu} is {state:?}"),
            DriverError::InvalidWaveform { fpu, violation } => {
                write!(f, "FPU {fpu}: waveform breaks {violation:?}")
            }
            DriverError::RaggedWaveforms => write!(f, "waveforms of a move must be equally long"),
            DriverError::Rejected { fpu, error } => {
                write!(f, "FPU {fpu} rejected the command: {error:?}")
            }
        }
    }
}

impl std::error::Error for DriverError {}

/// A grid reached over TCP.
pub struct NetDriver {
    /// The core (mirrors, pending commands).
    pub core: Driver,
    writers: Vec<OwnedWriteHalf>,
    incoming: mpsc::UnboundedReceiver<(usize, Vec<u8>)>,
    start: Instant,
    limits: Limits,
}

impl NetDriver {
    /// Connects to every gateway (in the driver's gateway order) and sends the SYNC
    /// configuration.
    pub async fn connect(
        addresses: &[SocketAddr],
        config: DriverConfig,
    ) -> Result<NetDriver, DriverError> {
        let mut core = Driver::new(config);
        let (tx, incoming) = mpsc::unbounded_channel();
        let mut writers = Vec::new();
        for (gateway, addr) in addresses.iter().enumerate().take(core.gateways()) {
            let stream = TcpStream::connect(addr)
                .await
                .map_err(|e| DriverError::NoConnection {
                    gateway,
                    reason: e.to_string(),
                })?;
            let _ = stream.set_nodelay(true);
            let (mut read, write) = stream.into_split();
            writers.push(write);
            let tx = tx.clone();
            tokio::spawn(async move {
                let mut buf = vec![0u8; 4096];
                loop {
                    match read.read(&mut buf).await {
                        Ok(0) | Err(_) => break,
                        Ok(n) => {
                            if tx.send((gateway, buf[..n].to_vec())).is_err() {
                                break;
                            }
                        }
                    }
                }
            });
        }
        if writers.len() < core.gateways() {
            return Err(DriverError::NoConnection {
                gateway: writers.len(),
                reason: format!(
                    "{} FPUs need {} gateways, {} addresses given",
                    config.fpus,
                    core.gateways(),
                    addresses.len()
                ),
            });
        }
        core.connect();
        let mut d = NetDriver {
            core,
            writers,
            incoming,
            start: Instant::now(),
            limits: Limits::default(),
        };
        d.flush().await?;
        Ok(d)
    }

    async fn flush(&mut self) -> Result<(), DriverError> {
        for g in 0..self.writers.len() {
            let out = self.core.take_outgoing(g);
            if !out.is_empty() {
                self.writers[g]
                    .write_all(&out)
                    .await
                    .map_err(|e| DriverError::NoConnection {
                        gateway: g,
                        reason: e.to_string(),
                    })?;
            }
        }
        Ok(())
    }

    /// Sends what is queued and processes replies until nothing is pending (time-outs
    /// included); then reports the FPUs whose commands timed out.
    pub async fn settle(&mut self) -> Result<(), DriverError> {
        self.core.events.clear();
        loop {
            self.flush().await?;
            if self.core.idle() {
                break;
            }
            let tick = tokio::time::sleep(Duration::from_millis(1));
            tokio::select! {
                msg = self.incoming.recv() => match msg {
                    Some((g, bytes)) => self.core.receive(g, &bytes),
                    None => return Err(DriverError::NoConnection { gateway: 0, reason: "all connections closed".into() }),
                },
                _ = tick => {}
            }
            self.core.set_time(self.start.elapsed().as_millis() as u64);
            self.core.expire();
        }
        let timed_out: Vec<usize> = self
            .core
            .events
            .iter()
            .filter_map(|e| match e {
                super::Event::Timeout { fpu, .. } => Some(*fpu),
                _ => None,
            })
            .collect();
        if timed_out.is_empty() {
            Ok(())
        } else {
            Err(DriverError::Timeout(timed_out))
        }
    }

    /// PING every FPU.
    pub async fn ping_all(&mut self) -> Result<(), DriverError> {
        for f in 0..self.core.fpus.len() {
            self.core.send(f, Request::PingFpu);
        }
        self.settle().await
    }

    /// Datum search of every FPU (both arms, clockwise, time-outs on); fails if any FPU
    /// does not end AT_DATUM.
    pub async fn find_datum_all(&mut self) -> Result<(), DriverError> {
        for (f, m) in self.core.fpus.iter().enumerate() {
            if matches!(
                m.state,
                FpuState::ObstacleError
                    | FpuState::Aborted
                    | FpuState::Moving
                    | FpuState::DatumSearch
            ) {
                return Err(DriverError::InvalidState {
                    fpu: f,
                    state: m.state,
                });
            }
        }
        for f in 0..self.core.fpus.len() {
            self.core.send(f, Request::FindDatum(Default::default()));
        }
        self.settle().await?;
        self.outcome(FpuState::AtDatum)
    }

    /// Uploads one waveform per FPU after checking both motor rule sets and the states;
    /// nothing is sent if any check fails.
    pub async fn config_motion(&mut self, waveforms: &[Vec<[i32; 2]>]) -> Result<(), DriverError> {
        let n = waveforms.first().map_or(0, Vec::len);
        if waveforms.iter().any(|w| w.len() != n) {
            return Err(DriverError::RaggedWaveforms);
        }
        for (f, w) in waveforms.iter().enumerate() {
            rules::check(w, &self.limits)
                .map_err(|violation| DriverError::InvalidWaveform { fpu: f, violation })?;
        }
        for (f, m) in self.core.fpus.iter().enumerate() {
            if !matches!(
                m.state,
                FpuState::AtDatum
                    | FpuState::Loading
                    | FpuState::ReadyForward
                    | FpuState::ReadyReverse
                    | FpuState::Resting
            ) {
                return Err(DriverError::InvalidState {
                    fpu: f,
                    state: m.state,
                });
            }
        }
        for (f, w) in waveforms.iter().enumerate() {
            // The rules above bound every step count far below the 14-bit field.
            let _ = self.core.config_motion(f, w);
        }
        self.settle().await?;
        self.outcome(FpuState::ReadyForward)
    }

    /// SYNC EXECUTE and wait for every FINISHED_MOTION.
    pub async fn execute(&mut self) -> Result<(), DriverError> {
        self.core.sync(1);
        self.settle().await?;
        self.outcome(FpuState::Resting)
    }

    /// Classifies the FPUs that did not end in `want`.
    fn outcome(&self, want: FpuState) -> Result<(), DriverError> {
        let with = |e: ErrorCode| -> Vec<usize> {
            self.core
                .fpus
                .iter()
                .enumerate()
                .filter(|(_, m)| m.state != want && m.last_error == e)
                .map(|(i, _)| i)
                .collect()
        };
        let collided = with(ErrorCode::Collision);
        if !collided.is_empty() {
            return Err(DriverError::Collision(collided));
        }
        let breached = with(ErrorCode::LimitBreach);
        if !breached.is_empty() {
            return Err(DriverError::LimitBreach(breached));
        }
        let aborted: Vec<usize> = self
            .core
            .fpus
            .iter()
            .enumerate()
            .filter(|(_, m)| m.state == FpuState::Aborted)
            .map(|(i, _)| i)
            .collect();
        if !aborted.is_empty() {
            return Err(DriverError::Aborted(aborted));
        }
        // A command refused by an FPU that stays in the wanted state (e.g. EXECUTE on a
        // RESTING FPU: error 5) is still a failure; locked FPUs answer 4 by design.
        let refused = self.core.fpus.iter().enumerate().find(|(_, m)| {
            m.last_error != ErrorCode::Ok
                && !(m.state == FpuState::Locked && m.last_error == ErrorCode::Ignored)
        });
        if let Some((fpu, m)) = refused {
            return Err(DriverError::Rejected {
                fpu,
                error: m.last_error,
            });
        }
        match self
            .core
            .fpus
            .iter()
            .enumerate()
            .find(|(_, m)| m.state != want && m.state != FpuState::Locked)
        {
            Some((fpu, m)) if m.last_error != ErrorCode::Ok => Err(DriverError::Rejected {
                fpu,
                error: m.last_error,
            }),
            Some((fpu, m)) => Err(DriverError::InvalidState {
                fpu,
                state: m.state,
            }),
            None => Ok(()),
        }
    }
}
