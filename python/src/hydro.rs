//! The hydrodynamic runs of the command line (`lmc-sph sod`, `gresho`, `kh`, `ring`,
//! `ring --disc hopkins`), with its defaults and options, returning their summaries.

use lmc_sph::hydro::{EquationOfState, HydroOptions, ViscosityOptions, ViscositySwitch};
use lmc_sph::prelude::{Par, SolverOptions};
use lmc_sph::run::disc::{run_disc as rust_run_disc, DiscOptions};
use lmc_sph::run::gresho::{run_gresho as rust_run_gresho, GreshoOptions};
use lmc_sph::run::hydro::{hydro_solver, HydroRunOptions};
use lmc_sph::run::kh::{run_kh as rust_run_kh, KhOptions};
use lmc_sph::run::ring::{run_ring as rust_run_ring, RingOptions};
use lmc_sph::run::sod::{run_sod as rust_run_sod, SodOptions, SOD_H_FACTOR_3D};
use lmc_sph::velocity::VelocitySolverOptions;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::config::parse;
use crate::errors::IntoPy;
use crate::pool::{compute, value_error};
use crate::runs::{to_dict, Options};

/// The options every hydrodynamic run shares.
const SHARED: &[&str] = &[
    "schemes",
    "kernel",
    "h_factor",
    "integrator",
    "solver",
    "precond",
    "strategy",
    "tol",
    "max_iter",
    "t_end",
    "dt",
    "courant",
    "gamma",
    "viscosity",
    "alpha",
    "out",
    "vtk",
    "restart",
];

/// The viscosity switches asked for (`viscosity`: a name, or for ring and disc a list of
/// names), with `alpha`.
fn viscosities(o: &Options<'_>, defaults: &[ViscosityOptions]) -> PyResult<Vec<ViscosityOptions>> {
    let names: Option<Vec<String>> = match o.take_any("viscosity")? {
        None => None,
        Some(v) => Some(match v.extract::<String>() {
            Ok(one) => vec![one],
            Err(_) => v
                .extract::<Vec<String>>()
                .map_err(|e| value_error(format!("option viscosity: {e}")))?,
        }),
    };
    let mut v: Vec<ViscosityOptions> = match names {
        Some(names) => names
            .iter()
            .map(|n| parse::<ViscositySwitch>(n).map(ViscosityOptions::for_switch))
            .collect::<PyResult<_>>()?,
        None => defaults.to_vec(),
    };
    if let Some(a) = o.take::<f64>("alpha")? {
        v.iter_mut().for_each(|x| x.alpha = a);
    }
    Ok(v)
}

/// The shared options, as `HydroArgs::options` of the command line builds them from its
/// flags (its defaults: dt 0.01, Courant number 0.3, gamma 5/3, diagnostics every t_end / 20)
/// except that nothing is written unless `out` is given; `multi`: whether the run takes a
/// list of viscosity switches (ring, disc) or one.
fn shared(
    o: &Options<'_>,
    defaults: &HydroRunOptions,
    visc_defaults: &[ViscosityOptions],
    multi: bool,
) -> PyResult<(HydroRunOptions, Vec<ViscosityOptions>)> {
    let mut r = defaults.clone();
    if let Some(names) = o.take::<Vec<String>>("schemes")? {
        r.schemes = names.iter().map(|n| parse(n)).collect::<PyResult<_>>()?;
    }
    o.set_name("kernel", &mut r.kernel)?;
    o.set("h_factor", &mut r.h_factor)?;
    o.set_name("integrator", &mut r.integrator)?;
    let mut solver = VelocitySolverOptions {
        krylov: SolverOptions::default(),
        ..Default::default()
    };
    o.set_name("solver", &mut solver.solver)?;
    solver.precond = o.name("precond")?;
    o.set_name("strategy", &mut solver.strategy)?;
    o.set("tol", &mut solver.krylov.rtol)?;
    o.set("max_iter", &mut solver.krylov.max_iter)?;
    r.solver = hydro_solver(solver);
    o.set("t_end", &mut r.t_end)?;
    r.dt_max = o.take("dt")?.unwrap_or(0.01);
    let visc = viscosities(o, visc_defaults)?;
    if visc.is_empty() || (!multi && visc.len() != 1) {
        return Err(value_error(
            "viscosity: this run takes one switch (a list is for ring and disc)",
        ));
    }
    r.hydro = HydroOptions {
        eos: EquationOfState::IdealGas {
            gamma: o.take("gamma")?.unwrap_or(5.0 / 3.0),
        },
        viscosity: visc[0],
        courant: o.take("courant")?.unwrap_or(0.3),
        ..Default::default()
    };
    r.diag_every = r.t_end / 20.0;
    r.out = o.take("out")?;
    o.set("vtk", &mut r.vtk)?;
    r.restart = o.take("restart")?;
    Ok((r, visc))
}

