//! What the flows report progress through: the driver's progress channel (datum
//! searches, uploads, motions) and a spinner for work without steps (planning). The CLI
//! draws them as bars (`harness::progress`); [`Silent`] draws nothing.

use controller::driver::Progress as Step;
use tokio::sync::watch;

/// Where progress goes.
pub trait Progress: Send + Sync + std::fmt::Debug {
    /// Follows the driver's progress until the channel closes (the driver is dropped);
    /// called inside the tokio runtime.
    fn follow(&self, rx: watch::Receiver<Step>);
    /// A spinner for work without steps; [`Finish::finish`] it when done.
    fn spinner(&self, message: &'static str) -> Box<dyn Finish>;
}

/// A spinner to stop.
pub trait Finish {
    /// Stops it and clears it away.
    fn finish(self: Box<Self>);
}

/// No progress shown.
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;

impl Progress for Silent {
    fn follow(&self, _rx: watch::Receiver<Step>) {}

    fn spinner(&self, _message: &'static str) -> Box<dyn Finish> {
        Box::new(Silent)
    }
}

impl Finish for Silent {
    fn finish(self: Box<Self>) {}
}
