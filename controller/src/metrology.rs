//! The metrology camera as the controller sees it: one exposure of every FPU, behind a
//! small trait so that the simulator's camera on the network, a real camera's bridge or
//! an in-process model all plug in alike.
//!
//! [`TcpCamera`] speaks the line protocol of [`focal_plane::metrology::wire`] (what
//! `fps sim` serves next to its gateways).

use std::net::SocketAddr;
use std::time::Duration;

use focal_plane::Point;
use focal_plane::metrology::{Sighting, wire};
use tokio::io::{AsyncBufReadExt, AsyncReadExt, AsyncWriteExt, BufReader};
use tokio::net::TcpStream;

/// How long a camera may take to greet or to answer an exposure.
pub const CAMERA_TIMEOUT: Duration = Duration::from_secs(10);

/// Why no measurement came back.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CameraError(pub String);

impl std::fmt::Display for CameraError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "metrology camera: {}", self.0)
    }
}

impl std::error::Error for CameraError {}

/// A metrology camera: every FPU's sighting (driver order; `None` where it saw nothing).
pub trait Camera {
    /// One exposure.
    fn measure(
        &mut self,
    ) -> impl std::future::Future<Output = Result<Vec<Option<Sighting>>, CameraError>>;
}

/// A camera whose every measurement is the mean of `exposures` exposures of another: the
/// centroid noise and the seeing of independent exposures average down (by √k), what
/// stays where it is (an FPU's true place, its lost steps) does not. A point seen in only
/// some of the exposures is the mean of those.
pub struct Averaged<'a, C> {
    /// The camera.
    pub camera: &'a mut C,
    /// Exposures per measurement (at least 1).
    pub exposures: usize,
}

impl<C: Camera> Camera for Averaged<'_, C> {
    async fn measure(&mut self) -> Result<Vec<Option<Sighting>>, CameraError> {
        let mut all = Vec::with_capacity(self.exposures.max(1));
        for _ in 0..self.exposures.max(1) {
            all.push(self.camera.measure().await?);
        }
        let n = all[0].len();
        if let Some(other) = all.iter().find(|e| e.len() != n) {
            return Err(CameraError(format!(
                "one exposure saw {n} FPUs, another {}",
                other.len()
            )));
        }
        Ok((0..n).map(|f| mean(all.iter().map(|e| e[f]))).collect())
    }
}

/// The mean of the sightings that saw something (the target point from those that saw it).
fn mean(seen: impl Iterator<Item = Option<Sighting>>) -> Option<Sighting> {
    let (mut fibre, mut target) = ((Point::default(), 0.0), (Point::default(), 0.0));
    for s in seen.flatten() {
        fibre = (fibre.0 + s.fibre, fibre.1 + 1.0);
        if let Some(t) = s.target {
            target = (target.0 + t, target.1 + 1.0);
        }
    }
    (fibre.1 > 0.0).then(|| Sighting {
        fibre: fibre.0 * (1.0 / fibre.1),
        target: (target.1 > 0.0).then(|| target.0 * (1.0 / target.1)),
    })
}

/// A camera on the network.
pub struct TcpCamera {
    address: SocketAddr,
    stream: BufReader<TcpStream>,
    /// FPUs the camera sees (from its greeting).
    pub fpus: usize,
}

impl TcpCamera {
    /// Connects and reads the greeting.
    pub async fn connect(address: SocketAddr) -> Result<TcpCamera, CameraError> {
        let at = |why: String| CameraError(format!("{address}: {why}"));
        let stream = tokio::time::timeout(CAMERA_TIMEOUT, TcpStream::connect(address))
            .await
            .map_err(|_| at("no connection within 10 s".into()))?
            .map_err(|e| at(format!("cannot connect: {e}")))?;
        let mut stream = BufReader::new(stream);
        let line = read_line(&mut stream, address).await?;
        let fpus = wire::parse_greeting(&line).map_err(at)?;
        Ok(TcpCamera {
            address,
            stream,
            fpus,
        })
    }
}

impl Camera for TcpCamera {
    async fn measure(&mut self) -> Result<Vec<Option<Sighting>>, CameraError> {
        let address = self.address;
        let at = |why: String| CameraError(format!("{address}: {why}"));
        self.stream
            .get_mut()
            .write_all(b"MEASURE\n")
            .await
            .map_err(|e| at(format!("cannot send: {e}")))?;
        let n = wire::parse_header(&read_line(&mut self.stream, address).await?).map_err(at)?;
        if n != self.fpus {
            return Err(at(format!(
                "an exposure of {n} FPUs after a greeting of {}",
                self.fpus
            )));
        }
        let mut seen = Vec::with_capacity(n);
        for id in 0..n {
            let line = read_line(&mut self.stream, address).await?;
            seen.push(wire::parse_sighting(&line, id).map_err(at)?);
        }
        let end = read_line(&mut self.stream, address).await?;
        if !wire::is_end(&end) {
            return Err(at(format!("`{}` where `END` was expected", end.trim())));
        }
        Ok(seen)
    }
}

/// One line of the camera's, bounded in time and length.
async fn read_line(
    stream: &mut BufReader<TcpStream>,
    address: SocketAddr,
) -> Result<String, CameraError> {
    let mut line = String::new();
    let mut limited = (&mut *stream).take(4096);
    let got = tokio::time::timeout(CAMERA_TIMEOUT, limited.read_line(&mut line))
        .await
        .map_err(|_| CameraError(format!("{address}: no answer within 10 s")))?
        .map_err(|e| CameraError(format!("{address}: {e}")))?;
    if got == 0 {
        return Err(CameraError(format!(
            "{address}: the camera closed the connection"
        )));
    }
    Ok(line)
}

/// A camera that hands out exposures already taken (in-process simulators, tests).
pub struct Exposures<F: FnMut() -> Vec<Option<Sighting>>>(pub F);

impl<F: FnMut() -> Vec<Option<Sighting>>> Camera for Exposures<F> {
    async fn measure(&mut self) -> Result<Vec<Option<Sighting>>, CameraError> {
        Ok((self.0)())
    }
}
