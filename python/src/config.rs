//! `lmc_sph.Configuration`: particles in their box with a kernel, their neighbour lists
//! and density, built once from numpy arrays and shared by operators and preconditioners.

use std::sync::Arc;

use lmc_sph::configuration::Configuration as RustConfiguration;
use lmc_sph::operator::{CachedWeights, Form};
use lmc_sph::prelude::{Domain, Kernel, KernelKind, Par, Particles};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::arrays::{floats, per_particle};
use crate::errors::IntoPy;
use crate::operator::Operator;
use crate::pool::{compute, value_error};

/// A configuration of either dimension.
pub enum Conf {
    /// Two dimensions.
    D2(RustConfiguration<2>),
    /// Three dimensions.
    D3(RustConfiguration<3>),
}

/// Runs `$body` with `$c` bound to the configuration of whichever dimension `$conf` holds.
macro_rules! with_conf {
    ($conf:expr, $c:ident => $body:expr) => {
        match $conf {
            $crate::config::Conf::D2($c) => $body,
            $crate::config::Conf::D3($c) => $body,
        }
    };
}
pub(crate) use with_conf;

impl Conf {
    /// The number of particles.
    pub fn len(&self) -> usize {
        with_conf!(self, c => c.len())
    }

    /// The dimension.
    pub fn dim(&self) -> usize {
        match self {
            Conf::D2(_) => 2,
            Conf::D3(_) => 3,
        }
    }
}

/// A form's name parsed (a `ValueError` listing the names otherwise).
pub fn parse<T: std::str::FromStr>(name: &str) -> PyResult<T>
where
    T::Err: std::fmt::Display,
{
    name.parse::<T>().map_err(|e| value_error(e.to_string()))
}

/// The three CSR arrays of a configuration's operator in `form`: values (moved, not
/// copied, from the cached weights), column indices and row offsets as int32 (int64 from
/// 2^31 entries), the index types scipy keeps as they are.
pub enum Csr {
    /// int32 indices.
    I32(Vec<f64>, Vec<i32>, Vec<i32>),
    /// int64 indices.
    I64(Vec<f64>, Vec<i64>, Vec<i64>),
}

fn csr<const D: usize>(c: &RustConfiguration<D>, form: Form) -> Csr {
    let values = CachedWeights::new(c, form).into_values();
    let (offsets, indices) = (c.neighbours().offsets(), c.neighbours().indices());
    if values.len() < i32::MAX as usize {
        Csr::I32(
            values,
            indices.iter().map(|&j| j as i32).collect(),
            offsets.iter().map(|&k| k as i32).collect(),
        )
    } else {
        Csr::I64(
            values,
            indices.iter().map(|&j| j as i64).collect(),
            offsets.iter().map(|&k| k as i64).collect(),
        )
    }
}

/// Particles in a box with a kernel: the neighbour lists (every pair within the kernel's
/// support, each particle with itself) and the summation density, built once.
///
/// `positions`: float64 array (N, d), d = 2 or 3, wrapped into the box along periodic axes;
/// `masses` and `h`: a number or a float64 array (N,), positive; `box`: the box lengths
/// (the unit box by default), its lower corner at the origin; `periodic`: per axis (all
/// periodic by default; the kernel's support must be below half of each periodic length);
/// `kernel`: "gaussian", "cubic-spline", "quintic-spline", "wendland-c2", "wendland-c4" or
/// "wendland-c6". Bad input raises `ValueError` with the reason.
#[pyclass(module = "lmc_sph", frozen)]
pub struct Configuration {
    pub(crate) inner: Arc<Conf>,
}

fn build<const D: usize>(
    pos: &[f64],
    masses: Vec<f64>,
    h: Vec<f64>,
    lengths: Vec<f64>,
    periodic: Vec<bool>,
    kernel: KernelKind,
) -> lmc_sph::error::Result<RustConfiguration<D>> {
    let positions: Vec<[f64; D]> = pos
        .chunks_exact(D)
        .map(|p| std::array::from_fn(|k| p[k]))
        .collect();
    let lengths: [f64; D] = std::array::from_fn(|k| lengths[k]);
    let periodic: [bool; D] = std::array::from_fn(|k| periodic[k]);
    let particles = Particles::new(positions, masses, h)?;
    let domain = Domain::new(lengths, periodic)?;
    RustConfiguration::new(particles, domain, Kernel::new(kernel, D)?, Par::Rayon)
}

