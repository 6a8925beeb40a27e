//! The driver's fixed FPU → gateway / bus / CAN id mapping (spec §1).

/// FPUs on one CAN bus.
pub const FPUS_PER_BUS: usize = 76;
/// Buses used per gateway.
pub const BUSES_PER_GATEWAY: usize = 5;
/// Gateways in a grid.
pub const MAX_GATEWAYS: usize = 3;
/// FPU ids the driver can address.
pub const MAX_FPUS: usize = FPUS_PER_BUS * BUSES_PER_GATEWAY * MAX_GATEWAYS;

/// Where an FPU sits on the CAN side.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct CanAddress {
    /// Gateway index (position in the driver's address list).
    pub gateway: u8,
    /// Bus of that gateway, 0..5.
    pub bus: u8,
    /// CAN id 1..=76.
    pub can_id: u8,
}

impl CanAddress {
    /// The address of driver FPU id `fpu`, `None` beyond [`MAX_FPUS`].
    pub fn of(fpu: usize) -> Option<CanAddress> {
        if fpu >= MAX_FPUS {
            return None;
        }
        let bus_global = fpu / FPUS_PER_BUS;
        Some(CanAddress {
            gateway: (bus_global / BUSES_PER_GATEWAY) as u8,
            bus: (bus_global % BUSES_PER_GATEWAY) as u8,
            can_id: (1 + fpu % FPUS_PER_BUS) as u8,
        })
    }

    /// The driver FPU id at this address.
    pub fn fpu(self) -> Option<usize> {
        let valid = (self.gateway as usize) < MAX_GATEWAYS
            && (self.bus as usize) < BUSES_PER_GATEWAY
            && (1..=FPUS_PER_BUS).contains(&(self.can_id as usize));
        valid.then(|| {
            (self.gateway as usize * BUSES_PER_GATEWAY + self.bus as usize) * FPUS_PER_BUS
                + self.can_id as usize
                - 1
        })
    }

    /// Gateways needed for `n` FPUs.
    pub fn gateways_for(n: usize) -> usize {
        n.div_ceil(FPUS_PER_BUS * BUSES_PER_GATEWAY)
    }
}
