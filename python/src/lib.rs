//! Python bindings of lmc-sph (module `lmc_sph`, built by maturin): a configuration from numpy
//! arrays, the operator of Eq. (1) with scipy's `LinearOperator` interface, the assembled
//! matrix as `scipy.sparse.csr_matrix`, the Rust preconditioners and solvers, the test
//! configurations and the runs returning their summaries as dicts.
//!
//! Every call checks its input before any Rust code that could panic sees it, releases the
//! GIL while it computes ([`pool::compute`]), runs on one rayon pool whose size
//! `set_threads` sets, and maps the crate's errors to `ValueError` (bad input) or
//! `SolverError`, a `RuntimeError` carrying the solver's statistics ([`errors::to_py`]).

mod arrays;
mod config;
mod errors;
mod hydro;
mod operator;
mod pool;
mod problems;
mod runs;
mod solve;

use pyo3::prelude::*;

/// SPH with local mass conservation (Imaeda & Inutsuka): Eq. (1), A xdot = v, from Python.
///
/// `Configuration` (particles in a box with a kernel), its `operator()` (A or S applied by
/// the Rust code, scipy's LinearOperator interface) and `assemble()` (a
/// scipy.sparse.csr_matrix); `preconditioner()` (scipy's `M=`); `solve()`; the test
/// configurations `arrange`, `glass`, `shear_map`, `spatial_order`; the runs `run_shear`,
/// `run_sod`, `run_gresho`, `run_kh`, `run_ring`, `run_disc` (their summaries as dicts);
/// `set_threads`, `threads`. Bad input raises ValueError; a solve that stops short raises
/// SolverError (a RuntimeError) with its statistics in `.stats`.
#[pymodule]
fn lmc_sph(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<config::Configuration>()?;
    m.add_class::<operator::Operator>()?;
    m.add_class::<operator::Preconditioner>()?;
    m.add("SolverError", m.py().get_type::<errors::SolverError>())?;
    m.add_function(wrap_pyfunction!(operator::preconditioner, m)?)?;
    m.add_function(wrap_pyfunction!(solve::solve, m)?)?;
    m.add_function(wrap_pyfunction!(problems::arrange, m)?)?;
    m.add_function(wrap_pyfunction!(problems::glass, m)?)?;
    m.add_function(wrap_pyfunction!(problems::shear_map, m)?)?;
    m.add_function(wrap_pyfunction!(problems::spatial_order, m)?)?;
    m.add_function(wrap_pyfunction!(runs::run_shear, m)?)?;
    m.add_function(wrap_pyfunction!(hydro::run_sod, m)?)?;
    m.add_function(wrap_pyfunction!(hydro::run_gresho, m)?)?;
    m.add_function(wrap_pyfunction!(hydro::run_kh, m)?)?;
    m.add_function(wrap_pyfunction!(hydro::run_ring, m)?)?;
    m.add_function(wrap_pyfunction!(hydro::run_disc, m)?)?;
    m.add_function(wrap_pyfunction!(pool::set_threads, m)?)?;
    m.add_function(wrap_pyfunction!(pool::threads, m)?)?;
    m.add_function(wrap_pyfunction!(pool::_panic_for_tests, m)?)?;
    Ok(())
}
