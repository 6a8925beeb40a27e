//! DELY frames (spec §2.6): the driver keeps, per gateway, "virtual elapsed ms" counters
//! per bus and per FPU and asks the gateway to pause where a command would follow the
//! previous one to the same bus or FPU too closely.

use focal_plane::canmap::BUSES_PER_GATEWAY;
use fpu_firmware::wire::MAX_CAN_ID;

/// The counters of one gateway connection.
#[derive(Debug, Clone)]
pub struct RepeatDelays {
    bus: [u8; BUSES_PER_GATEWAY],
    fpu: [[u8; MAX_CAN_ID as usize + 1]; BUSES_PER_GATEWAY],
}

impl Default for RepeatDelays {
    fn default() -> Self {
        RepeatDelays {
            bus: [u8::MAX; BUSES_PER_GATEWAY],
            fpu: [[u8::MAX; MAX_CAN_ID as usize + 1]; BUSES_PER_GATEWAY],
        }
    }
}

impl RepeatDelays {
    /// The pause (ms, 0 = none) to put before a command to `can_id` on `bus` (`None`: a
    /// broadcast to the bus), and the counters updated as if it was sent.
    pub fn before(&mut self, bus: usize, can_id: Option<u8>, min_bus: u8, min_fpu: u8) -> u8 {
        let fpu_counter = match can_id {
            Some(id) => self.fpu[bus][id as usize],
            None => self.fpu[bus][1..].iter().copied().min().unwrap_or(u8::MAX),
        };
        let need_bus = min_bus as i32 - self.bus[bus] as i32;
        let need_fpu = min_fpu as i32 - fpu_counter as i32;
        let delay = need_bus.max(need_fpu).clamp(0, 255) as u8;
        for c in self.bus.iter_mut().chain(self.fpu.iter_mut().flatten()) {
            *c = c.saturating_add(delay);
        }
        self.bus[bus] = 0;
        match can_id {
            Some(id) => self.fpu[bus][id as usize] = 0,
            None => self.fpu[bus] = [0; MAX_CAN_ID as usize + 1],
        }
        delay
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn python_defaults_pause_one_ms_before_a_repeat_to_the_same_fpu() {
        let mut d = RepeatDelays::default();
        assert_eq!(
            d.before(0, Some(1), 0, 1),
            0,
            "first command: counters start at 255"
        );
        assert_eq!(d.before(0, Some(2), 0, 1), 0);
        assert_eq!(
            d.before(0, Some(1), 0, 1),
            1,
            "no pause since FPU 1's last command"
        );
        assert_eq!(
            d.before(0, Some(2), 0, 1),
            0,
            "the pause counted for FPU 2 too"
        );
        assert_eq!(d.before(1, Some(1), 0, 1), 0, "another bus, another FPU");
    }

    #[test]
    fn cpp_defaults_space_commands_on_a_bus_and_broadcasts_count_for_every_fpu() {
        let mut d = RepeatDelays::default();
        assert_eq!(d.before(2, Some(5), 2, 4), 0);
        assert_eq!(d.before(2, Some(6), 2, 4), 2, "bus repeat delay");
        assert_eq!(d.before(2, Some(5), 2, 4), 2, "FPU 5 saw 2 ms, needs 4");
        assert_eq!(
            d.before(2, None, 2, 4),
            4,
            "a broadcast waits for the freshest FPU"
        );
        assert_eq!(
            d.before(2, Some(9), 2, 4),
            4,
            "after a broadcast every FPU is fresh"
        );
    }
}
