//! Values as a person reads them: step positions with their angles, the FPS flags by the
//! names of seed Table 2, recorded CAN frames decoded. The command line prints these
//! instead of Rust's `Debug` forms (`Some([3417, 1686])`, `FpsStatus { … }`), which an
//! operator would have to decode by hand.

use controller::fps::FpsStatus;
use focal_plane::canmap::BUSES_PER_GATEWAY;
use focal_plane::kinematics::{alpha_deg, beta_deg};
use fpu_firmware::wire::{FpuState, Identifier, Priority, Reply, RequestFrame};

/// A position in steps from the datum, with its motor angles: "alpha 3417 steps
/// (−119.9°), beta 1686 steps (+28.1°)".
pub fn steps(p: [i32; 2]) -> String {
    format!(
        "alpha {} steps ({:+.1}°), beta {} steps ({:+.1}°)",
        p[0],
        alpha_deg(p[0]),
        p[1],
        beta_deg(p[1])
    )
}

/// The flags of seed Table 2 by their names, each either way: "INITIALISED, KNOWN, SAFE,
/// cannot calibrate, CAN REVERSE".
pub fn fps_states(s: &FpsStatus) -> String {
    [
        if s.initialised {
            "INITIALISED"
        } else {
            "NOT INITIALISED"
        },
        if s.known { "KNOWN" } else { "UNKNOWN" },
        if s.safe { "SAFE" } else { "UNSAFE" },
        if s.can_calibrate {
            "CAN CALIBRATE"
        } else {
            "cannot calibrate"
        },
        if s.can_reverse {
            "CAN REVERSE"
        } else {
            "cannot reverse"
        },
    ]
    .join(", ")
}

/// The driver's refusal of a step count that does not fit the wire's 14-bit field
/// (driver id, segment, steps), in words.
pub fn oversized_step((fpu, segment, steps): (usize, usize, i32)) -> String {
    format!("upload: FPU (driver id) {fpu}, segment {segment}: {steps} steps do not fit a segment")
}

/// An FPU state by its name in the spec (§4.5): `AT_DATUM`, `OBSTACLE_ERROR`.
pub fn state(s: FpuState) -> String {
    let mut out = String::new();
    for (k, c) in format!("{s:?}").chars().enumerate() {
        if c.is_uppercase() && k > 0 {
            out.push('_');
        }
        out.push(c.to_ascii_uppercase());
    }
    out
}

/// Simulator ticks per millisecond (100 ns ticks).
const TICKS_PER_MS: f64 = 10_000.0;

/// A recorded frame (time in ticks, global bus, raw identifier, payload: a
/// `record::Frame`) in words: when, where, which node and what it says; undecodable
/// payloads as hex bytes.
pub fn frame(f: &(u64, usize, u16, Vec<u8>)) -> String {
    let (t, bus, raw, payload) = f;
    let at = format!(
        "at {:.4} ms on gateway {} bus {}",
        *t as f64 / TICKS_PER_MS,
        bus / BUSES_PER_GATEWAY,
        bus % BUSES_PER_GATEWAY
    );
    let bytes: Vec<String> = payload.iter().map(|b| format!("{b:02x}")).collect();
    let bytes = format!("bytes [{}]", bytes.join(" "));
    let Ok(id) = Identifier::from_raw(*raw) else {
        return format!("{at}: identifier {raw:#05x} (no FPU), {bytes}");
    };
    let node = id.node.get();
    let from_fpu = id.priority == Priority::RESPONSE || id.priority == Priority::WARNING;
    let what = if from_fpu {
        match Reply::parse(payload) {
            Ok(r) => {
                let name = match (r.command(), r.message()) {
                    (Some(c), _) => format!("reply to {c:?}"),
                    (_, Some(m)) => format!("message {m:?}"),
                    _ => format!("code {}", r.code),
                };
                let state = r.state_and_error().map_or(String::new(), |(s, e)| {
                    format!(", state {s:?}, error {e:?}")
                });
                format!("from CAN id {node}: {name} (seq {}){state}", r.seq)
            }
            Err(_) => format!("from CAN id {node}: undecodable reply"),
        }
    } else if node == 0 {
        match RequestFrame::parse(payload) {
            Ok(r) => format!("broadcast: {:?} (seq {})", r.request.code(), r.seq),
            Err(_) => "broadcast: undecodable request".into(),
        }
    } else {
        match RequestFrame::parse(payload) {
            Ok(r) => format!("to CAN id {node}: {:?} (seq {})", r.request.code(), r.seq),
            Err(_) => format!("to CAN id {node}: undecodable request"),
        }
    };
    format!("{at}, {what}, {bytes}")
}

/// A frame or its absence ("no frame": one run ended earlier).
pub fn maybe_frame(f: Option<&(u64, usize, u16, Vec<u8>)>) -> String {
    f.map_or_else(|| "no frame (the run ended)".into(), frame)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_name_both_arms_with_their_angles() {
        let s = steps([3417, 1686]);
        assert!(s.starts_with("alpha 3417 steps ("), "{s}");
        assert!(s.contains("beta 1686 steps ("), "{s}");
        assert!(!s.contains('['), "{s}");
    }

    #[test]
    fn an_oversized_step_names_fpu_segment_and_count() {
        assert_eq!(
            oversized_step((3, 7, 9000)),
            "upload: FPU (driver id) 3, segment 7: 9000 steps do not fit a segment"
        );
    }

    #[test]
    fn fpu_states_use_the_spec_names() {
        assert_eq!(state(FpuState::AtDatum), "AT_DATUM");
        assert_eq!(state(FpuState::ObstacleError), "OBSTACLE_ERROR");
        assert_eq!(state(FpuState::Uninitialized), "UNINITIALIZED");
    }

    #[test]
    fn fps_states_use_table_2_names() {
        let s = fps_states(&FpsStatus {
            initialised: false,
            known: true,
            safe: true,
            can_calibrate: false,
            can_reverse: false,
            ..FpsStatus::default()
        });
        assert_eq!(
            s,
            "NOT INITIALISED, KNOWN, SAFE, cannot calibrate, cannot reverse"
        );
    }

    #[test]
    fn a_recorded_frame_reads_as_time_bus_node_and_command() {
        // A ping to CAN id 3 on global bus 6 (gateway 1 bus 1), 614050 ticks in.
        let ping = RequestFrame {
            seq: 6,
            request: fpu_firmware::wire::Request::PingFpu,
        }
        .emit();
        let f = (614050, 6, 3, ping.to_vec());
        let s = frame(&f);
        assert!(s.starts_with("at 61.4050 ms on gateway 1 bus 1"), "{s}");
        assert!(s.contains("to CAN id 3: PingFpu (seq 6)"), "{s}");
        assert!(!s.contains("Some("), "{s}");
    }
}
