//! The library's error enum mapped to Python exceptions.

use pyo3::exceptions::{PyKeyboardInterrupt, PyMemoryError, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use wsdensity::Error;

/// The Python exception for a library error, carrying the library's message unchanged:
///
/// * `MemoryError` — [`Error::TooMuchMemory`] (a refusal before allocating);
/// * `OSError` — [`Error::Io`], with `errno` (so `FileNotFoundError`, `PermissionError`, ...
///   are raised where the system gives a code) and `filename` set;
/// * `KeyboardInterrupt` — [`Error::Cancelled`];
/// * `RuntimeError` — [`Error::Render`] (a picture could not be drawn);
/// * `ValueError` — everything else: bad input (spec and series files, values, grids,
///   mismatched operands, too many configurations).
pub fn to_py(py: Python<'_>, e: Error) -> PyErr {
    let message = e.to_string();
    match e {
        Error::TooMuchMemory { .. } => PyMemoryError::new_err(message),
        Error::Cancelled => PyKeyboardInterrupt::new_err(message),
        Error::Render { .. } => PyRuntimeError::new_err(message),
        Error::Io { path, cause } => {
            let err = match cause.raw_os_error() {
                Some(errno) => PyOSError::new_err((errno, message)),
                None => PyOSError::new_err(message),
            };
            // Best effort: the message names the path already.
            let _ = err.value(py).setattr("filename", path.display().to_string());
            err
        }
        _ => PyValueError::new_err(message),
    }
}

/// `Result` of the library into `PyResult`.
pub trait IntoPy<T> {
    /// Maps the error with [`to_py`].
    fn py_err(self, py: Python<'_>) -> PyResult<T>;
}

impl<T> IntoPy<T> for wsdensity::Result<T> {
    fn py_err(self, py: Python<'_>) -> PyResult<T> {
        self.map_err(|e| to_py(py, e))
    }
}
