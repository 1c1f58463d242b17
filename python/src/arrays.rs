//! numpy arrays in and out: float64 input checked for dtype and shape (a `ValueError`
//! naming the argument), C-contiguous input read in place, output handed over without a copy.

use numpy::ndarray::Array2;
use numpy::{
    dtype, PyArray1, PyArray2, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn,
    PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::pool::value_error;

/// A float64 array given by the caller: read in place when C-contiguous, else copied in
/// row-major order.
pub struct Floats<'py> {
    /// The shape.
    pub shape: Vec<usize>,
    data: Data<'py>,
}

enum Data<'py> {
    Borrowed(PyReadonlyArrayDyn<'py, f64>),
    Owned(Vec<f64>),
}

impl Floats<'_> {
    /// The entries in row-major order.
    pub fn slice(&self) -> &[f64] {
        match &self.data {
            Data::Borrowed(a) => a.as_slice().expect("checked C-contiguous"),
            Data::Owned(v) => v,
        }
    }
}

/// `obj` (a numpy array or anything `numpy.asarray` takes) as float64; any other dtype is a
/// `ValueError` (no silent conversion of integers or lower precision).
pub fn floats<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<Floats<'py>> {
    let py = obj.py();
    let arr: Bound<'py, PyUntypedArray> = match obj.cast::<PyUntypedArray>() {
        Ok(a) => a.clone(),
        Err(_) => py
            .import("numpy")?
            .call_method1("asarray", (obj,))?
            .cast_into::<PyUntypedArray>()
            .map_err(|e| value_error(format!("{what}: not an array ({e})")))?,
    };
    if !arr.dtype().is_equiv_to(&dtype::<f64>(py)) {
        return Err(value_error(format!(
            "{what} must have dtype float64, got {}",
            arr.dtype()
        )));
    }
    let typed = arr
        .cast_into::<PyArrayDyn<f64>>()
        .map_err(|e| value_error(format!("{what}: {e}")))?;
    let ro = typed
        .try_readonly()
        .map_err(|e| value_error(format!("{what}: {e}")))?;
    let shape = ro.shape().to_vec();
    let data = if typed.is_c_contiguous() {
        Data::Borrowed(ro)
    } else {
        Data::Owned(ro.as_array().iter().copied().collect())
    };
    Ok(Floats { shape, data })
}

/// A block of `n` rows: shape (n,) is one column, (n, k) is k columns. Returns the
/// number of columns.
pub fn columns(x: &Floats<'_>, n: usize, what: &str) -> PyResult<usize> {
    match x.shape[..] {
        [m] if m == n => Ok(1),
        [m, k] if m == n && k >= 1 => Ok(k),
        _ => Err(value_error(format!(
            "{what} must have shape ({n},) or ({n}, k) with k >= 1, got {:?}",
            x.shape
        ))),
    }
}

/// One value per particle: a number (the same for all) or an array of shape (n,).
pub fn per_particle(obj: &Bound<'_, PyAny>, n: usize, what: &str) -> PyResult<Vec<f64>> {
    if let Ok(x) = obj.extract::<f64>() {
        return Ok(vec![x; n]);
    }
    let a = floats(obj, what)?;
    if a.shape[..] != [n] {
        return Err(value_error(format!(
            "{what} must be a number or have shape ({n},), got {:?}",
            a.shape
        )));
    }
    Ok(a.slice().to_vec())
}

/// `values` (n * k entries, row-major) as an array of the shape given: (n,) or (n, k);
/// the vector's memory becomes the array's.
pub fn block_out<'py>(
    py: Python<'py>,
    values: Vec<f64>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    Ok(match *shape {
        [_] => PyArray1::from_vec(py, values).into_any(),
        [n, k] => {
            let a = Array2::from_shape_vec((n, k), values)
                .map_err(|e| value_error(format!("internal shape error: {e}")))?;
            PyArray2::from_owned_array(py, a).into_any()
        }
        _ => return Err(value_error(format!("unsupported shape {shape:?}"))),
    })
}
