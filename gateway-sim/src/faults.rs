//! Faults that can be injected into a running grid, at a time or on an event.

use fpu_firmware::Ticks;

use crate::config::GridConfig;
use crate::gateway::Gateway;
use crate::node::Node;
use crate::world::World;

/// One fault.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Fault {
    /// Conductive parts of two neighbouring FPUs touch (or stop touching).
    ForceContact {
        /// Driver FPU ids.
        a: usize,
        /// Second FPU.
        b: usize,
        /// Touch (`true`) or part.
        on: bool,
    },
    /// Power lost: firmware RAM gone, the arms stay where they are.
    PowerOff(Scope),
    /// Power restored: firmware boots with counters at zero.
    PowerOn(Scope),
    /// A motor stops turning (steps are lost).
    StuckMotor {
        /// FPU.
        fpu: usize,
        /// 0 alpha, 1 beta.
        arm: usize,
        /// Stuck or freed.
        on: bool,
    },
    /// Every n-th step of an arm is lost (0 stops the loss).
    StepLoss {
        /// FPU.
        fpu: usize,
        /// 0 alpha, 1 beta.
        arm: usize,
        /// Period.
        every: u32,
    },
    /// Frames vanish on a bus with this probability.
    FrameLoss {
        /// Global bus index (gateway × 5 + bus).
        bus: usize,
        /// Probability 0..=1.
        probability: f64,
    },
    /// A payload bit flips (undetected) on a bus with this probability.
    FrameCorruption {
        /// Global bus index.
        bus: usize,
        /// Probability 0..=1.
        probability: f64,
    },
    /// The trigger line to a gateway breaks (or is mended).
    BrokenTriggerLine {
        /// Gateway 1 or 2.
        gateway: usize,
        /// Broken.
        on: bool,
    },
    /// Extra delay on the trigger line to a gateway.
    TriggerDelay {
        /// Gateway.
        gateway: usize,
        /// Extra ticks.
        ticks: Ticks,
    },
    /// An FPU's CAN controller overflows.
    CanOverflow {
        /// FPU.
        fpu: usize,
    },
    /// The gateway drops its client's TCP connection.
    TcpDisconnect {
        /// Gateway.
        gateway: usize,
    },
}

/// Which FPUs a power fault hits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scope {
    /// One FPU.
    Fpu(usize),
    /// Every FPU of one bus (gateway, bus).
    Bus(usize, usize),
    /// A gateway and its FPUs (its stored SYNC configuration is lost too).
    Gateway(usize),
    /// Everything.
    Grid,
}

/// When a scheduled fault fires.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Trigger {
    /// At this virtual time.
    At(Ticks),
    /// When the first frame from an FPU with this code (e.g. 25 FINISHED_MOTION, or 2 the
    /// EXECUTE reply) is delivered on any bus.
    OnReplyCode(u8),
    /// `delay` ticks after that first frame (e.g. 1.5 s into a move).
    AfterReplyCode {
        /// The reply code.
        code: u8,
        /// Ticks after it.
        delay: Ticks,
    },
}

/// A fault script line that cannot be read: its line number and what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct ScriptError {
    /// 1-based line.
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for ScriptError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "fault script line {}: {}", self.line, self.message)
    }
}

impl std::error::Error for ScriptError {}

/// Parses a fault script: one fault per line, `#` comments.
///
/// ```text
/// # when          fault            arguments
/// at 1500         power-off        fpu 12        # ms of virtual time
/// at 1500         power-off        bus 1 3       # gateway 1, bus 3
/// on 25           power-off        gateway 1     # when the first reply with code 25 arrives
/// on 2+1500       power-on         gateway 1     # 1.5 s after the first EXECUTE reply
/// at 3000         power-on         grid
/// at 2500         contact          3 4           # FPUs 3 and 4 touch; `release 3 4` parts them
/// at 2000         stuck            5 beta        # `unstick 5 beta`
/// at 2000         step-loss        6 alpha 10    # every 10th step lost; 0 ends it
/// at 0            frame-loss       2 0.1         # global bus 2, probability
/// at 0            corruption       2 0.01
/// at 0            broken-trigger   2             # `mend-trigger 2`
/// at 0            trigger-delay    1 500         # extra µs on the line to gateway 1
/// at 4000         can-overflow     7
/// at 5000         tcp-disconnect   0
/// ```
///
/// This checks the syntax only; [`crate::parse_script_for`] also refuses faults that
/// cannot happen on a given grid.
pub fn parse_script(text: &str) -> Result<Vec<(Trigger, Fault)>, ScriptError> {
    Ok(parse_numbered(text)?
        .into_iter()
        .map(|(_, t, f)| (t, f))
        .collect())
}

