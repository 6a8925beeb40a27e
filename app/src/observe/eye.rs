//! The session's grid and camera when they are in process: the simulator served on
//! pipes, and its metrology camera (or the camera on the network).

use std::sync::{Arc, Mutex};

use controller::metrology::{Camera, TcpCamera};
use focal_plane::metrology::Sighting;
use gateway_sim::Grid;

/// The in-process simulator, served on pipes.
pub(super) struct Simulated {
    pub(super) grid: Arc<Mutex<Grid>>,
    pub(super) _stop: tokio::sync::oneshot::Sender<()>,
}

/// The metrology camera of a session: the in-process simulator's (noise `sigma_mm`), or
/// one on the network.
pub(super) enum Eye {
    Simulated {
        grid: Arc<Mutex<Grid>>,
        sigma_mm: f64,
    },
    Tcp(TcpCamera),
}

impl Camera for Eye {
    async fn measure(
        &mut self,
    ) -> Result<Vec<Option<Sighting>>, controller::metrology::CameraError> {
        match self {
            Eye::Simulated { grid, sigma_mm } => {
                let mut grid = grid.lock().expect("grid lock");
                // The error model's camera when it has one, else plain noise of sigma.
                let seen = if grid.config.errors.camera.is_on() {
                    grid.exposure()
                } else {
                    grid.metrology_targets(*sigma_mm)
                };
                Ok(seen
                    .into_iter()
                    .map(|[fibre, target]| {
                        Some(Sighting {
                            fibre,
                            target: Some(target),
                        })
                    })
                    .collect())
            }
            Eye::Tcp(camera) => camera.measure().await,
        }
    }
}
