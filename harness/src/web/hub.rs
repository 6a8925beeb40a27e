//! The view's shared state: what a browser that connects now is sent first (the layout,
//! targets, the controller's beliefs, the FPS states, the recent log, the latest frame),
//! and the broadcast channel every connected browser listens to.
//!
//! Lock order, to keep clear of deadlocks: the hub's state, then the grid, then the
//! tally. The grid's own task only ever takes the grid and then the tally.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Instant;

use axum::body::Bytes;
use serde_json::json;
use tokio::sync::broadcast;

use super::log::{Entry, log_message};
use super::sample::Attached;
use fps_app::pace::Pace;

/// Log entries a browser that connects late still gets.
const LOG_KEPT: usize = 400;
/// Messages a slow browser may fall behind by before it skips (it then misses frames,
/// never blocks the run).
const CHANNEL: usize = 512;

/// One message to the browsers.
#[derive(Debug, Clone)]
pub enum Msg {
    /// JSON.
    Text(String),
    /// A binary frame or tracked-interval message.
    Binary(Bytes),
}

/// What a late browser is sent first.
#[derive(Default)]
pub(super) struct State {
    /// The layout message of the grid attached last.
    pub hello: Option<String>,
    /// The targets message, once planned.
    pub targets: Option<String>,
    /// The controller's tracked intervals, once it runs.
    pub tracked: Option<Bytes>,
    /// The FPS states message.
    pub fps: Option<String>,
    /// The latest frame.
    pub last_frame: Option<Bytes>,
    /// The newest log entries.
    pub log: VecDeque<Entry>,
    /// The grid being watched.
    pub grid: Option<Attached>,
    /// A phase that shows no motion (planning), since when (wall clock).
    pub phase: Option<(String, Instant)>,
}

/// The phase message: `{"t":"phase","text":…,"elapsed_s":…}` (`text` null: over).
fn phase_message(phase: Option<&(String, Instant)>) -> String {
    match phase {
        Some((text, since)) => json!({
            "t": "phase",
            "text": text,
            "elapsed_s": since.elapsed().as_secs_f64(),
        }),
        None => json!({"t": "phase", "text": null}),
    }
    .to_string()
}

/// The hub.
pub struct Hub {
    pub(super) tx: broadcast::Sender<Msg>,
    pub(super) state: Mutex<State>,
    viewers: AtomicUsize,
    viewed: (Mutex<bool>, Condvar),
    /// The page's speed control.
    pub pace: Arc<Pace>,
}

impl Hub {
    /// A hub whose runs go at `speed` until a browser changes it.
    pub fn new(speed: f64) -> Hub {
        Hub {
            tx: broadcast::channel(CHANNEL).0,
            state: Mutex::new(State::default()),
            viewers: AtomicUsize::new(0),
            viewed: (Mutex::new(false), Condvar::new()),
            pace: Arc::new(Pace::new(speed)),
        }
    }

    /// Browsers connected now.
    pub fn viewers(&self) -> usize {
        self.viewers.load(Ordering::SeqCst)
    }

    /// A browser connected (the first one releases [`Hub::wait_for_viewer`]).
    pub(super) fn viewer_joined(&self) {
        self.viewers.fetch_add(1, Ordering::SeqCst);
        let (seen, cv) = &self.viewed;
        *seen.lock().expect("viewer lock") = true;
        cv.notify_all();
    }

    /// A browser left.
    pub(super) fn viewer_left(&self) {
        self.viewers.fetch_sub(1, Ordering::SeqCst);
    }

    /// Blocks until a browser has connected (at once if one has).
    pub fn wait_for_viewer(&self) {
        let (seen, cv) = &self.viewed;
        let mut s = seen.lock().expect("viewer lock");
        while !*s {
            s = cv.wait(s).expect("viewer lock");
        }
    }

    /// Sends to every connected browser (nobody listening is fine).
    pub(super) fn send(&self, m: Msg) {
        let _ = self.tx.send(m);
    }

    /// Adds log entries, sends them and keeps the newest for late browsers.
    pub(super) fn log(&self, state: &mut State, entries: Vec<Entry>) {
        if entries.is_empty() {
            return;
        }
        self.send(Msg::Text(log_message(&entries)));
        state.log.extend(entries);
        while state.log.len() > LOG_KEPT {
            state.log.pop_front();
        }
    }

    /// A phase begins in which nothing moves and the virtual clock may stand still
    /// (planning): the browsers show it and how long it has taken, and the log says so.
    pub(super) fn begin_phase(&self, state: &mut State, text: &str, entry: Entry) {
        state.phase = Some((text.to_string(), Instant::now()));
        self.send(Msg::Text(phase_message(state.phase.as_ref())));
        self.log(state, vec![entry]);
    }

    /// The phase (if any) is over at virtual second `t`: the log says how long it took.
    pub(super) fn end_phase(&self, state: &mut State, t: f64) {
        let Some((text, since)) = state.phase.take() else {
            return;
        };
        self.send(Msg::Text(phase_message(None)));
        let entry = Entry {
            t,
            kind: "plan",
            text: format!("{text}: done in {:.1} s", since.elapsed().as_secs_f64()),
            count: 1,
        };
        self.log(state, vec![entry]);
    }

    /// Everything a browser that connects now needs, in order.
    pub(super) fn greeting(&self) -> Vec<Msg> {
        let s = self.state.lock().expect("hub lock");
        let mut out = Vec::new();
        for text in [&s.hello, &s.targets, &s.fps].into_iter().flatten() {
            out.push(Msg::Text(text.clone()));
        }
        out.push(Msg::Text(
            json!({"t": "speed", "x": self.pace.speed()}).to_string(),
        ));
        if let Some(t) = &s.tracked {
            out.push(Msg::Binary(t.clone()));
        }
        if !s.log.is_empty() {
            out.push(Msg::Text(log_message(&s.log)));
        }
        if s.phase.is_some() {
            out.push(Msg::Text(phase_message(s.phase.as_ref())));
        }
        if let Some(f) = &s.last_frame {
            out.push(Msg::Binary(f.clone()));
        }
        out
    }
}
