//! Rust buffers lent to numpy without a copy: the array's base object is the Python object
//! that owns the buffer, and the array is read-only, so the buffer neither moves nor changes
//! while numpy can see it.

use numpy::PyArray1;
use numpy::ndarray::ArrayView1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

/// `data`, owned by `owner`, as a read-only numpy array of `shape` (row-major) whose base is
/// `owner`.
///
/// `owner` must be a frozen pyclass that owns `data` and never changes it: then the buffer
/// stays where it is for as long as `owner` lives, which numpy guarantees by holding `owner`
/// as the array's base.
#[allow(unsafe_code)]
pub fn borrowed<'py>(
    owner: &Bound<'py, PyAny>,
    data: &[f64],
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    let view = ArrayView1::from(data);
    // SAFETY: `data` is a buffer of the frozen `owner` (see above), immutable and never
    // reallocated while `owner` lives; numpy keeps `owner` alive as the array's base.
    let flat = unsafe { PyArray1::borrow_from_array(&view, owner.clone()) };
    let kwargs = PyDict::new(owner.py());
    kwargs.set_item("write", false)?;
    flat.call_method("setflags", (), Some(&kwargs))?;
    if shape.len() == 1 {
        return Ok(flat.into_any());
    }
    // A reshape of a contiguous array is a view of the same buffer.
    flat.call_method1("reshape", PyTuple::new(owner.py(), shape)?)
}

/// `data` copied into a new numpy array of `shape` (row-major): for series the run does not
/// hold contiguously (each vein's rows).
pub fn copied<'py>(
    py: Python<'py>,
    data: Vec<f64>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    let flat = PyArray1::from_vec(py, data);
    flat.call_method1("reshape", PyTuple::new(py, shape)?)
}