/// The options a run accepts: its own and the shared ones.
fn accepted(own: &[&'static str]) -> Vec<&'static str> {
    [own, SHARED].concat()
}

/// The Sod shock tube against the exact Riemann solution, both schemes (`lmc-sph sod`).
/// Options: dim (2; 3: a periodic tube), nx (400), ny (20), smooth (2 spacings), and the
/// shared ones: schemes, kernel (wendland-c4), h_factor (1.8; 1.5 in 3D), integrator,
/// solver, precond, strategy, tol, max_iter, t_end (0.2), dt (the largest, 0.01), courant
/// (0.3), gamma (5/3), viscosity (a switch name), alpha, out (a directory; nothing written
/// without it), vtk, restart. Returns the summary dict `lmc-sph sod` writes.
#[pyfunction]
#[pyo3(signature = (**options))]
pub fn run_sod<'py>(
    py: Python<'py>,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyAny>> {
    let o = Options::new(py, options)?;
    let dim: usize = o.take("dim")?.unwrap_or(2);
    let mut opts = SodOptions::default();
    if dim == 3 {
        opts.run.h_factor = SOD_H_FACTOR_3D;
    }
    o.set("nx", &mut opts.nx)?;
    o.set("ny", &mut opts.ny)?;
    o.set("smooth", &mut opts.smooth)?;
    opts.run = shared(&o, &opts.run, &[opts.run.hydro.viscosity], false)?.0;
    o.finish(&accepted(&["dim", "nx", "ny", "smooth"]))?;
    let r = compute(py, move || match dim {
        2 => rust_run_sod::<2>(&opts, Par::Rayon, &mut |_| {}),
        3 => rust_run_sod::<3>(&opts, Par::Rayon, &mut |_| {}),
        d => Err(lmc_sph::error::Error::invalid(
            "dimension",
            format!("{d} (2 or 3)"),
        )),
    })?
    .py_err(py)?;
    to_dict(py, &r)
}

/// The Gresho–Chan vortex, both schemes (`lmc-sph gresho`). Options: n, seed, convergence
/// (a study over N up to n_max), n_max, and the shared ones (see `run_sod`). Returns the
/// summary dict `lmc-sph gresho` writes.
#[pyfunction]
#[pyo3(signature = (**options))]
pub fn run_gresho<'py>(
    py: Python<'py>,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyAny>> {
    let o = Options::new(py, options)?;
    let mut opts = GreshoOptions::default();
    o.set("n", &mut opts.n)?;
    o.set("seed", &mut opts.seed)?;
    o.set("convergence", &mut opts.convergence)?;
    o.set("n_max", &mut opts.n_max)?;
    opts.run = shared(&o, &opts.run, &[opts.run.hydro.viscosity], false)?.0;
    o.finish(&accepted(&["n", "seed", "convergence", "n_max"]))?;
    let r = compute(py, move || rust_run_gresho(&opts, Par::Rayon, &mut |_| {}))?.py_err(py)?;
    to_dict(py, &r)
}

