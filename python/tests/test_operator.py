"""Must show 1: the matrix-free operator equals the assembled matrix to round-off, for every
strategy, both forms, 2D and 3D; the rows of the average form sum to one."""

import numpy as np
import pytest
import scipy.sparse
import scipy.sparse.linalg

import lmc_sph
from conftest import EPS

STRATEGIES = ["cached-weights", "cached-neighbours", "on-the-fly"]
FORMS = ["average", "symmetric"]


def roundoff(a_abs, x, counts):
    """A bound on the difference of two evaluations of A x that sum the same k_i terms of
    row i in different orders from weights evaluated by different code paths: (k_i + 16)
    eps (|A| |x|)_i, k_i eps for the summation and a few ulps for each weight (the kernel's
    exponential, 1 / rho), doubled for the two evaluations."""
    scale = a_abs @ np.abs(x)
    if scale.ndim == 2:
        counts = counts[:, None]
    return 2 * (counts + 16) * EPS * scale


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("strategy", STRATEGIES)
def test_linear_operator_equals_assembled(config, form, strategy):
    a = config.assemble(form)
    assert isinstance(a, scipy.sparse.csr_matrix)
    op = config.operator(form, strategy)
    lin = op.as_linear_operator()
    assert isinstance(lin, scipy.sparse.linalg.LinearOperator)
    assert lin.shape == op.shape == a.shape == (config.n, config.n)
    assert op.dtype == np.float64
    rng = np.random.default_rng(7)
    counts = config.neighbour_counts()
    x = rng.standard_normal(config.n)
    xs = rng.standard_normal((config.n, 3))
    for y, ref, inp in [
        (lin @ x, a @ x, x),
        (lin.matvec(x), a @ x, x),
        (lin @ xs, a @ xs, xs),
        (op.matmat(xs), a @ xs, xs),
        (op @ x[:, None], a @ x[:, None], x[:, None]),
    ]:
        assert y.shape == ref.shape
        bound = roundoff(abs(a), inp, counts)
        assert np.all(np.abs(y - ref) <= bound)


def test_matmat_is_columnwise_matvec(sheared2d):
    """One traversal for k columns computes each column as a matvec does (bit for bit: the
    same sum per entry)."""
    op = sheared2d.operator("symmetric", "cached-neighbours")
    xs = np.random.default_rng(8).standard_normal((sheared2d.n, 2))
    y = op.matmat(xs)
    for c in range(2):
        np.testing.assert_array_equal(y[:, c], op.matvec(np.ascontiguousarray(xs[:, c])))


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_average_rows_sum_to_one(config, strategy):
    """A 1 = 1: each row is sum_j m_j W_ij / rho_i with rho_i = sum_j m_j W_ij, equal to one
    up to the k_i-term summation error of either sum (k_i eps each)."""
    counts = config.neighbour_counts()
    ones = np.ones(config.n)
    y = config.operator("average", strategy) @ ones
    assert np.all(np.abs(y - 1.0) <= 2 * (counts + 16) * EPS)
    rows = np.asarray(config.assemble("average").sum(axis=1)).ravel()
    assert np.all(np.abs(rows - 1.0) <= 2 * (counts + 16) * EPS)


def test_symmetric_form(config):
    """S = diag(m rho) A and S = S^T, to the round-off of one product and of the weights."""
    a = config.assemble("average")
    s = config.assemble("symmetric")
    scale = config.masses * config.density()
    diff = s - scipy.sparse.diags(scale) @ a
    assert abs(diff).max() <= 64 * EPS * abs(s).max()
    assert abs(s - s.T).max() <= 64 * EPS * abs(s).max()


def test_csr_matches_neighbour_lists(config):
    a = config.assemble()
    counts = config.neighbour_counts()
    np.testing.assert_array_equal(np.diff(a.indptr), counts)
    assert a.has_sorted_indices
    # Every particle is its own neighbour, with a positive weight.
    assert np.all(a.diagonal() > 0)


def test_density_is_the_row_sum_of_m_w(sheared2d):
    """rho_i = sum_j m_j W_ij: the symmetric form's row i is m_i m_j W_ij, so its row sum
    over m_i is rho_i."""
    s = sheared2d.assemble("symmetric")
    rho = np.asarray(s.sum(axis=1)).ravel() / sheared2d.masses
    counts = sheared2d.neighbour_counts()
    rel = np.abs(rho - sheared2d.density()) / sheared2d.density()
    assert np.all(rel <= 2 * (counts + 16) * EPS)


def test_products_into_out(sheared2d):
    """`out=` receives the product (the same object is returned); an `out` sharing memory
    with x, of another shape or dtype, is refused."""
    op = sheared2d.operator("symmetric")
    x = np.random.default_rng(9).standard_normal((sheared2d.n, 2))
    out = np.empty_like(x)
    assert op.matmat(x, out=out) is out
    np.testing.assert_array_equal(out, op.matmat(x))
    pc = lmc_sph.preconditioner(sheared2d, "ic0")
    z = np.empty(sheared2d.n)
    r = np.ascontiguousarray(x[:, 0])
    assert pc.matvec(r, out=z) is z
    np.testing.assert_array_equal(z, pc @ r)
    with pytest.raises(ValueError, match="must not share memory with x"):
        op.matmat(x, out=x)
    with pytest.raises(ValueError, match="out must be C-contiguous with x's shape"):
        op.matmat(x, out=np.empty((sheared2d.n, 3)))
    with pytest.raises(ValueError, match="out must be a float64 numpy array"):
        op.matvec(r, out=np.empty(sheared2d.n, dtype=np.float32))
