//! Progress bars on standard error (indicatif) for datum searches, uploads and motions —
//! read from the driver's progress channel — and a spinner for planning: the command
//! line's [`fps_app::progress::Progress`]. Nothing is drawn when standard error is not a
//! terminal.

use std::io::IsTerminal;
use std::sync::Arc;
use std::time::Duration;

use controller::driver::Progress;
use indicatif::{ProgressBar, ProgressStyle};
use tokio::sync::watch;

/// Bars on standard error.
#[derive(Debug, Clone, Copy)]
pub struct Bars;

impl fps_app::progress::Progress for Bars {
    fn follow(&self, rx: watch::Receiver<Progress>) {
        show(rx);
    }

    fn spinner(&self, message: &'static str) -> Box<dyn fps_app::progress::Finish> {
        Box::new(Spinner(spinner(message)))
    }
}

/// A spinner drawn by indicatif.
struct Spinner(ProgressBar);

impl fps_app::progress::Finish for Spinner {
    fn finish(self: Box<Self>) {
        self.0.finish_and_clear();
    }
}

/// [`Bars`] on a terminal, nothing otherwise.
pub fn bars() -> Arc<dyn fps_app::progress::Progress> {
    if wanted() {
        Arc::new(Bars)
    } else {
        Arc::new(fps_app::progress::Silent)
    }
}

/// Whether bars would be seen.
pub fn wanted() -> bool {
    std::io::stderr().is_terminal()
}

fn bar(p: &Progress) -> ProgressBar {
    let unit = if p.what == "upload" {
        "segments"
    } else {
        "FPUs"
    };
    let b = ProgressBar::new(p.total);
    b.set_style(
        ProgressStyle::with_template(&format!(
            "{{prefix:>7}} [{{bar:40}}] {{pos}}/{{len}} {unit} {{elapsed}}"
        ))
        .expect("a valid template")
        .progress_chars("=> "),
    );
    b.set_prefix(p.what);
    b
}

/// Draws the driver's progress until the channel closes (the driver is dropped).
pub fn show(mut rx: watch::Receiver<Progress>) -> tokio::task::JoinHandle<()> {
    tokio::spawn(async move {
        let mut current: Option<(&'static str, ProgressBar)> = None;
        while rx.changed().await.is_ok() {
            let p = *rx.borrow_and_update();
            if p.total == 0 {
                continue;
            }
            let same = current
                .as_ref()
                .is_some_and(|(w, b)| *w == p.what && b.length() == Some(p.total));
            if !same {
                if let Some((_, b)) = current.take() {
                    b.finish();
                }
                current = Some((p.what, bar(&p)));
            }
            if let Some((_, b)) = &current {
                b.set_position(p.done);
                if p.done >= p.total {
                    b.finish();
                }
            }
        }
    })
}

/// A spinner for work without steps (planning); `finish` it when done.
pub fn spinner(message: &'static str) -> ProgressBar {
    if !wanted() {
        return ProgressBar::hidden();
    }
    let s = ProgressBar::new_spinner();
    s.set_style(
        ProgressStyle::with_template("{spinner} {msg} {elapsed}").expect("a valid template"),
    );
    s.set_message(message);
    s.enable_steady_tick(Duration::from_millis(100));
    s
}
