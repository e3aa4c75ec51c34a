//! Numpy views of arrays owned by result objects.

use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A read-only numpy view of an array owned by `owner` (no copy; the view keeps `owner` alive).
pub fn view<'py, T: numpy::Element, D: ndarray::Dimension>(
    owner: Bound<'py, PyAny>,
    array: &ndarray::Array<T, D>,
) -> PyResult<Bound<'py, numpy::PyArray<T, D>>> {
    let py = owner.py();
    // SAFETY: `array` lives inside `owner`, a frozen pyclass whose arrays are never modified or
    // reallocated after construction, and the view holds a reference to `owner`.
    let arr = unsafe { numpy::PyArray::borrow_from_array(array, owner) };
    let kw = PyDict::new(py);
    kw.set_item("write", false)?;
    arr.call_method("setflags", (), Some(&kw))?;
    Ok(arr)
}
