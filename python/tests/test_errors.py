"""Must show 4: bad input is a ValueError carrying the Rust message; a solver that hits its
cap is a RuntimeError (SolverError) with the statistics in `.stats`."""

import numpy as np
import pytest

import lmc_sph

N = 400


@pytest.fixture(scope="module")
def pos():
    return lmc_sph.arrange("perturbed", N, dim=2, seed=1)


def make(pos, masses=1.0 / N, h=N**-0.5, **kw):
    return lmc_sph.Configuration(pos, masses, h, **kw)


@pytest.mark.parametrize(
    "change,message",
    [
        (lambda p: p[:, 0], r"positions must have shape \(N, 2\) or \(N, 3\), got \[400\]"),
        (lambda p: np.hstack([p, p]), r"shape \(N, 2\) or \(N, 3\), got \[400, 4\]"),
        (lambda p: p.astype(np.float32), "positions must have dtype float64, got float32"),
        (lambda p: (p * 100).astype(np.int64), "positions must have dtype float64, got int64"),
        (lambda p: p[:0], "the particle set is empty"),
    ],
)
def test_bad_positions(pos, change, message):
    with pytest.raises(ValueError, match=message):
        make(change(pos.copy()))


def test_nan_and_infinite_positions(pos):
    p = pos.copy()
    p[7, 1] = np.nan
    with pytest.raises(ValueError, match=r"position coordinate at index 7 is not finite \(NaN\)"):
        make(p)
    p[7, 1] = np.inf
    with pytest.raises(ValueError, match="not finite"):
        make(p)


@pytest.mark.parametrize("bad", [0.0, -1.0])
def test_non_positive_masses_and_h(pos, bad):
    masses = np.full(N, 1.0 / N)
    masses[5] = bad
    with pytest.raises(ValueError, match=f"mass at index 5 must be positive, got {bad:g}"):
        make(pos, masses=masses)
    with pytest.raises(ValueError, match="smoothing length at index 0 must be positive"):
        make(pos, h=bad)


def test_bad_lengths_and_boxes(pos):
    with pytest.raises(ValueError, match=r"masses must be a number or have shape \(400,\)"):
        make(pos, masses=np.ones(N - 1))
    with pytest.raises(ValueError, match="h must have dtype float64"):
        make(pos, h=np.ones(N, dtype=np.int32))
    with pytest.raises(ValueError, match="box and periodic need 2 entries"):
        make(pos, box=(1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="invalid box"):
        make(pos, box=(1.0, -1.0))
    with pytest.raises(ValueError, match="does not fit periodic axis"):
        make(pos, h=0.3)


@pytest.mark.parametrize(
    "call,message",
    [
        (lambda c: lmc_sph.Configuration(c.positions, 1.0, 0.05, kernel="spline"), "unknown kernel 'spline'"),
        (lambda c: c.operator(form="transposed"), "unknown operator form 'transposed'"),
        (lambda c: c.operator(strategy="cached"), "unknown operator strategy 'cached'"),
        (lambda c: c.assemble("both"), "unknown operator form 'both'"),
        (lambda c: lmc_sph.solve(c, np.zeros(N), solver="lsqr"), "unknown solver 'lsqr'"),
        (lambda c: lmc_sph.solve(c, np.zeros(N), precond="amg"), "unknown preconditioner 'amg'"),
        (lambda c: lmc_sph.preconditioner(c, "ilu1"), "unknown preconditioner 'ilu1'"),
        (lambda c: lmc_sph.arrange("grid", 100), "unknown arrangement 'grid'"),
        (lambda c: lmc_sph.run_shear(n=100, schemes=["sph"]), "unknown scheme 'sph'"),
        (lambda c: lmc_sph.run_shear(n=100, steps=3), "unknown option.*steps"),
        (lambda c: lmc_sph.spatial_order(c.positions, "peano"), "unknown curve 'peano'"),
    ],
)
def test_unknown_names(pos, call, message):
    with pytest.raises(ValueError, match=message) as e:
        call(make(pos))
    # The Rust message lists the names that are accepted.
    if "operator" in message or "solver" in message or "kernel" in message:
        assert "expected one of" in str(e.value)


def test_bad_vectors(pos):
    c = make(pos)
    op = c.operator()
    with pytest.raises(ValueError, match=r"x must have shape \(400,\) or \(400, k\)"):
        op.matvec(np.ones(N + 1))
    with pytest.raises(ValueError, match="x must have dtype float64, got int64"):
        op @ np.ones(N, dtype=np.int64)
    with pytest.raises(ValueError, match="matmat takes an"):
        op.matmat(np.ones(N))
    with pytest.raises(ValueError, match=r"v must have shape"):
        lmc_sph.solve(c, np.ones((N, 2, 1)))
    with pytest.raises(ValueError, match="x0 must have v's shape"):
        lmc_sph.solve(c, np.ones((N, 2)), x0=np.ones(N))
    v = np.ones(N)
    v[3] = np.nan
    with pytest.raises(ValueError, match="fluid velocity at index 3 is not finite"):
        lmc_sph.solve(c, v)
    with pytest.raises(ValueError, match="invalid rtol"):
        lmc_sph.solve(c, np.ones(N), tol=-1.0)
    with pytest.raises(ValueError, match="does not suit"):
        lmc_sph.solve(c, np.ones(N), solver="gmres", precond="ic0")


def test_solver_cap_is_a_runtime_error_with_stats(pos):
    c = make(lmc_sph.shear_map(pos, 1.0))
    v = np.sin(2 * np.pi * c.positions[:, 0])
    with pytest.raises(RuntimeError, match="solver cg stopped: max-iterations after 3 iterations") as e:
        lmc_sph.solve(c, v, precond="jacobi", tol=1e-12, max_iter=3)
    assert isinstance(e.value, lmc_sph.SolverError)
    stats = e.value.stats
    assert stats["reason"] == "max-iterations"
    assert stats["iterations"] == 3
    assert stats["precond"] == "jacobi"
    assert len(stats["residual_history"]) == 4
    assert stats["true_residual"] > 1e-12


def test_errors_without_statistics_still_have_the_attribute():
    """A run stopped by an error that is no solve's still raises SolverError; its stats are
    None (here: a restart file that does not exist is an I/O failure)."""
    with pytest.raises(RuntimeError) as e:
        lmc_sph.run_shear(n=100, arrangement="perturbed", t_end=0.02, restart="/nonexistent/s.csv")
    assert isinstance(e.value, lmc_sph.SolverError)
    assert e.value.stats is None
