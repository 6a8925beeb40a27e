//! `serve()`: the simulated grid's EtherCAN gateways on TCP in real time, on a thread of
//! their own, for Python test suites that drive a grid driver against them.

use std::net::{IpAddr, SocketAddr};
use std::sync::Mutex;
use std::thread::JoinHandle;

use gateway_sim::{Grid, GridConfig, server};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::errors::{FpsError, InternalError};
use crate::layout::Layout;

/// Gateways being served; `stop()` (or leaving a `with` block) ends them.
#[pyclass(module = "moons_fps", frozen)]
pub struct Server {
    addresses: Vec<SocketAddr>,
    running: Mutex<Option<(tokio::sync::oneshot::Sender<()>, JoinHandle<()>)>>,
}

/// Starts the simulated grid of `layout` (default: the generated grid) with its gateways
/// listening on `bind`, gateway g on `port` + g (0: ephemeral ports), seeded, with an
/// optional fault script (lines). Returns once every gateway listens.
#[pyfunction]
#[pyo3(signature = (layout = None, port = 0, bind = "127.0.0.1", seed = 1, faults = None))]
pub fn serve(
    py: Python<'_>,
    layout: Option<&Layout>,
    port: u16,
    bind: &str,
    seed: u64,
    faults: Option<Vec<String>>,
) -> PyResult<Server> {
    let ip: IpAddr = bind
        .parse()
        .map_err(|e| PyValueError::new_err(format!("bind {bind:?}: {e}")))?;
    let layout = layout.map_or_else(focal_plane::grid::moons_like, |l| l.inst.layout.clone());
    let config = GridConfig {
        seed,
        ..GridConfig::default()
    };
    let script = gateway_sim::ScriptGrid::of(
        &layout,
        gateway_sim::grid::gateway_count(layout.units.len(), &config),
    );
    let faults = gateway_sim::parse_script_for(&faults.unwrap_or_default().join("\n"), &script)
        .map_err(|e| PyValueError::new_err(format!("faults: {e}")))?;
    let mut grid = Grid::new(layout, config).map_err(|e| FpsError::new_err(e.to_string()))?;
    for (t, f) in faults {
        grid.schedule_fault(t, f);
    }
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<Vec<SocketAddr>, String>>();
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel();
    let thread = std::thread::Builder::new()
        .name("moons-fps-gateways".into())
        .spawn(move || {
            let runtime = match tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
            {
                Ok(r) => r,
                Err(e) => {
                    let _ = ready_tx.send(Err(e.to_string()));
                    return;
                }
            };
            runtime.block_on(async move {
                let listeners = match server::bind(&grid, ip, port).await {
                    Ok(l) => l,
                    Err(e) => {
                        let _ = ready_tx.send(Err(format!("cannot listen on port {port}: {e}")));
                        return;
                    }
                };
                let addresses = listeners
                    .iter()
                    .filter_map(|l| l.local_addr().ok())
                    .collect();
                let _ = ready_tx.send(Ok(addresses));
                server::serve(grid, listeners, stop_rx).await;
            });
        })
        .map_err(|e| InternalError::new_err(format!("cannot start the gateway thread: {e}")))?;
    let ready = py.detach(move || ready_rx.recv());
    match ready {
        Ok(Ok(addresses)) => Ok(Server {
            addresses,
            running: Mutex::new(Some((stop_tx, thread))),
        }),
        Ok(Err(e)) => {
            let _ = thread.join();
            Err(FpsError::new_err(e))
        }
        Err(_) => Err(InternalError::new_err(
            "the gateway thread ended before it listened",
        )),
    }
}

#[pymethods]
impl Server {
    /// "host:port" of every gateway, in gateway order.
    #[getter]
    fn addresses(&self) -> Vec<String> {
        self.addresses.iter().map(|a| a.to_string()).collect()
    }

    /// Whether the gateways still serve.
    #[getter]
    fn running(&self) -> bool {
        self.running.lock().is_ok_and(|r| r.is_some())
    }

    /// Stops the gateways and waits for their thread (idempotent).
    fn stop(&self, py: Python<'_>) -> PyResult<()> {
        let taken = self
            .running
            .lock()
            .map_err(|_| InternalError::new_err("the server's state was poisoned"))?
            .take();
        if let Some((stop, thread)) = taken {
            let _ = stop.send(());
            py.detach(move || thread.join())
                .map_err(|_| InternalError::new_err("the gateway thread panicked"))?;
        }
        Ok(())
    }

    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    #[pyo3(signature = (*_args))]
    fn __exit__(&self, py: Python<'_>, _args: &Bound<'_, pyo3::types::PyTuple>) -> PyResult<bool> {
        self.stop(py)?;
        Ok(false)
    }

    fn __repr__(&self) -> String {
        format!(
            "Server({}, {})",
            self.addresses().join(", "),
            if self.running() { "running" } else { "stopped" }
        )
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        if let Ok(mut r) = self.running.lock()
            && let Some((stop, thread)) = r.take()
        {
            let _ = stop.send(());
            let _ = thread.join();
        }
    }
}
