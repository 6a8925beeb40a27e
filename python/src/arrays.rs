//! numpy arrays out of the crates' vectors.

use numpy::{Element, PyArray1, PyArrayMethods};
use pyo3::prelude::*;

/// A 1-D array.
pub fn vec1<'py, T: Element>(py: Python<'py>, v: Vec<T>) -> Bound<'py, PyArray1<T>> {
    PyArray1::from_vec(py, v)
}

/// An array of shape `shape` from its elements in C order (`v.len()` must be the product).
pub fn shaped<'py, T: Element, const D: usize>(
    py: Python<'py>,
    v: Vec<T>,
    shape: [usize; D],
) -> PyResult<Bound<'py, PyAny>> {
    Ok(PyArray1::from_vec(py, v)
        .reshape(numpy::ndarray::IxDyn(&shape))?
        .into_any())
}

/// An `(n, 2)` array of pairs.
pub fn pairs<'py, T: Element + Copy>(py: Python<'py>, v: &[[T; 2]]) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<T> = v.iter().flatten().copied().collect();
    shaped(py, flat, [v.len(), 2])
}
