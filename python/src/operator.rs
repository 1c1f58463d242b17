//! `Operator` and `Preconditioner`: the Rust operator of Eq. (1) and the Rust preconditioners
//! applied to numpy arrays, with scipy's `LinearOperator` interface.

use std::sync::Arc;
use std::time::Instant;

use lmc_sph::operator::{
    CachedNeighbours, CachedWeights, Form, LinearOperator, OnTheFly, Strategy,
};
use lmc_sph::precond::{PrecondKind, PrecondOptions, Preconditioner as RustPreconditioner};
use lmc_sph::prelude::Par;
use lmc_sph::velocity::build_preconditioner;
use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{block_out, columns, floats};
use crate::config::{parse, with_conf, Conf, Configuration};
use crate::errors::IntoPy;
use crate::pool::{compute, value_error};

/// `y = f(x)` for a numpy block `x` of shape (n,) or (n, k), GIL released: into `out`
/// (float64, C-contiguous, x's shape, memory of its own) when given, else into a new
/// array of x's shape.
fn apply_block<'py>(
    py: Python<'py>,
    n: usize,
    x: &Bound<'py, PyAny>,
    out: Option<&Bound<'py, PyAny>>,
    f: impl FnOnce(&[f64], &mut [f64], usize) + Send,
) -> PyResult<Bound<'py, PyAny>> {
    let xs = floats(x, "x")?;
    let k = columns(&xs, n, "x")?;
    let s = xs.slice();
    let Some(out) = out else {
        let y = compute(py, move || {
            let mut y = vec![0.0; n * k];
            f(s, &mut y, k);
            y
        })?;
        return block_out(py, y, &xs.shape);
    };
    let arr = out
        .cast::<PyArrayDyn<f64>>()
        .map_err(|_| value_error("out must be a float64 numpy array"))?;
    if arr.shape() != &xs.shape[..] || !arr.is_c_contiguous() {
        return Err(value_error(format!(
            "out must be C-contiguous with x's shape {:?}, got {:?}",
            xs.shape,
            arr.shape()
        )));
    }
    // numpy's borrow checking refuses an `out` that shares memory with `x`.
    let mut rw = arr
        .try_readwrite()
        .map_err(|e| value_error(format!("out: {e} (it must not share memory with x)")))?;
    let y = rw
        .as_slice_mut()
        .map_err(|e| value_error(format!("out: {e}")))?;
    compute(py, move || f(s, y, k))?;
    Ok(out.clone())
}

/// `matmat` wants two dimensions.
fn check_matrix(x: &Bound<'_, PyAny>) -> PyResult<()> {
    let ndim: usize = x.getattr("ndim").and_then(|d| d.extract()).unwrap_or(0);
    if ndim == 2 {
        Ok(())
    } else {
        Err(value_error(format!(
            "matmat takes an (N, k) array, got {ndim} dimensions"
        )))
    }
}

/// A `scipy.sparse.linalg.LinearOperator` whose products call `obj`'s methods.
fn linear_operator<'py>(
    obj: &Bound<'py, PyAny>,
    n: usize,
    symmetric: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let py = obj.py();
    let kwargs = PyDict::new(py);
    kwargs.set_item("shape", (n, n))?;
    kwargs.set_item("dtype", py.import("numpy")?.getattr("float64")?)?;
    kwargs.set_item("matvec", obj.getattr("matvec")?)?;
    kwargs.set_item("matmat", obj.getattr("matmat")?)?;
    if symmetric {
        kwargs.set_item("rmatvec", obj.getattr("matvec")?)?;
        kwargs.set_item("rmatmat", obj.getattr("matmat")?)?;
    }
    py.import("scipy.sparse.linalg")?
        .getattr("LinearOperator")?
        .call((), Some(&kwargs))
}