/// [`parse_script`] with each fault's 1-based line.
pub(crate) fn parse_numbered(text: &str) -> Result<Vec<(usize, Trigger, Fault)>, ScriptError> {
    let mut out = Vec::new();
    // (A leading byte-order mark is not part of the first line.)
    let text = focal_plane::text::strip_bom(text);
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let err = |message: String| ScriptError { line, message };
        let body = raw.split('#').next().unwrap_or("").trim();
        if body.is_empty() {
            continue;
        }
        let w: Vec<&str> = body.split_whitespace().collect();
        if w.len() < 3 {
            return Err(err(format!(
                "expected `at MS FAULT …` or `on CODE FAULT …`, got `{body}`"
            )));
        }
        let num = |k: usize, what: &str| -> Result<u64, ScriptError> {
            w.get(k)
                .ok_or_else(|| err(format!("missing {what}")))?
                .parse::<u64>()
                .map_err(|_| err(format!("{what} `{}` is not a whole number", w[k])))
        };
        // A period stored in 32 bits: a larger number is an error, never cut to 32 bits
        // (4294967297 would become 1, 4294967296 would end the fault).
        let num32 = |k: usize, what: &str| -> Result<u32, ScriptError> {
            let v = num(k, what)?;
            u32::try_from(v)
                .map_err(|_| err(format!("{what} {v} is too large (at most {})", u32::MAX)))
        };
        let prob = |k: usize| -> Result<f64, ScriptError> {
            let v: f64 = w
                .get(k)
                .ok_or_else(|| err("missing probability".into()))?
                .parse()
                .map_err(|_| err(format!("probability `{}` is not a number", w[k])))?;
            if (0.0..=1.0).contains(&v) {
                Ok(v)
            } else {
                Err(err(format!("probability {v} outside 0..1")))
            }
        };
        let arm = |k: usize| match w.get(k).copied() {
            Some("alpha") => Ok(0),
            Some("beta") => Ok(1),
            other => Err(err(format!("arm must be alpha or beta, not {other:?}"))),
        };
        let trigger = match w[0] {
            "at" => Trigger::At(
                num(1, "time (ms)")?
                    .checked_mul(10_000)
                    .ok_or_else(|| err(format!("time {} ms is too large", w[1])))?,
            ),
            "on" => {
                // `on CODE` or `on CODE+MS`.
                let (code, delay) = match w[1].split_once('+') {
                    Some((c, d)) => (c, Some(d)),
                    None => (w[1], None),
                };
                let code = match code.parse::<u64>() {
                    Ok(c @ 0..=31) => c as u8,
                    _ => return Err(err(format!("reply code `{code}` is not a 5-bit code"))),
                };
                match delay {
                    None => Trigger::OnReplyCode(code),
                    Some(d) => Trigger::AfterReplyCode {
                        code,
                        delay: d
                            .parse::<u64>()
                            .ok()
                            .and_then(|ms| ms.checked_mul(10_000))
                            .ok_or_else(|| {
                                err(format!("delay `{d}` is not a whole number of ms"))
                            })?,
                    },
                }
            }
            other => return Err(err(format!("`{other}`: a line starts with `at` or `on`"))),
        };
        let scope = |k: usize| -> Result<Scope, ScriptError> {
            match w.get(k).copied() {
                Some("fpu") => Ok(Scope::Fpu(num(k + 1, "FPU")? as usize)),
                Some("bus") => Ok(Scope::Bus(
                    num(k + 1, "gateway")? as usize,
                    num(k + 2, "bus")? as usize,
                )),
                Some("gateway") => Ok(Scope::Gateway(num(k + 1, "gateway")? as usize)),
                Some("grid") => Ok(Scope::Grid),
                other => Err(err(format!(
                    "scope must be fpu N, bus G B, gateway G or grid, not {other:?}"
                ))),
            }
        };
        let fault = match w[2] {
            "power-off" => Fault::PowerOff(scope(3)?),
            "power-on" => Fault::PowerOn(scope(3)?),
            "contact" | "release" => Fault::ForceContact {
                a: num(3, "FPU")? as usize,
                b: num(4, "FPU")? as usize,
                on: w[2] == "contact",
            },
            "stuck" | "unstick" => Fault::StuckMotor {
                fpu: num(3, "FPU")? as usize,
                arm: arm(4)?,
                on: w[2] == "stuck",
            },
            "step-loss" => Fault::StepLoss {
                fpu: num(3, "FPU")? as usize,
                arm: arm(4)?,
                every: num32(5, "period")?,
            },
            "frame-loss" => Fault::FrameLoss {
                bus: num(3, "bus")? as usize,
                probability: prob(4)?,
            },
            "corruption" => Fault::FrameCorruption {
                bus: num(3, "bus")? as usize,
                probability: prob(4)?,
            },
            "broken-trigger" | "mend-trigger" => Fault::BrokenTriggerLine {
                gateway: num(3, "gateway")? as usize,
                on: w[2] == "broken-trigger",
            },
            "trigger-delay" => Fault::TriggerDelay {
                gateway: num(3, "gateway")? as usize,
                ticks: num(4, "delay (µs)")?
                    .checked_mul(10)
                    .ok_or_else(|| err(format!("delay {} µs is too large", w[4])))?,
            },
            "tcp-disconnect" => Fault::TcpDisconnect {
                gateway: num(3, "gateway")? as usize,
            },
            "can-overflow" => Fault::CanOverflow {
                fpu: num(3, "FPU")? as usize,
            },
            other => return Err(err(format!("unknown fault `{other}`"))),
        };
        out.push((line, trigger, fault));
    }
    Ok(out)
}