/// McNally's smooth Kelvin–Helmholtz instability, both schemes (`lmc-sph kh`). Options: n
/// (a square count), seed_amplitude, and the shared ones (see `run_sod`; gamma is the
/// setup's). Returns the summary dict `lmc-sph kh` writes.
#[pyfunction]
#[pyo3(signature = (**options))]
pub fn run_kh<'py>(
    py: Python<'py>,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyAny>> {
    let o = Options::new(py, options)?;
    let mut opts = KhOptions::default();
    if let Some(n) = o.take::<usize>("n")? {
        let side = (n as f64).sqrt().round() as usize;
        if side * side != n {
            return Err(value_error(format!("invalid n: {n} is not a square count")));
        }
        opts.setup.n_side = side;
    }
    o.set("seed_amplitude", &mut opts.setup.seed)?;
    let diag_every = opts.run.diag_every;
    opts.run = shared(&o, &opts.run, &[opts.run.hydro.viscosity], false)?.0;
    opts.run.diag_every = diag_every;
    if let EquationOfState::IdealGas { gamma } = opts.run.hydro.eos {
        opts.setup.gamma = gamma;
    }
    o.finish(&accepted(&["n", "seed_amplitude"]))?;
    let r = compute(py, move || rust_run_kh(&opts, Par::Rayon, &mut |_| {}))?.py_err(py)?;
    to_dict(py, &r)
}

/// The cold Keplerian ring (Cullen & Dehnen 2010), both schemes and each viscosity switch
/// (`lmc-sph ring`). Options: n, orbits, viscosity (a name or a list of names), and the
/// shared ones except t_end (see `run_sod`). Returns the summary dict `lmc-sph ring` writes.
#[pyfunction]
#[pyo3(signature = (**options))]
pub fn run_ring<'py>(
    py: Python<'py>,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyAny>> {
    let o = Options::new(py, options)?;
    if o.take_any("t_end")?.is_some() {
        return Err(value_error("invalid t_end: the ring runs `orbits` periods"));
    }
    let mut opts = RingOptions::default();
    o.set("n", &mut opts.setup.n)?;
    o.set("orbits", &mut opts.orbits)?;
    let defaults = opts.viscosities.clone();
    (opts.run, opts.viscosities) = shared(&o, &opts.run, &defaults, true)?;
    o.finish(&accepted(&["n", "orbits"]))?;
    let r = compute(py, move || rust_run_ring(&opts, Par::Rayon, &mut |_| {}))?.py_err(py)?;
    to_dict(py, &r)
}

/// Hopkins' uniform Keplerian disc, both schemes and each viscosity switch (`lmc-sph ring
/// --disc hopkins`). Options: n (about; sets the spacing), viscosity (a name or a list),
/// and the shared ones (see `run_sod`). Returns the summary dict it writes.
#[pyfunction]
#[pyo3(signature = (**options))]
pub fn run_disc<'py>(
    py: Python<'py>,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyAny>> {
    let o = Options::new(py, options)?;
    let mut opts = DiscOptions::default();
    if let Some(n) = o.take::<usize>("n")? {
        let s = &opts.setup;
        let area = std::f64::consts::PI * (s.outer.powi(2) - s.inner.powi(2));
        opts.setup.spacing = (area / n.max(1) as f64).sqrt();
    }
    let defaults = opts.viscosities.clone();
    let diag_every = opts.run.diag_every;
    (opts.run, opts.viscosities) = shared(&o, &opts.run, &defaults, true)?;
    opts.run.diag_every = (opts.run.t_end / 20.0).min(diag_every);
    o.finish(&accepted(&["n"]))?;
    let r = compute(py, move || rust_run_disc(&opts, Par::Rayon, &mut |_| {}))?.py_err(py)?;
    to_dict(py, &r)
}
