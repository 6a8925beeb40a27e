//! Slowing virtual time down to watch it: the page sets a speed (virtual seconds per
//! wall second) and the grid, when it is asked to catch up with the virtual clock,
//! sleeps until the wall clock allows it. The sleep blocks the whole virtual-time
//! runtime — the controller too — which is the point: everything slows together and the
//! run stays identical, only stretched.

use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use fpu_firmware::Ticks;
use gateway_sim::capture::FrameSink;
use gateway_sim::{Backend, Fault, Trigger};

/// Ticks (100 ns) per second.
const TICKS_PER_S: f64 = 1e7;
/// The longest single sleep, so a faster speed set on the page takes effect at once.
const MAX_SLEEP: Duration = Duration::from_millis(100);
/// A grid this far behind its allowed time (planning, a paused controller) does not race
/// to catch up: the pace starts again from where it is.
const SLACK: Duration = Duration::from_millis(100);

/// The speed the page asked for, shared with the grid's task.
#[derive(Debug)]
pub struct Pace {
    /// Virtual seconds per wall second as `f64` bits; 0 is as fast as possible.
    speed: AtomicU64,
    /// Virtual time and wall instant the current speed counts from.
    anchor: Mutex<Option<(Ticks, Instant)>>,
}

impl Pace {
    /// A pace of `speed` (0: as fast as possible).
    pub fn new(speed: f64) -> Pace {
        Pace {
            speed: AtomicU64::new(speed.to_bits()),
            anchor: Mutex::new(None),
        }
    }

    /// The speed now.
    pub fn speed(&self) -> f64 {
        f64::from_bits(self.speed.load(Ordering::Relaxed))
    }

    /// Sets a new speed, counted from the next catch-up; a negative or non-finite one is
    /// refused (the page sends what the user picked).
    pub fn set_speed(&self, speed: f64) -> Result<(), String> {
        if !speed.is_finite() || speed < 0.0 {
            return Err(format!(
                "speed {speed}: give 0 (as fast as possible) or a positive number"
            ));
        }
        self.speed.store(speed.to_bits(), Ordering::Relaxed);
        *self.anchor.lock().expect("pace lock") = None;
        Ok(())
    }

    /// How long to wait before the grid may run to virtual time `t`.
    fn wait_for(&self, t: Ticks) -> Duration {
        let speed = self.speed();
        let mut anchor = self.anchor.lock().expect("pace lock");
        if speed == 0.0 {
            *anchor = None;
            return Duration::ZERO;
        }
        let now = Instant::now();
        let (t0, w0) = *anchor.get_or_insert((t, now));
        let due = w0 + Duration::from_secs_f64(t.saturating_sub(t0) as f64 / TICKS_PER_S / speed);
        if due > now {
            (due - now).min(MAX_SLEEP)
        } else {
            if now - due > SLACK {
                *anchor = Some((t, now));
            }
            Duration::ZERO
        }
    }
}

/// A grid served at the page's pace.
pub struct Paced<B> {
    /// The grid.
    pub inner: B,
    /// The pace.
    pub pace: std::sync::Arc<Pace>,
}

impl<B: Backend> Backend for Paced<B> {
    fn gateways(&self) -> usize {
        self.inner.gateways()
    }
    fn now(&self) -> Ticks {
        self.inner.now()
    }
    fn catch_up(&mut self, t: Ticks) {
        let wait = self.pace.wait_for(t);
        if !wait.is_zero() {
            std::thread::sleep(wait);
        }
        self.inner.catch_up(t)
    }
    fn client_send(&mut self, g: usize, bytes: &[u8]) {
        self.inner.client_send(g, bytes)
    }
    fn client_take(&mut self, g: usize) -> Vec<u8> {
        self.inner.client_take(g)
    }
    fn schedule_fault(&mut self, trigger: Trigger, fault: Fault) {
        self.inner.schedule_fault(trigger, fault)
    }
    fn take_disconnects(&mut self) -> Vec<usize> {
        self.inner.take_disconnects()
    }
    fn buses(&self) -> usize {
        self.inner.buses()
    }
    fn set_capture(&mut self, sink: Box<dyn FrameSink>) -> Result<(), String> {
        self.inner.set_capture(sink)
    }
    fn take_capture(&mut self) -> Option<Box<dyn FrameSink>> {
        self.inner.take_capture()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn as_fast_as_possible_never_waits() {
        let p = Pace::new(0.0);
        assert_eq!(p.wait_for(0), Duration::ZERO);
        assert_eq!(p.wait_for(100_000_000), Duration::ZERO);
    }

    #[test]
    fn a_slow_pace_holds_virtual_time_back() {
        let p = Pace::new(0.5);
        assert_eq!(p.wait_for(0), Duration::ZERO);
        // One virtual second at half speed is due two wall seconds after the anchor: the
        // wait is capped so a new speed takes effect soon.
        assert_eq!(p.wait_for(10_000_000), MAX_SLEEP);
        assert!(p.set_speed(f64::NAN).is_err());
        assert!(p.set_speed(-1.0).is_err());
        p.set_speed(0.0).unwrap();
        assert_eq!(p.wait_for(20_000_000), Duration::ZERO);
    }
}