/// The parts of a grid that faults act on, whichever backend carries the buses.
pub(crate) struct Plant<'a> {
    pub now: Ticks,
    pub nodes: &'a mut [Node],
    pub world: &'a mut World,
    pub gateways: &'a mut [Gateway],
    pub config: &'a mut GridConfig,
    pub disconnects: &'a mut Vec<usize>,
}

impl Plant<'_> {
    fn scope(&self, scope: Scope) -> Vec<usize> {
        let n = self.nodes.len();
        match scope {
            Scope::Fpu(i) => vec![i],
            Scope::Bus(g, b) => (0..n)
                .filter(|&i| self.nodes[i].gateway == g && self.nodes[i].bus == b)
                .collect(),
            Scope::Gateway(g) => (0..n).filter(|&i| self.nodes[i].gateway == g).collect(),
            Scope::Grid => (0..n).collect(),
        }
    }

    /// Whether every FPU, gateway and arm a fault names exists here.
    fn names_valid(&self, fault: &Fault) -> bool {
        let (n, g) = (self.nodes.len(), self.gateways.len());
        match *fault {
            Fault::ForceContact { a, b, .. } => a < n && b < n,
            Fault::PowerOff(scope) | Fault::PowerOn(scope) => match scope {
                Scope::Fpu(i) => i < n,
                Scope::Bus(gw, _) | Scope::Gateway(gw) => gw < g,
                Scope::Grid => true,
            },
            Fault::StuckMotor { fpu, arm, .. } | Fault::StepLoss { fpu, arm, .. } => {
                fpu < n && arm < 2
            }
            Fault::CanOverflow { fpu } => fpu < n,
            Fault::BrokenTriggerLine { gateway, .. }
            | Fault::TriggerDelay { gateway, .. }
            | Fault::TcpDisconnect { gateway } => gateway < g,
            Fault::FrameLoss { .. } | Fault::FrameCorruption { .. } => true,
        }
    }

    /// Applies a fault; returns it back if it concerns the bus model (frame loss and
    /// corruption), which only the in-process backend has. A fault naming an FPU, arm or
    /// gateway this grid does not have changes nothing and is logged.
    pub fn apply(self, fault: Fault) -> Option<Fault> {
        if !self.names_valid(&fault) {
            tracing::warn!(
                ?fault,
                "fault names an FPU or gateway this grid does not have; ignored"
            );
            return None;
        }
        match fault {
            Fault::ForceContact { a, b, on } => {
                if !self.world.force_contact(a, b, on) {
                    tracing::warn!(
                        a,
                        b,
                        "contact fault between FPUs that are not neighbours; ignored"
                    );
                }
            }
            Fault::PowerOff(scope) => {
                for i in self.scope(scope) {
                    self.nodes[i].power_off();
                }
                let gateways: Vec<usize> = match scope {
                    Scope::Gateway(g) => vec![g],
                    Scope::Grid => (0..self.gateways.len()).collect(),
                    _ => vec![],
                };
                for g in gateways {
                    // Its stored SYNC configuration goes with its power.
                    self.gateways[g] = Gateway::new(g, self.config.timing);
                }
            }
            Fault::PowerOn(scope) => {
                for i in self.scope(scope) {
                    if self.nodes[i].firmware.is_none() {
                        self.nodes[i].power_on(self.now, &self.config.switches);
                    }
                }
            }
            Fault::StuckMotor { fpu, arm, on } => self.nodes[fpu].physical.stuck[arm] = on,
            Fault::StepLoss { fpu, arm, every } => self.nodes[fpu].physical.lose_every[arm] = every,
            Fault::BrokenTriggerLine { gateway, on } => {
                self.config.broken_line[gateway.min(2)] = on
            }
            Fault::TriggerDelay { gateway, ticks } => {
                self.config.extra_line_delay[gateway.min(2)] = ticks
            }
            Fault::CanOverflow { fpu } => {
                if let Some(fw) = self.nodes[fpu].firmware.as_mut() {
                    fw.note_hardware_overflow();
                }
            }
            Fault::TcpDisconnect { gateway } => {
                // Whatever was on its way to the client is lost with the connection.
                self.gateways[gateway].take_client_bytes();
                self.disconnects.push(gateway);
            }
            f @ (Fault::FrameLoss { .. } | Fault::FrameCorruption { .. }) => return Some(f),
        }
        None
    }
}
