//! Asking a run to stop at its next communication-step boundary (what a first SIGINT or SIGTERM
//! does, see [`crate::process`]).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// A shared "please stop" flag: [`request`](Self::request) from anywhere (a signal-handling
/// thread); the master's loop checks it once per communication step (one atomic load) and
/// ends the run with [`MasterError::Stopped`](crate::master::MasterError::Stopped) after the
/// last whole step. Clones share the flag.
#[derive(Debug, Clone, Default)]
pub struct StopFlag(Arc<AtomicBool>);

impl StopFlag {
    /// A flag that is not raised.
    pub fn new() -> Self {
        Self::default()
    }

    /// Raise the flag: runs watching it stop at their next step boundary.
    pub fn request(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// Whether the flag has been raised.
    #[inline]
    pub fn is_requested(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}
