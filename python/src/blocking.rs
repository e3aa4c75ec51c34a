//! Long calls: off the GIL, on a worker thread, interruptible with Ctrl-C.

use crate::errors::to_py;
use pyo3::prelude::*;
use std::sync::mpsc::{RecvTimeoutError, channel};
use std::time::Duration;
use wsdensity::progress::Progress;

/// How often the waiting thread looks for pending signals (Ctrl-C).
const POLL: Duration = Duration::from_millis(20);

/// Runs `work` on a worker thread and waits for it with the GIL released, checking for
/// signals every [`POLL`].
///
/// When a signal handler raises (Ctrl-C: `KeyboardInterrupt`), the work's [`Progress`] is
/// cancelled — enumeration and sampling stop within one block of work, other steps at their
/// end — the worker is joined, its result dropped, and the handler's exception returned: an
/// interrupted call returns nothing and writes nothing (writers commit only when not
/// cancelled). Signals are checked before any work starts, too. A panic in the worker is
/// resumed here (pyo3 turns it into `PanicException`).
///
/// # Errors
/// The signal handler's exception, or the library's error mapped by [`to_py`].
pub fn run<T, F>(py: Python<'_>, work: F) -> PyResult<T>
where
    T: Send,
    F: FnOnce(&Progress) -> wsdensity::Result<T> + Send,
{
    py.check_signals()?;
    let progress = Progress::new();
    let outcome = std::thread::scope(|scope| {
        let (done_tx, mut done_rx) = channel::<()>();
        let p = &progress;
        let worker = scope.spawn(move || {
            let r = work(p);
            let _ = done_tx.send(());
            r
        });
        loop {
            // A receiver is Send but not Sync: move it into the GIL-free closure and back.
            let (got, rx) = py.detach(move || (done_rx.recv_timeout(POLL), done_rx));
            done_rx = rx;
            match got {
                Ok(()) | Err(RecvTimeoutError::Disconnected) => break,
                Err(RecvTimeoutError::Timeout) => {
                    if let Err(interrupt) = py.check_signals() {
                        progress.cancel();
                        let _ = py.detach(|| worker.join());
                        return Err(interrupt);
                    }
                }
            }
        }
        match py.detach(|| worker.join()) {
            Ok(r) => Ok(r),
            Err(panic) => std::panic::resume_unwind(panic),
        }
    })?;
    outcome.map_err(|e| to_py(py, e))
}
