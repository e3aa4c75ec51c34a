//! Progress counters the long-running kernels advance and a front end may display, with a
//! cancel flag they check between blocks of work.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// A shared counter of work done out of a total; kernels only ever add to `done`.
///
/// Another thread may [`cancel`](Progress::cancel) the work: enumeration and sampling skip
/// their remaining blocks (each block is at most about a million frames) and return
/// [`Error::Cancelled`](crate::Error::Cancelled).
#[derive(Debug, Default)]
pub struct Progress {
    done: AtomicU64,
    total: AtomicU64,
    cancelled: AtomicBool,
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

    /// Asks the kernels using this counter to stop (it stays cancelled).
    pub fn cancel(&self) {
        self.cancelled.store(true, Ordering::Relaxed);
    }

    /// True once [`Progress::cancel`] was called.
    pub fn is_cancelled(&self) -> bool {
        self.cancelled.load(Ordering::Relaxed)
    }
}

/// True when an optional progress counter was cancelled.
pub(crate) fn cancelled(p: Option<&Progress>) -> bool {
    p.is_some_and(Progress::is_cancelled)
}

/// Adds to an optional progress counter.
pub(crate) fn tick(p: Option<&Progress>, n: u64) {
    if let Some(p) = p {
        p.add(n);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::enumerate::{EnumerateOptions, enumerate};
    use crate::grid::Spacing;
    use crate::manipulator::{Chain, Module, linspace};
    use crate::sample::{SampleOptions, sample};

    #[test]
    fn cancelled_work_stops_with_an_error() {
        let l = linspace(4, 0.15, 0.25);
        let chain = Chain::repeat(Module::truss("vgt", 0.2, &l, &l, &l, false).unwrap(), 4);
        let p = Progress::new();
        let eopts = EnumerateOptions { progress: Some(&p), ..EnumerateOptions::default() };
        let sopts = SampleOptions { samples: 1 << 22, progress: Some(&p), ..SampleOptions::default() };
        assert!(enumerate(&chain, Spacing::default(), &eopts).is_ok());
        assert!(sample(&chain, Spacing::default(), &sopts).is_ok());
        p.cancel();
        assert!(p.is_cancelled());
        assert!(matches!(enumerate(&chain, Spacing::default(), &eopts), Err(crate::Error::Cancelled)));
        assert!(matches!(sample(&chain, Spacing::default(), &sopts), Err(crate::Error::Cancelled)));
        // No block of work was done after the cancel.
        assert_eq!(p.get().0, 0);
    }
}
