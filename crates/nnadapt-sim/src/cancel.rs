//! Cancellation: a flag that a signal handler (Ctrl-C, SIGTERM) or another
//! thread sets, and that every run polls once per control period — so a run,
//! a batch or a study stops within a period, and nothing is left half-done
//! (the caller writes results only after runs return).

use std::sync::atomic::{AtomicBool, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);

/// Asks every run in progress to stop. Async-signal-safe (one atomic store).
pub fn request() {
    REQUESTED.store(true, Ordering::Relaxed);
}

/// Clears a request (before new work starts).
pub fn clear() {
    REQUESTED.store(false, Ordering::Relaxed);
}

/// Whether a stop was requested.
#[inline(always)]
pub fn requested() -> bool {
    REQUESTED.load(Ordering::Relaxed)
}

/// The signal name of the error a cancelled run returns.
pub const SIGNAL: &str = "interrupted";
