//! A stop request (Ctrl-C, SIGTERM, or a caller's) → the loop ends after its current cycle:
//! [`Stop`] is shared between whoever asks (the CLI's signal listener, a test) and the loop,
//! which waits on it between cycles and reports the end as [`Stopped`].

use std::sync::{Arc, Condvar, Mutex, PoisonError};
use std::time::Instant;

use super::cycle::WriteOutcome;

/// Why a run was stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopCause {
    /// SIGINT (Ctrl-C).
    Interrupt,
    /// SIGTERM (what a service manager sends to stop a service).
    Terminate,
    /// A caller of the library ([`Stop::request`] from its own code).
    Requested,
}

impl StopCause {
    /// The signal's number (2 for SIGINT, 15 for SIGTERM), `None` for [`StopCause::Requested`].
    pub fn signal_number(self) -> Option<u8> {
        match self {
            StopCause::Interrupt => Some(2),
            StopCause::Terminate => Some(15),
            StopCause::Requested => None,
        }
    }

    /// The signal's name (`SIGINT`, `SIGTERM`), or `a stop request`.
    pub fn label(self) -> &'static str {
        match self {
            StopCause::Interrupt => "SIGINT",
            StopCause::Terminate => "SIGTERM",
            StopCause::Requested => "a stop request",
        }
    }
}

/// A stop request shared between threads: clones are the same request. The first cause
/// asked for is kept.
#[derive(Clone, Debug, Default)]
pub struct Stop {
    inner: Arc<Inner>,
}

#[derive(Debug, Default)]
struct Inner {
    cause: Mutex<Option<StopCause>>,
    wake: Condvar,
}

impl Stop {
    /// A request that nobody has made yet.
    pub fn new() -> Self {
        Stop::default()
    }

    /// Asks the loop to stop (and wakes it if it is waiting for its next cycle).
    pub fn request(&self, cause: StopCause) {
        let mut held = self
            .inner
            .cause
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        held.get_or_insert(cause);
        self.inner.wake.notify_all();
    }

    /// The cause, once a stop was asked for.
    pub fn requested(&self) -> Option<StopCause> {
        *self
            .inner
            .cause
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
    }

    /// Waits until `deadline` or a stop request, whichever comes first; returns the request's
    /// cause if there was one.
    pub fn wait_until(&self, deadline: Instant) -> Option<StopCause> {
        let mut held = self
            .inner
            .cause
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        loop {
            if held.is_some() {
                return *held;
            }
            let now = Instant::now();
            if now >= deadline {
                return None;
            }
            // A spurious wake-up or a timeout goes round the loop again.
            held = self
                .inner
                .wake
                .wait_timeout(held, deadline - now)
                .unwrap_or_else(PoisonError::into_inner)
                .0;
        }
    }
}

/// Clones are equal: they are the same request.
impl PartialEq for Stop {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.inner, &other.inner)
    }
}

/// How a stopped run ended.
#[derive(Clone, Debug, PartialEq)]
pub struct Stopped {
    /// Why.
    pub cause: StopCause,
    /// The cycles that ran (and are in the trace), all of them complete.
    pub cycles: u64,
    /// The write of the safe input and the `stopped` status after the last cycle: `None`
    /// when `[stop] write_safe = false`, [`WriteOutcome::NotSent`] without a connection.
    pub safe_input: Option<WriteOutcome>,
}
