//! Fault scripts checked against the grid they are meant for, when they are read.
//!
//! A fault that cannot happen on this grid — two FPUs that are not neighbours made to
//! touch, an FPU, bus or gateway the grid does not have, a trigger line to the SYNC master
//! itself — would otherwise do nothing at its time, and a test built on it would pass
//! without testing anything. So a script is refused with the line and the reason.

use focal_plane::canmap::BUSES_PER_GATEWAY;
use focal_plane::layout::Layout;
use focal_plane::neighbours::Neighbours;

use crate::faults::{Fault, Scope, ScriptError, Trigger, parse_numbered};

/// What a fault script may name on one grid.
#[derive(Debug, Clone)]
pub struct ScriptGrid {
    /// FPUs (driver ids 0..fpus).
    pub fpus: usize,
    /// Per FPU, the FPUs whose arms can reach it (the pairs the world judges).
    reach: Vec<Vec<usize>>,
    /// Gateways that listen.
    pub gateways: usize,
}

impl ScriptGrid {
    /// The grid of `layout` with `gateways` gateways (see [`crate::grid::gateway_count`]).
    pub fn of(layout: &Layout, gateways: usize) -> ScriptGrid {
        ScriptGrid {
            fpus: layout.units.len(),
            reach: Neighbours::of(layout).reach,
            gateways,
        }
    }

    fn fpu(&self, i: usize) -> Result<(), String> {
        if i < self.fpus {
            Ok(())
        } else {
            Err(format!(
                "FPU {i} does not exist (the grid has FPUs 0..{})",
                self.fpus
            ))
        }
    }

    fn gateway(&self, g: usize) -> Result<(), String> {
        if g < self.gateways {
            Ok(())
        } else {
            Err(format!(
                "gateway {g} does not exist (the grid has gateways 0..{})",
                self.gateways
            ))
        }
    }

    /// Why `fault` cannot happen on this grid, if it cannot.
    pub fn check(&self, fault: &Fault) -> Result<(), String> {
        match *fault {
            Fault::ForceContact { a, b, .. } => {
                self.fpu(a)?;
                self.fpu(b)?;
                if a == b {
                    return Err(format!("FPU {a} cannot touch itself"));
                }
                if !self.reach[a].contains(&b) {
                    return Err(format!(
                        "FPUs {a} and {b} are not neighbours: their arms cannot touch (FPU {a} can touch {})",
                        list(&self.reach[a])
                    ));
                }
                Ok(())
            }
            Fault::PowerOff(scope) | Fault::PowerOn(scope) => match scope {
                Scope::Fpu(i) => self.fpu(i),
                Scope::Bus(g, b) => {
                    self.gateway(g)?;
                    if b < BUSES_PER_GATEWAY {
                        Ok(())
                    } else {
                        Err(format!(
                            "bus {b} does not exist (a gateway has buses 0..{BUSES_PER_GATEWAY})"
                        ))
                    }
                }
                Scope::Gateway(g) => self.gateway(g),
                Scope::Grid => Ok(()),
            },
            Fault::StuckMotor { fpu, arm, .. } | Fault::StepLoss { fpu, arm, .. } => {
                self.fpu(fpu)?;
                if arm < 2 {
                    Ok(())
                } else {
                    Err(format!("arm {arm} does not exist (0 alpha, 1 beta)"))
                }
            }
            Fault::CanOverflow { fpu } => self.fpu(fpu),
            Fault::FrameLoss {
                bus, probability, ..
            }
            | Fault::FrameCorruption {
                bus, probability, ..
            } => {
                if !(0.0..=1.0).contains(&probability) {
                    return Err(format!("probability {probability} outside 0..1"));
                }
                let buses = self.gateways * BUSES_PER_GATEWAY;
                if bus < buses {
                    Ok(())
                } else {
                    Err(format!(
                        "bus {bus} does not exist (the grid has global buses 0..{buses}, gateway × 5 + bus)"
                    ))
                }
            }
            Fault::BrokenTriggerLine { gateway, .. } | Fault::TriggerDelay { gateway, .. } => {
                self.gateway(gateway)?;
                if gateway == 0 {
                    Err("gateway 0 is the SYNC master: it has no trigger line to itself".into())
                } else {
                    Ok(())
                }
            }
            Fault::TcpDisconnect { gateway } => self.gateway(gateway),
        }
    }
}

/// A short list of FPU ids for messages.
fn list(ids: &[usize]) -> String {
    if ids.is_empty() {
        return "no other FPU".into();
    }
    let mut s: Vec<String> = ids.iter().take(18).map(|i| i.to_string()).collect();
    if ids.len() > 18 {
        s.push("…".into());
    }
    s.join(", ")
}

/// Parses a fault script (syntax: [`crate::parse_script`]) and checks every fault against
/// `grid`; the first fault that cannot happen is refused with its line.
pub fn parse_script_for(
    text: &str,
    grid: &ScriptGrid,
) -> Result<Vec<(Trigger, Fault)>, ScriptError> {
    parse_numbered(text)?
        .into_iter()
        .map(|(line, trigger, fault)| {
            grid.check(&fault)
                .map(|()| (trigger, fault))
                .map_err(|message| ScriptError { line, message })
        })
        .collect()
}