#[pymethods]
impl Configuration {
    #[new]
    #[pyo3(signature = (positions, masses, h, r#box = None, periodic = None, kernel = "gaussian"))]
    fn new(
        py: Python<'_>,
        positions: &Bound<'_, PyAny>,
        masses: &Bound<'_, PyAny>,
        h: &Bound<'_, PyAny>,
        r#box: Option<Vec<f64>>,
        periodic: Option<Vec<bool>>,
        kernel: &str,
    ) -> PyResult<Self> {
        let pos = floats(positions, "positions")?;
        let (n, d) = match pos.shape[..] {
            [n, d @ (2 | 3)] => (n, d),
            _ => {
                return Err(value_error(format!(
                    "positions must have shape (N, 2) or (N, 3), got {:?}",
                    pos.shape
                )))
            }
        };
        let masses = per_particle(masses, n, "masses")?;
        let h = per_particle(h, n, "h")?;
        let lengths = r#box.unwrap_or_else(|| vec![1.0; d]);
        let periodic = periodic.unwrap_or_else(|| vec![true; d]);
        if lengths.len() != d || periodic.len() != d {
            return Err(value_error(format!(
                "box and periodic need {d} entries (one per axis), got {} and {}",
                lengths.len(),
                periodic.len()
            )));
        }
        let kernel: KernelKind = parse(kernel)?;
        let slice = pos.slice();
        let conf = compute(py, move || match d {
            2 => build::<2>(slice, masses, h, lengths, periodic, kernel).map(Conf::D2),
            _ => build::<3>(slice, masses, h, lengths, periodic, kernel).map(Conf::D3),
        })?
        .py_err(py)?;
        Ok(Configuration {
            inner: Arc::new(conf),
        })
    }

    /// The number of particles.
    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        with_conf!(&*self.inner, c => format!(
            "Configuration(N={}, dim={}, kernel='{}', box={:?}, periodic={:?})",
            c.len(), self.inner.dim(), c.kernel().name(), c.domain().lengths(), c.domain().periodic()
        ))
    }

    /// The number of particles.
    #[getter]
    fn n(&self) -> usize {
        self.inner.len()
    }

    /// The dimension (2 or 3).
    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim()
    }

    /// The kernel's name.
    #[getter]
    fn kernel(&self) -> &'static str {
        with_conf!(&*self.inner, c => c.kernel().name())
    }

    /// The positions as stored (wrapped into the box), a new (N, d) array.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (n, d) = (self.inner.len(), self.inner.dim());
        let flat: Vec<f64> = with_conf!(&*self.inner, c => c.particles().positions().iter().flatten().copied().collect());
        let a = numpy::ndarray::Array2::from_shape_vec((n, d), flat)
            .map_err(|e| value_error(e.to_string()))?;
        Ok(PyArray2::from_owned_array(py, a))
    }

    /// The masses, a new (N,) array.
    #[getter]
    fn masses<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        with_conf!(&*self.inner, c => PyArray1::from_slice(py, c.particles().masses()))
    }

    /// The smoothing lengths, a new (N,) array.
    #[getter]
    fn h<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        with_conf!(&*self.inner, c => PyArray1::from_slice(py, c.particles().h()))
    }

    /// The summation density rho_i = sum_j m_j W_ij, a new (N,) array.
    fn density<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        with_conf!(&*self.inner, c => PyArray1::from_slice(py, c.density()))
    }

    /// The number of neighbours of each particle (itself included): the nonzeros of
    /// each row of the operator, a new int64 (N,) array.
    fn neighbour_counts<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        let counts: Vec<i64> = with_conf!(&*self.inner, c => c
            .neighbours()
            .offsets()
            .windows(2)
            .map(|w| (w[1] - w[0]) as i64)
            .collect());
        PyArray1::from_vec(py, counts)
    }

    /// The operator of Eq. (1): `form` "average" (A, rows summing to one) or "symmetric"
    /// (S = diag(m rho) A); `strategy` "cached-weights" (A stored once), "cached-neighbours"
    /// (the lists kept, the kernel evaluated at every application) or "on-the-fly" (nothing
    /// kept: kd-tree queries at every application). Every strategy gives the same numbers.
    #[pyo3(signature = (form = "average", strategy = "cached-weights"))]
    fn operator(&self, py: Python<'_>, form: &str, strategy: &str) -> PyResult<Operator> {
        Operator::new(py, self.inner.clone(), parse(form)?, parse(strategy)?)
    }

    /// The operator in `form` as a `scipy.sparse.csr_matrix`, built from the three CSR
    /// arrays handed over by the Rust code (no dense matrix, no copy on the Python side).
    #[pyo3(signature = (form = "average"))]
    fn assemble<'py>(&self, py: Python<'py>, form: &str) -> PyResult<Bound<'py, PyAny>> {
        let form: Form = parse(form)?;
        let inner = self.inner.clone();
        let arrays = compute(py, move || with_conf!(&*inner, c => csr(c, form)))?;
        let n = self.inner.len();
        let triple = match arrays {
            Csr::I32(v, j, p) => (
                PyArray1::from_vec(py, v).into_any(),
                PyArray1::from_vec(py, j).into_any(),
                PyArray1::from_vec(py, p).into_any(),
            ),
            Csr::I64(v, j, p) => (
                PyArray1::from_vec(py, v).into_any(),
                PyArray1::from_vec(py, j).into_any(),
                PyArray1::from_vec(py, p).into_any(),
            ),
        };
        let kwargs = PyDict::new(py);
        kwargs.set_item("shape", (n, n))?;
        kwargs.set_item("copy", false)?;
        let args = PyTuple::new(py, [triple.into_pyobject(py)?])?;
        py.import("scipy.sparse")?
            .getattr("csr_matrix")?
            .call(args, Some(&kwargs))
    }
}
