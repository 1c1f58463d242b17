//! `lmc_sph.solve`: Eq. (1), A xdot = v, by the Rust solvers, statistics as a dict.

use lmc_sph::prelude::{Par, SolverOptions, VelocitySolver, VelocitySolverOptions};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{block_out, columns, floats};
use crate::config::{parse, with_conf, Configuration};
use crate::errors::{stats_dict, IntoPy};
use crate::pool::{compute, value_error};

/// Solves A xdot = v for `config` and returns `(xdot, stats)`.
///
/// `v`: float64 (N,) or (N, k) (k right-hand sides, e.g. the d velocity components, solved
/// together); xdot has v's shape. `solver`: "cg" (on S, the default), "minres" (on S),
/// "gmres" or "bicgstab" (on A), "direct" (sparse Cholesky of S). `precond`: a name as for
/// `preconditioner`, or None for the default (ic0; ic1 in 2D from 1e5 particles; ilu0 for
/// gmres and bicgstab). `tol`: the relative tolerance ||v - A xdot|| / ||v|| of each
/// column, met in the 2-norm and the max norm by a fresh application of A; `atol`: an
/// absolute one (converged when either holds). `x0`: the initial guess (v's shape; None:
/// v itself, near the answer where A is near the identity). `strategy`: how A is applied
/// (as for `Configuration.operator`). `joint`: every column's residual against the largest
/// column's ||v||.
///
/// `stats`: solver, precond, iterations, applications (of the operator, the final check
/// included), precond_applications, setup_s, solve_s, true_residual and true_residual_inf
/// (the relative residuals by a fresh application, 2-norm and max norm), reason
/// ("converged") and residual_history (the monitored relative residual before the first
/// iteration and after each, float64 array). A solve that stops short raises
/// `SolverError` (a `RuntimeError`) whose `stats` holds the same dict.
#[pyfunction]
#[pyo3(signature = (config, v, solver = "cg", precond = None, tol = 1e-10, max_iter = 1000, x0 = None, *, strategy = "cached-weights", atol = 0.0, restart = 50, joint = false))]
#[allow(clippy::too_many_arguments)]
pub fn solve<'py>(
    py: Python<'py>,
    config: &Configuration,
    v: &Bound<'py, PyAny>,
    solver: &str,
    precond: Option<&str>,
    tol: f64,
    max_iter: usize,
    x0: Option<&Bound<'py, PyAny>>,
    strategy: &str,
    atol: f64,
    restart: usize,
    joint: bool,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyDict>)> {
    let n = config.inner.len();
    let vs = floats(v, "v")?;
    let k = columns(&vs, n, "v")?;
    let mut xdot = match x0 {
        None => vs.slice().to_vec(),
        Some(x0) => {
            let x = floats(x0, "x0")?;
            if x.shape != vs.shape {
                return Err(value_error(format!(
                    "x0 must have v's shape {:?}, got {:?}",
                    vs.shape, x.shape
                )));
            }
            x.slice().to_vec()
        }
    };
    let opts = VelocitySolverOptions {
        solver: parse(solver)?,
        precond: precond.map(parse).transpose()?,
        strategy: parse(strategy)?,
        krylov: SolverOptions {
            rtol: tol,
            atol,
            max_iter,
            restart,
            record_history: true,
            joint,
        },
        ..Default::default()
    };
    let inner = config.inner.clone();
    let vslice = vs.slice();
    let (result, xdot) = compute(py, move || {
        let result = VelocitySolver::new(opts, Par::Rayon)
            .and_then(|mut s| with_conf!(&*inner, c => s.solve(c, vslice, &mut xdot, k)));
        (result, xdot)
    })?;
    let stats = result.py_err(py)?;
    Ok((block_out(py, xdot, &vs.shape)?, stats_dict(py, &stats)?))
}
