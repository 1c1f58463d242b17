//! Rust errors as Python exceptions: bad input is a `ValueError`, a solver or run that fails
//! is a `SolverError` (a `RuntimeError`) carrying the statistics so far in `.stats`.

use lmc_sph::error::Error;
use lmc_sph::solver::SolveStats;
use numpy::PyArray1;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

pyo3::create_exception!(
    lmc_sph,
    SolverError,
    PyRuntimeError,
    "A solve (or a run) that stopped without meeting its tolerance. `stats` holds the \
     statistics up to the stop (the dict `solve` returns), `None` where the failure had none."
);

/// The statistics of a solve as the dict `solve` returns.
pub fn stats_dict<'py>(py: Python<'py>, s: &SolveStats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("solver", &s.solver)?;
    d.set_item("precond", &s.precond)?;
    d.set_item("iterations", s.iterations)?;
    d.set_item("applications", s.operator_applications)?;
    d.set_item("precond_applications", s.precond_applications)?;
    d.set_item("setup_s", s.setup_seconds)?;
    d.set_item("solve_s", s.solve_seconds)?;
    d.set_item("true_residual", s.true_residual)?;
    d.set_item("true_residual_inf", s.true_residual_inf)?;
    d.set_item("reason", s.reason.map(|r| r.name()))?;
    d.set_item(
        "residual_history",
        PyArray1::from_slice(py, &s.residual_history),
    )?;
    Ok(d)
}

/// Whether an error is the caller's input (a `ValueError`) rather than a failure of the
/// computation.
fn is_bad_input(e: &Error) -> bool {
    matches!(
        e,
        Error::Empty
            | Error::LengthMismatch { .. }
            | Error::NonFinite { .. }
            | Error::NonPositive { .. }
            | Error::SupportTooLarge { .. }
            | Error::CannotWrap { .. }
            | Error::InvalidDomain(_)
            | Error::UnknownName { .. }
            | Error::InvalidParameter { .. }
            | Error::UnsupportedDimension { .. }
            | Error::Parse { .. }
    )
}

/// The statistics a failure carries: its own, or its cause's (a run stopped by a solve).
fn stats_of(e: &Error) -> Option<&SolveStats> {
    match e {
        Error::Solver { stats, .. } => Some(stats),
        Error::RunStopped { source, .. } => stats_of(source),
        _ => None,
    }
}

/// The Python exception of a Rust error, with the Rust message.
pub fn to_py(py: Python<'_>, e: Error) -> PyErr {
    let msg = e.to_string();
    if is_bad_input(&e) {
        return PyValueError::new_err(msg);
    }
    let err = SolverError::new_err(msg);
    let stats = stats_of(&e).map(|s| stats_dict(py, s)).transpose();
    // `stats` is always there: None where the failure carries none.
    match stats.and_then(|s| err.value(py).setattr("stats", s)) {
        Ok(()) => err,
        Err(other) => other,
    }
}

/// `Result` of the Rust crate into `PyResult`.
pub trait IntoPy<T> {
    /// Converts the error with [`to_py`].
    fn py_err(self, py: Python<'_>) -> PyResult<T>;
}

impl<T> IntoPy<T> for Result<T, Error> {
    fn py_err(self, py: Python<'_>) -> PyResult<T> {
        self.map_err(|e| to_py(py, e))
    }
}