/// The operator of Eq. (1) (or its symmetric form) of one configuration, applied by the
/// Rust code (`Configuration.operator`). `matvec(x)`, `matmat(X)` and `op @ x` take float64
/// arrays of shape (N,), (N, 1) or (N, k) and return a new array of the same shape; the
/// GIL is released while it is applied.
#[pyclass(module = "lmc_sph", frozen)]
pub struct Operator {
    /// Borrows the configuration in `config`: declared first, so it is dropped first.
    op: Box<dyn LinearOperator + Send>,
    config: Arc<Conf>,
    form: Form,
    strategy: Strategy,
}

impl Operator {
    /// The operator of `config` in `form` by `strategy`.
    pub fn new(
        py: Python<'_>,
        config: Arc<Conf>,
        form: Form,
        strategy: Strategy,
    ) -> PyResult<Self> {
        // SAFETY: the reference points into the `Arc`'s allocation, which does not move and
        // lives as long as the `Arc` in `self.config`; `op`, the only holder of the
        // reference, is dropped before `config` (field order) and never handed out.
        let c: &'static Conf = unsafe { &*Arc::as_ptr(&config) };
        let op = compute(
            py,
            move || -> lmc_sph::error::Result<Box<dyn LinearOperator + Send>> {
                with_conf!(c, c => Ok(match strategy {
                    Strategy::CachedWeights => Box::new(CachedWeights::new(c, form)),
                    Strategy::CachedNeighbours => Box::new(CachedNeighbours::new(c, form)),
                    Strategy::OnTheFly => Box::new(OnTheFly::new(c, form)?),
                }))
            },
        )?
        .py_err(py)?;
        Ok(Operator {
            op,
            config,
            form,
            strategy,
        })
    }
}

#[pymethods]
impl Operator {
    /// `A @ x` for x of shape (N,) or (N, 1); into `out` (float64, x's shape) when given.
    #[pyo3(signature = (x, out = None))]
    fn matvec<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let op = &*self.op;
        apply_block(py, self.config.len(), x, out, move |x, y, k| {
            op.apply(x, y, k)
        })
    }

    /// `A @ X` for X of shape (N, k): one traversal of the neighbours for all k columns; into `out` when given.
    #[pyo3(signature = (x, out = None))]
    fn matmat<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        check_matrix(x)?;
        self.matvec(py, x, out)
    }

    fn __matmul__<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.matvec(py, x, None)
    }

    /// (N, N).
    #[getter]
    fn shape(&self) -> (usize, usize) {
        (self.config.len(), self.config.len())
    }

    /// numpy's float64.
    #[getter]
    fn dtype<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        py.import("numpy")?.getattr("dtype")?.call1(("float64",))
    }

    /// "average" or "symmetric".
    #[getter]
    fn form(&self) -> &'static str {
        self.form.name()
    }

    /// How it is evaluated: "cached-weights", "cached-neighbours" or "on-the-fly".
    #[getter]
    fn strategy(&self) -> &'static str {
        self.strategy.name()
    }

    /// A `scipy.sparse.linalg.LinearOperator` applied by this operator (with `rmatvec` for
    /// the symmetric form, which is its own transpose).
    fn as_linear_operator<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let me = slf.get();
        linear_operator(slf.as_any(), me.config.len(), me.form == Form::Symmetric)
    }

    fn __repr__(&self) -> String {
        format!(
            "Operator(form='{}', strategy='{}', shape=({n}, {n}))",
            self.form.name(),
            self.strategy.name(),
            n = self.config.len()
        )
    }
}

/// A Rust preconditioner z = M^-1 r of one configuration's operator (`preconditioner`), with
/// the products of `Operator`; as scipy's `M=` through `as_linear_operator()` (or directly:
/// scipy wraps any object with `shape`, `dtype` and `matvec`).
#[pyclass(module = "lmc_sph", frozen)]
pub struct Preconditioner {
    pc: Box<dyn RustPreconditioner + Send>,
    n: usize,
    kind: PrecondKind,
    form: Form,
    setup_s: f64,
}

