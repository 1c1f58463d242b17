//! The thread pool every call runs on, and the one way work leaves the GIL: [`compute`]
//! releases it, runs the closure on the pool and turns a panic into a Python exception.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{Arc, RwLock};

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use rayon::{ThreadPool, ThreadPoolBuilder};

/// The pool of the calls to come; `None` until the first call (or `set_threads`) builds it.
static POOL: RwLock<Option<Arc<ThreadPool>>> = RwLock::new(None);

fn build(threads: usize) -> PyResult<ThreadPool> {
    ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("lmc-sph-{i}"))
        .build()
        .map_err(|e| PyRuntimeError::new_err(format!("cannot start the thread pool: {e}")))
}

/// The current pool (built with rayon's default thread count on first use: the
/// `RAYON_NUM_THREADS` environment variable, else one thread per logical CPU).
fn pool() -> PyResult<Arc<ThreadPool>> {
    if let Some(p) = POOL.read().unwrap_or_else(|e| e.into_inner()).as_ref() {
        return Ok(p.clone());
    }
    let mut slot = POOL.write().unwrap_or_else(|e| e.into_inner());
    if slot.is_none() {
        *slot = Some(Arc::new(build(0)?));
    }
    Ok(slot.as_ref().expect("set above").clone())
}

/// Sets the number of threads of every later call (0: rayon's default); calls already
/// running finish on the pool they started on.
#[pyfunction]
pub fn set_threads(threads: usize) -> PyResult<()> {
    let new = Arc::new(build(threads)?);
    *POOL.write().unwrap_or_else(|e| e.into_inner()) = Some(new);
    Ok(())
}

/// The number of threads the next call runs on.
#[pyfunction]
pub fn threads() -> PyResult<usize> {
    Ok(pool()?.current_num_threads())
}

/// Runs `f` on the pool with the GIL released; a panic inside becomes a `RuntimeError`
/// (an internal error: every input is checked before it reaches code that can panic).
pub fn compute<T, F>(py: Python<'_>, f: F) -> PyResult<T>
where
    T: Send,
    F: FnOnce() -> T + Send,
{
    let pool = pool()?;
    py.detach(move || catch_unwind(AssertUnwindSafe(|| pool.install(f))))
        .map_err(|payload| {
            let msg = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "no message".into());
            PyRuntimeError::new_err(format!("lmc_sph internal error (a Rust panic): {msg}"))
        })
}

/// A `ValueError` with `msg`.
pub fn value_error(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

/// Panics on the pool with `message`: the test of [`compute`]'s guard (a `RuntimeError`).
#[pyfunction]
pub fn _panic_for_tests(py: Python<'_>, message: String) -> PyResult<()> {
    compute(py, move || panic!("{message}"))
}
