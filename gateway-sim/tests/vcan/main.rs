//! The SocketCAN backend on real `vcan` interfaces. The host kernel here has no CAN, so
//! the tests that need it are ignored on the host and run inside a throwaway qemu VM
//! (`.ci/vm/vm-test.sh gateway-sim --test vcan`, called by `.ci/run`), which runs the
//! others too.
//!
//! * [`bad_input`] — interfaces the backend cannot use: clear errors.
//! * [`thirty`] — 30 FPUs on one interface: ping, datum and a move.
//! * [`full_grid`] — the whole generated grid (1062 FPUs) on 15 interfaces, with the
//!   in-process backend run through the same steps for the figures printed as
//!   `vcan-figures:` lines, and the real `candump` ([`real_candump`]) as the reference
//!   for our `--candump` writer.
//!
//! [`driver`] talks to either backend the way the MOONS driver does, [`steps`] are what
//! it does to every FPU, each checked; [`interfaces`] makes the vcan interfaces.

#![cfg(target_os = "linux")]

mod bad_input;
mod driver;
mod full_grid;
mod interfaces;
mod real_candump;
mod steps;
mod thirty;
