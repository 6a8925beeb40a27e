//! What the TCP server needs from a simulated grid, whichever way its buses are carried.

use fpu_firmware::Ticks;

use crate::capture::FrameSink;
use crate::faults::{Fault, Trigger};

/// A grid the server can drive: the in-process model ([`crate::Grid`], virtual time kept in
/// step with the wall clock) or the SocketCAN one (`vcan::VcanGrid`, wall clock itself).
pub trait Backend {
    /// Gateways, hence TCP listeners.
    fn gateways(&self) -> usize;
    /// The grid's clock when a server starts serving it (a grid served again, e.g. to a
    /// restarted controller, goes on from where it was).
    fn now(&self) -> Ticks {
        0
    }
    /// Lets the grid catch up with the clock time `t` (its time when serving started plus
    /// the wall or tokio time since).
    fn catch_up(&mut self, t: Ticks);
    /// Bytes from gateway `g`'s client.
    fn client_send(&mut self, g: usize, bytes: &[u8]);
    /// Bytes for gateway `g`'s client.
    fn client_take(&mut self, g: usize) -> Vec<u8>;
    /// Schedules a fault.
    fn schedule_fault(&mut self, trigger: Trigger, fault: Fault);
    /// Gateways whose TCP connection a fault asked to drop since the last call.
    fn take_disconnects(&mut self) -> Vec<usize>;
    /// Buses (global), hence capture interfaces.
    fn buses(&self) -> usize {
        self.gateways() * focal_plane::canmap::BUSES_PER_GATEWAY
    }
    /// Sends every frame on every bus to `sink` from now on; the backend hands it back
    /// when asked, or `Err` if it cannot capture.
    fn set_capture(&mut self, sink: Box<dyn FrameSink>) -> Result<(), String> {
        drop(sink);
        Err("this CAN backend cannot capture frames (the in-process and SocketCAN ones can)".into())
    }
    /// Takes the capture sink back (to finish its file).
    fn take_capture(&mut self) -> Option<Box<dyn FrameSink>> {
        None
    }
    /// One metrology exposure: every FPU's fibre and beta-arm target, with the camera's
    /// noise of `sigma_mm`; `Err` if this backend has no camera.
    fn metrology(&mut self, sigma_mm: f64) -> Result<Vec<[focal_plane::Point; 2]>, String> {
        let _ = sigma_mm;
        Err("this CAN backend has no metrology camera (the in-process one has)".into())
    }
}

impl Backend for crate::Grid {
    fn gateways(&self) -> usize {
        self.gateways.len()
    }
    fn now(&self) -> Ticks {
        self.now
    }
    fn catch_up(&mut self, t: Ticks) {
        // Virtual time never runs backwards.
        self.run_until(t.max(self.now));
    }
    fn client_send(&mut self, g: usize, bytes: &[u8]) {
        crate::Grid::client_send(self, g, bytes)
    }
    fn client_take(&mut self, g: usize) -> Vec<u8> {
        crate::Grid::client_take(self, g)
    }
    fn schedule_fault(&mut self, trigger: Trigger, fault: Fault) {
        crate::Grid::schedule_fault(self, trigger, fault)
    }
    fn take_disconnects(&mut self) -> Vec<usize> {
        std::mem::take(&mut self.disconnects)
    }
    fn set_capture(&mut self, sink: Box<dyn FrameSink>) -> Result<(), String> {
        self.capture = Some(sink);
        Ok(())
    }
    fn take_capture(&mut self) -> Option<Box<dyn FrameSink>> {
        self.capture.take()
    }
    /// With the error model's camera on ([`crate::mechanics::Camera::is_on`]) the
    /// exposure is the model's ([`crate::Grid::exposure`]) and `sigma_mm` is not used;
    /// otherwise Gaussian noise of `sigma_mm`, as always.
    fn metrology(&mut self, sigma_mm: f64) -> Result<Vec<[focal_plane::Point; 2]>, String> {
        if self.config.errors.camera.is_on() {
            Ok(self.exposure())
        } else {
            Ok(self.metrology_targets(sigma_mm))
        }
    }
}

/// A grid shared with the code that runs the simulation (to measure it with metrology,
/// inject faults or look at contacts while it is being served).
impl<B: Backend> Backend for std::sync::Arc<std::sync::Mutex<B>> {
    fn gateways(&self) -> usize {
        self.lock().expect("grid lock").gateways()
    }
    fn now(&self) -> Ticks {
        self.lock().expect("grid lock").now()
    }
    fn catch_up(&mut self, t: Ticks) {
        self.lock().expect("grid lock").catch_up(t)
    }
    fn client_send(&mut self, g: usize, bytes: &[u8]) {
        self.lock().expect("grid lock").client_send(g, bytes)
    }
    fn client_take(&mut self, g: usize) -> Vec<u8> {
        self.lock().expect("grid lock").client_take(g)
    }
    fn schedule_fault(&mut self, trigger: Trigger, fault: Fault) {
        self.lock()
            .expect("grid lock")
            .schedule_fault(trigger, fault)
    }
    fn take_disconnects(&mut self) -> Vec<usize> {
        self.lock().expect("grid lock").take_disconnects()
    }
    fn set_capture(&mut self, sink: Box<dyn FrameSink>) -> Result<(), String> {
        self.lock().expect("grid lock").set_capture(sink)
    }
    fn take_capture(&mut self) -> Option<Box<dyn FrameSink>> {
        self.lock().expect("grid lock").take_capture()
    }
    fn metrology(&mut self, sigma_mm: f64) -> Result<Vec<[focal_plane::Point; 2]>, String> {
        self.lock().expect("grid lock").metrology(sigma_mm)
    }
}
