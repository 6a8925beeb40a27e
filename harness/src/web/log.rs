//! The event log's entries and their message to the browsers: commands, error replies,
//! faults, contacts and the controller's journal, each with its virtual time.

use serde_json::json;

/// One line of the event log: virtual seconds, kind, text, how many times.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// Virtual seconds.
    pub t: f64,
    /// `cmd`, `err`, `fault`, `contact`, `ctl` (the controller's journal), `plan`
    /// (planning and verification, timed on the wall clock) or `run`.
    pub kind: &'static str,
    /// What happened.
    pub text: String,
    /// How many (commands are counted, the rest are 1).
    pub count: u64,
}

/// The log message: `{"t":"log","e":[[seconds, kind, text, count], …]}`.
pub fn log_message<'a>(entries: impl IntoIterator<Item = &'a Entry>) -> String {
    let e: Vec<_> = entries
        .into_iter()
        .map(|e| json!([(e.t * 1000.0).round() / 1000.0, e.kind, e.text, e.count]))
        .collect();
    json!({"t": "log", "e": e}).to_string()
}
