//! The test configurations: arrangements, glasses, the shear map and spatial orders.

use lmc_sph::neighbours::{hilbert_order, morton_order};
use lmc_sph::prelude::KernelKind;
use lmc_sph::problems::{self, Arrangement, GlassOptions, GlassStart};
use numpy::ndarray::Array2;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::floats;
use crate::config::parse;
use crate::errors::IntoPy;
use crate::pool::{compute, value_error};

/// Flat positions as an (n, d) array.
fn positions_out<'py>(
    py: Python<'py>,
    flat: Vec<f64>,
    d: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let n = flat.len() / d;
    let a = Array2::from_shape_vec((n, d), flat).map_err(|e| value_error(e.to_string()))?;
    Ok(PyArray2::from_owned_array(py, a))
}

fn flatten<const D: usize>(p: Vec<[f64; D]>) -> Vec<f64> {
    p.into_iter().flatten().collect()
}

fn check_dim(dim: usize) -> PyResult<()> {
    if dim == 2 || dim == 3 {
        Ok(())
    } else {
        Err(value_error(format!("dim must be 2 or 3, got {dim}")))
    }
}

/// `n` positions in the periodic unit box [0, 1)^dim, deterministic in `seed`, as an
/// (n, dim) float64 array. `arrangement`: "lattice" (n must factor with aspect <= 2),
/// "hex" (2D), "random", "perturbed" (the lattice, each coordinate moved by up to a
/// quarter spacing) or "glass" (relaxed for `kernel` at h = h_factor n^(-1/dim); see
/// `glass`).
#[pyfunction]
#[pyo3(signature = (arrangement, n, dim = 2, seed = 1, kernel = "gaussian", h_factor = 1.0))]
pub fn arrange<'py>(
    py: Python<'py>,
    arrangement: &str,
    n: usize,
    dim: usize,
    seed: u64,
    kernel: &str,
    h_factor: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let a: Arrangement = parse(arrangement)?;
    let kernel: KernelKind = parse(kernel)?;
    check_dim(dim)?;
    let flat = compute(py, move || match dim {
        2 => problems::initial_positions::<2>(a, n, seed, kernel, h_factor).map(flatten),
        _ => problems::initial_positions::<3>(a, n, seed, kernel, h_factor).map(flatten),
    })?
    .py_err(py)?;
    positions_out(py, flat, dim)
}

/// A glass: `n` positions relaxed until the summation density (masses 1/n, `kernel` at
/// h = h_factor n^(-1/dim)) is uniform to `tolerance` in max |rho - 1|, from uniform random
/// points (`start` "random") or one jittered point per lattice cell ("jittered").
/// Returns `(positions, quality)`, quality a dict: max_abs_density_error,
/// mean_abs_density_error, min_separation_over_spacing, nearest_neighbour_spread,
/// iterations, converged (not converging within `max_iterations` is no error).
#[pyfunction]
#[pyo3(signature = (n, dim = 2, seed = 1, kernel = "gaussian", h_factor = 1.0, *, tolerance = 0.01, max_iterations = 1000, start = "random"))]
#[allow(clippy::too_many_arguments)]
pub fn glass<'py>(
    py: Python<'py>,
    n: usize,
    dim: usize,
    seed: u64,
    kernel: &str,
    h_factor: f64,
    tolerance: f64,
    max_iterations: usize,
    start: &str,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyDict>)> {
    let kernel: KernelKind = parse(kernel)?;
    check_dim(dim)?;
    let start = match start {
        "random" => GlassStart::Random,
        "jittered" => GlassStart::Jittered,
        other => {
            return Err(value_error(format!(
                "unknown glass start '{other}' (expected one of: random, jittered)"
            )))
        }
    };
    let opts = GlassOptions {
        start,
        tolerance,
        max_iterations,
        ..Default::default()
    };
    let (flat, q) = compute(py, move || match dim {
        2 => problems::glass::<2>(n, seed, kernel, h_factor, &opts).map(|(p, q)| (flatten(p), q)),
        _ => problems::glass::<3>(n, seed, kernel, h_factor, &opts).map(|(p, q)| (flatten(p), q)),
    })?
    .py_err(py)?;
    let d = PyDict::new(py);
    d.set_item("max_abs_density_error", q.max_abs_density_error)?;
    d.set_item("mean_abs_density_error", q.mean_abs_density_error)?;
    d.set_item("min_separation_over_spacing", q.min_separation_over_spacing)?;
    d.set_item("nearest_neighbour_spread", q.nearest_neighbour_spread)?;
    d.set_item("iterations", q.iterations)?;
    d.set_item("converged", q.converged)?;
    Ok((positions_out(py, flat, dim)?, d))
}

/// Positions (N, d) as `[f64; D]` rows, d = 2 or 3 (any other shape a `ValueError`).
fn rows(positions: &Bound<'_, PyAny>) -> PyResult<(Vec<f64>, usize)> {
    let p = floats(positions, "positions")?;
    match p.shape[..] {
        [_, d @ (2 | 3)] => Ok((p.slice().to_vec(), d)),
        _ => Err(value_error(format!(
            "positions must have shape (N, 2) or (N, 3), got {:?}",
            p.shape
        ))),
    }
}

fn arrays<const D: usize>(flat: &[f64]) -> Vec<[f64; D]> {
    flat.chunks_exact(D)
        .map(|c| std::array::from_fn(|k| c[k]))
        .collect()
}

/// The paper's shear map y <- y + t sin(2 pi x) applied to a copy of `positions` (N, 2 or
/// 3): where the standard scheme moves particles in the steady shear flow by time t. The
/// result is not wrapped into the box (a `Configuration` wraps it).
#[pyfunction]
pub fn shear_map<'py>(
    py: Python<'py>,
    positions: &Bound<'py, PyAny>,
    t: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (flat, d) = rows(positions)?;
    let out = match d {
        2 => {
            let mut p = arrays::<2>(&flat);
            problems::shear_map(&mut p, t).map(|()| flatten(p))
        }
        _ => {
            let mut p = arrays::<3>(&flat);
            problems::shear_map(&mut p, t).map(|()| flatten(p))
        }
    }
    .py_err(py)?;
    positions_out(py, out, d)
}

/// The permutation that renumbers `positions` along a space-filling curve: `order[k]` is
/// the particle that goes to place k (`positions[order]`). `curve`: "morton" (Z order) or
/// "hilbert". Particles near in space become near in memory, which makes every pair loop
/// faster.
#[pyfunction]
#[pyo3(signature = (positions, curve = "morton"))]
pub fn spatial_order<'py>(
    py: Python<'py>,
    positions: &Bound<'py, PyAny>,
    curve: &str,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let (flat, d) = rows(positions)?;
    let hilbert = match curve {
        "morton" => false,
        "hilbert" => true,
        other => {
            return Err(value_error(format!(
                "unknown curve '{other}' (expected one of: morton, hilbert)"
            )))
        }
    };
    let order = compute(py, move || match (d, hilbert) {
        (2, false) => morton_order(&arrays::<2>(&flat)),
        (2, true) => hilbert_order(&arrays::<2>(&flat)),
        (_, false) => morton_order(&arrays::<3>(&flat)),
        (_, true) => hilbert_order(&arrays::<3>(&flat)),
    })?
    .py_err(py)?;
    Ok(PyArray1::from_vec(
        py,
        order.into_iter().map(|i| i as i64).collect(),
    ))
}
