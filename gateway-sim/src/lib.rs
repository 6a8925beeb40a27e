//! Simulated EtherCAN gateways, CAN buses and FPU nodes (filled by the gateway-sim issue).
