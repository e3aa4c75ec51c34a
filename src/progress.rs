//! Progress counters the long-running kernels advance and a front end may display.

use std::sync::atomic::{AtomicU64, Ordering};

/// A shared counter of work done out of a total; kernels only ever add to `done`.
#[derive(Debug, Default)]
pub struct Progress {
    done: AtomicU64,
    total: AtomicU64,
}

impl Progress {
    /// A fresh counter.
    pub fn new() -> Progress {
        Progress::default()
    }

    /// Starts a new phase of `total` units.
    pub fn start(&self, total: u64) {
        self.done.store(0, Ordering::Relaxed);
        self.total.store(total, Ordering::Relaxed);
    }

    /// Records `n` more units done.
    pub fn add(&self, n: u64) {
        self.done.fetch_add(n, Ordering::Relaxed);
    }

    /// `(done, total)`.
    pub fn get(&self) -> (u64, u64) {
        (self.done.load(Ordering::Relaxed), self.total.load(Ordering::Relaxed))
    }
}

/// Adds to an optional progress counter.
pub(crate) fn tick(p: Option<&Progress>, n: u64) {
    if let Some(p) = p {
        p.add(n);
    }
}
