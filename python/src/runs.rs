//! The runs of the command line, returning the summary it writes as `summary.json`.

use std::path::PathBuf;

use lmc_sph::prelude::Par;
use lmc_sph::run::{run_shear as rust_run_shear, ShearOptions};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde::Serialize;

use crate::config::parse;
use crate::errors::IntoPy;
use crate::pool::{compute, value_error};

/// Keyword options taken one by one; what is left at the end is a `ValueError`.
pub struct Options<'py> {
    dict: Bound<'py, PyDict>,
}

impl<'py> Options<'py> {
    /// A copy of the caller's keywords (none: empty).
    pub fn new(py: Python<'py>, kwargs: Option<&Bound<'py, PyDict>>) -> PyResult<Self> {
        Ok(Options {
            dict: match kwargs {
                Some(k) => k.copy()?,
                None => PyDict::new(py),
            },
        })
    }

    /// Takes `key` as it was given, if given and not None.
    pub fn take_any(&self, key: &str) -> PyResult<Option<Bound<'py, PyAny>>> {
        let Some(value) = self.dict.get_item(key)? else {
            return Ok(None);
        };
        self.dict.del_item(key)?;
        Ok((!value.is_none()).then_some(value))
    }

    /// Takes `key` (converted to `T`), if given and not None.
    pub fn take<T: FromPyObjectOwned<'py>>(&self, key: &str) -> PyResult<Option<T>> {
        let Some(value) = self.take_any(key)? else {
            return Ok(None);
        };
        value
            .extract::<T>()
            .map(Some)
            .map_err(|e| value_error(format!("option {key}: {}", Into::<PyErr>::into(e))))
    }

    /// Takes `key` as a name of `T` (kernel, solver, ...).
    pub fn name<T: std::str::FromStr>(&self, key: &str) -> PyResult<Option<T>>
    where
        T::Err: std::fmt::Display,
    {
        self.take::<String>(key)?.map(|s| parse(&s)).transpose()
    }

    /// Sets `*slot` to the option `key` when given.
    pub fn set<T: FromPyObjectOwned<'py>>(&self, key: &str, slot: &mut T) -> PyResult<()> {
        if let Some(v) = self.take(key)? {
            *slot = v;
        }
        Ok(())
    }

    /// Sets `*slot` to the named option `key` when given.
    pub fn set_name<T: std::str::FromStr>(&self, key: &str, slot: &mut T) -> PyResult<()>
    where
        T::Err: std::fmt::Display,
    {
        if let Some(v) = self.name(key)? {
            *slot = v;
        }
        Ok(())
    }

    /// A `ValueError` naming any option not taken, with the accepted ones.
    pub fn finish(self, accepted: &[&str]) -> PyResult<()> {
        let left: Vec<String> = self.dict.keys().iter().map(|k| k.to_string()).collect();
        if left.is_empty() {
            Ok(())
        } else {
            Err(value_error(format!(
                "unknown option(s) {} (expected: {})",
                left.join(", "),
                accepted.join(", ")
            )))
        }
    }
}

/// A serialisable result as a Python dict (through JSON, as the command line writes it).
pub fn to_dict<'py, T: Serialize>(py: Python<'py>, value: &T) -> PyResult<Bound<'py, PyAny>> {
    let json = serde_json::to_string(value)
        .map_err(|e| value_error(format!("cannot serialise the summary: {e}")))?;
    py.import("json")?.call_method1("loads", (json,))
}

const SHEAR_OPTIONS: &[&str] = &[
    "n",
    "dim",
    "arrangement",
    "seed",
    "kernel",
    "h_factor",
    "t_end",
    "dt",
    "courant",
    "integrator",
    "solver",
    "precond",
    "strategy",
    "tol",
    "max_iter",
    "velocity",
    "gradient",
    "schemes",
    "diag_every",
    "snapshot_times",
    "figure_time",
    "out",
    "restart",
];

/// The shear options of the keywords: the defaults of `lmc-sph shear` (the paper's test)
/// with the keywords given, and the dimension.
fn shear_options(o: &Options<'_>) -> PyResult<(ShearOptions, usize)> {
    let mut s = ShearOptions::default();
    let dim: usize = o.take("dim")?.unwrap_or(2);
    o.set("n", &mut s.n)?;
    o.set_name("arrangement", &mut s.arrangement)?;
    o.set("seed", &mut s.seed)?;
    o.set_name("kernel", &mut s.kernel)?;
    o.set("h_factor", &mut s.h_factor)?;
    o.set("t_end", &mut s.t_end)?;
    o.set("dt", &mut s.dt)?;
    s.courant = o.take("courant")?;
    o.set_name("integrator", &mut s.integrator)?;
    o.set_name("solver", &mut s.solver.solver)?;
    s.solver.precond = o.name("precond")?;
    o.set_name("strategy", &mut s.solver.strategy)?;
    o.set("tol", &mut s.solver.krylov.rtol)?;
    o.set("max_iter", &mut s.solver.krylov.max_iter)?;
    o.set_name("velocity", &mut s.velocity)?;
    o.set_name("gradient", &mut s.gradient)?;
    if let Some(names) = o.take::<Vec<String>>("schemes")? {
        s.schemes = names.iter().map(|n| parse(n)).collect::<PyResult<_>>()?;
    }
    o.set("diag_every", &mut s.diag_every)?;
    match o.take::<Vec<f64>>("snapshot_times")? {
        Some(t) => s.snapshot_times = t,
        None => s.snapshot_times.retain(|&t| t <= s.t_end),
    }
    s.figure_time = o.take("figure_time")?.unwrap_or(s.figure_time.min(s.t_end));
    s.out = o.take::<PathBuf>("out")?;
    s.restart = o.take::<PathBuf>("restart")?;
    Ok((s, dim))
}

/// The paper's shear test (Fig. 1), both schemes from the same start, as `lmc-sph shear`
/// runs it; returns the summary dict that `lmc-sph shear` writes as `summary.json` (runs
/// with their density errors against time and their solve statistics, the options, the
/// start's quality). Options (keywords, the command line's defaults otherwise): n (4000),
/// dim (2), arrangement ("glass"), seed, kernel, h_factor, t_end (2), dt (0.01), courant,
/// integrator ("midpoint"), solver ("cg"), precond (default per solver), strategy, tol
/// (1e-10), max_iter, velocity ("prescribed" or "evolved"), gradient, schemes (e.g.
/// ["mass-conserving"]), diag_every, snapshot_times, figure_time, out (a directory: the
/// snapshots and figures are written there; none by default), restart (a snapshot CSV).
/// The GIL is released for the whole run.
#[pyfunction]
#[pyo3(signature = (**options))]
pub fn run_shear<'py>(
    py: Python<'py>,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyAny>> {
    let o = Options::new(py, options)?;
    let (opts, dim) = shear_options(&o)?;
    o.finish(SHEAR_OPTIONS)?;
    let result = compute(py, move || match dim {
        2 => rust_run_shear::<2>(&opts, Par::Rayon, &mut |_| {}),
        3 => rust_run_shear::<3>(&opts, Par::Rayon, &mut |_| {}),
        d => Err(lmc_sph::error::Error::invalid(
            "dimension",
            format!("{d} (2 or 3)"),
        )),
    })?
    .py_err(py)?;
    to_dict(py, &result)
}
