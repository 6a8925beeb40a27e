//! The controller's side of the view: what it believes (the FPS states, each FPU's
//! tracked interval, UNKNOWN and fixed FPUs) and its journal, through the controller's
//! own [`Watch`] hook.

use std::sync::Arc;

use axum::body::Bytes;
use controller::control::{Snapshot, Watch};
use focal_plane::kinematics::ArmAngles;
use serde_json::json;

use super::frame::{TrackedEnds, encode_tracked};
use super::hub::{Hub, Msg};
use super::log::Entry;

/// Hands the controller's beliefs to the browsers.
pub struct ControllerView(pub Arc<Hub>);

impl Watch for ControllerView {
    fn changed(&mut self, s: &Snapshot) {
        let hub = &self.0;
        let mut state = hub.state.lock().expect("hub lock");
        let fps = json!({
            "t": "fps",
            "line": fps_app::report::words::fps_states(&s.status),
            "flags": s.status,
        })
        .to_string();
        hub.send(Msg::Text(fps.clone()));
        state.fps = Some(fps);
        let Some(att) = state.grid.as_mut() else {
            return;
        };
        att.beliefs = Some(s.fpus.iter().map(|t| (t.unknown, t.fixed)).collect());
        let ends: Vec<TrackedEnds> = s
            .fpus
            .iter()
            .zip(&att.arms)
            .map(|(t, arms)| {
                let at = |alpha: f64, beta: f64| {
                    let a = ArmAngles { alpha, beta };
                    [arms.elbow(a), arms.fibre(a)]
                };
                let (lo, hi) = match (t.alpha, t.beta) {
                    (Some(a), Some(b)) => (at(a.lo, b.lo), at(a.hi, b.hi)),
                    _ => (at(0.0, 0.0), at(0.0, 0.0)),
                };
                TrackedEnds {
                    held: t.alpha.is_some() && t.beta.is_some(),
                    unknown: t.unknown,
                    fixed: t.fixed,
                    lo,
                    hi,
                }
            })
            .collect();
        let tracked = Bytes::from(encode_tracked(&ends));
        hub.send(Msg::Binary(tracked.clone()));
        let now = att.grid.lock().expect("grid lock").now;
        state.tracked = Some(tracked);
        if !s.line.is_empty() {
            // The controller works again: planning (if it was) is over.
            hub.end_phase(&mut state, now as f64 / 1e7);
            let entry = Entry {
                t: now as f64 / 1e7,
                kind: "ctl",
                text: s.line.clone(),
                count: 1,
            };
            hub.log(&mut state, vec![entry]);
        }
    }
}