#[pymethods]
impl Preconditioner {
    /// `M^-1 r` for r of shape (N,) or (N, 1); into `out` (float64, x's shape) when given.
    #[pyo3(signature = (x, out = None))]
    fn matvec<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let pc = &*self.pc;
        apply_block(py, self.n, x, out, move |x, y, k| pc.apply(x, y, k))
    }

    /// `M^-1 R` for R of shape (N, k); into `out` when given.
    #[pyo3(signature = (x, out = None))]
    fn matmat<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        check_matrix(x)?;
        self.matvec(py, x, out)
    }

    fn __matmul__<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.matvec(py, x, None)
    }

    /// (N, N).
    #[getter]
    fn shape(&self) -> (usize, usize) {
        (self.n, self.n)
    }

    /// numpy's float64.
    #[getter]
    fn dtype<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        py.import("numpy")?.getattr("dtype")?.call1(("float64",))
    }

    /// The preconditioner's name ("ic0", "ic1", "ilu0", ...).
    #[getter]
    fn name(&self) -> String {
        self.pc.name().to_string()
    }

    /// The form of the matrix it was built from.
    #[getter]
    fn form(&self) -> &'static str {
        self.form.name()
    }

    /// Seconds its construction took (factorisation included).
    #[getter]
    fn setup_s(&self) -> f64 {
        self.setup_s
    }

    /// A `scipy.sparse.linalg.LinearOperator` applying M^-1 (with `rmatvec` where M is
    /// symmetric: every kind but ilu0 built from the symmetric form).
    fn as_linear_operator<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let me = slf.get();
        let symmetric = me.form == Form::Symmetric && me.kind.is_symmetric();
        linear_operator(slf.as_any(), me.n, symmetric)
    }

    fn __repr__(&self) -> String {
        format!(
            "Preconditioner(kind='{}', form='{}', shape=({n}, {n}))",
            self.kind.name(),
            self.form.name(),
            n = self.n
        )
    }
}

/// A preconditioner of `config`'s operator, built from its weights in `form` (default:
/// "symmetric", S, what CG and MINRES solve, except "average" for ilu0, the one for GMRES
/// and BiCGSTAB on A). `kind`: "none", "jacobi", "ssor", "ic0", "ic1", "ilu0",
/// "chebyshev", "block-jacobi" or "exact". Incomplete Cholesky (ic0, ic1) needs the
/// symmetric form. The factorisation runs with the GIL released.
#[pyfunction]
#[pyo3(signature = (config, kind = "ic0", form = None, *, ssor_omega = None, chebyshev_degree = None, block_size = None, block_overlap = None))]
#[allow(clippy::too_many_arguments)]
pub fn preconditioner(
    py: Python<'_>,
    config: &Configuration,
    kind: &str,
    form: Option<&str>,
    ssor_omega: Option<f64>,
    chebyshev_degree: Option<usize>,
    block_size: Option<usize>,
    block_overlap: Option<usize>,
) -> PyResult<Preconditioner> {
    let kind: PrecondKind = parse(kind)?;
    let form: Form = match form {
        Some(f) => parse(f)?,
        None if kind == PrecondKind::Ilu0 => Form::Average,
        None => Form::Symmetric,
    };
    let d = PrecondOptions::default();
    let options = PrecondOptions {
        ssor_omega: ssor_omega.unwrap_or(d.ssor_omega),
        chebyshev_degree: chebyshev_degree.unwrap_or(d.chebyshev_degree),
        block_size: block_size.unwrap_or(d.block_size),
        block_overlap: block_overlap.unwrap_or(d.block_overlap),
        ..d
    };
    let inner = config.inner.clone();
    let (pc, setup_s) = compute(py, move || {
        let t = Instant::now();
        let pc = with_conf!(&*inner, c => {
            let w = CachedWeights::new(c, form);
            build_preconditioner(c, &w, kind, &options, Par::Rayon)
        });
        pc.map(|pc| (pc, t.elapsed().as_secs_f64()))
    })?
    .py_err(py)?;
    Ok(Preconditioner {
        pc,
        n: config.inner.len(),
        kind,
        form,
        setup_s,
    })
}
