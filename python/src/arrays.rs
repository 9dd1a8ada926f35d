//! Owned vectors to numpy arrays without a copy, and numpy arrays to slices without one.

use numpy::ndarray::{Array, Dimension, IntoDimension};
use numpy::{PyArray, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::errors::value_error;

/// `values` (row-major) as a numpy array of `shape`; the vector becomes the array's buffer.
pub(crate) fn shaped<'py, T: numpy::Element, D: IntoDimension>(
    py: Python<'py>,
    values: Vec<T>,
    shape: D,
) -> PyResult<Bound<'py, PyArray<T, D::Dim>>> {
    let array: Array<T, D::Dim> = Array::from_shape_vec(shape.into_dimension(), values)
        .map_err(|e| value_error(format!("internal shape error: {e}")))?;
    Ok(PyArray::from_owned_array(py, array))
}

/// The number of rows and columns of a point array: (N, dims), or (dims,) for one point.
pub(crate) fn rows_and_columns<T: numpy::Element, D: Dimension>(
    array: &numpy::PyReadonlyArray<'_, T, D>,
    what: &str,
    columns: usize,
) -> PyResult<usize> {
    let shape = array.shape();
    let (rows, cols) = match shape {
        [c] => (1, *c),
        [r, c] => (*r, *c),
        _ => {
            return Err(value_error(format!(
                "{what} must be a 1-D or 2-D array, got {} dimensions",
                shape.len()
            )));
        }
    };
    if cols != columns {
        return Err(value_error(format!(
            "{what} must have {columns} column{} (one per input), got shape {shape:?}",
            if columns == 1 { "" } else { "s" }
        )));
    }
    Ok(rows)
}
