"""Must show 2: scipy's CG with our operator and our ic0 converges in our CG's iterations
(+-1); our solve's xdot meets the tolerance when the residual is recomputed by scipy."""

import numpy as np
import pytest
import scipy.sparse.linalg

import lmc_sph
from conftest import EPS

TOL = 1e-10


def shear_velocity(config):
    """v = (0, sin 2 pi x): the paper's shear flow, (N, d)."""
    v = np.zeros((config.n, config.dim))
    v[:, 1] = np.sin(2 * np.pi * config.positions[:, 0])
    return v


def first_below(history, tol):
    """The iterations after which the monitored residual first met `tol` (history[0] is
    the residual before the first iteration)."""
    return next(i for i, r in enumerate(history) if r <= tol)


@pytest.mark.parametrize("fixture", ["sheared2d", "sheared3d"])
def test_scipy_cg_with_our_operator_and_ic0(request, fixture):
    """CG on S x = diag(m rho) v, from zero, to 1e-10. Our CG monitors ||v - A x|| / ||v||
    (S's residual weighted by 1 / (m rho)), scipy's ||b - S x|| / ||b||: norms within a
    factor max(rho) / min(rho) < 4 of each other here, which moves the stopping iteration
    by at most one at the rate (about a decade per iteration) ic0 gives. Our solve goes on
    until the max norm meets the tolerance too; the comparison is with the iteration its
    2-norm got there, the criterion scipy applies."""
    config = request.getfixturevalue(fixture)
    v = shear_velocity(config)[:, 1]
    x0 = np.zeros(config.n)
    _, stats = lmc_sph.solve(config, v, solver="cg", precond="ic0", tol=TOL, x0=x0)
    assert stats["precond"] == "ic0" and stats["reason"] == "converged"
    ours = first_below(stats["residual_history"], TOL)
    assert ours <= stats["iterations"]

    s = config.operator("symmetric").as_linear_operator()
    m = lmc_sph.preconditioner(config, "ic0").as_linear_operator()
    b = config.masses * config.density() * v
    iterations = []
    x, info = scipy.sparse.linalg.cg(
        s, b, x0=x0, rtol=TOL, atol=0.0, M=m, maxiter=200, callback=lambda xk: iterations.append(1)
    )
    assert info == 0
    assert abs(len(iterations) - ours) <= 1
    # Both answer the same system: within the tolerance's worth of each other.
    xdot, _ = lmc_sph.solve(config, v, precond="ic0", tol=TOL, x0=x0)
    assert np.linalg.norm(x - xdot) <= 100 * TOL * np.linalg.norm(xdot)


def residual(config, xdot, v):
    """||A xdot - v|| / ||v|| per column, the largest, with scipy on the assembled A (a
    column with v = 0, the shear's x component, counts as 0 where A xdot is 0 there too)."""
    a = config.assemble("average")
    r = np.linalg.norm((a @ xdot - v).reshape(config.n, -1), axis=0)
    nv = np.linalg.norm(v.reshape(config.n, -1), axis=0)
    rel = np.where(nv > 0, r / np.where(nv > 0, nv, 1.0), np.where(r > 0, np.inf, 0.0))
    return rel.max()


# scipy sums each row in another order than our check does: the two residuals differ by at
# most (k + 16) eps ||A|| ||xdot|| / ||v|| ~ 1e-13 here (k <= 120 neighbours, ||xdot|| ~
# ||v||), far below the tolerance; the margin below is that round-off, not a looser test.
ROUNDOFF = 1e-12


@pytest.mark.parametrize(
    "solver,precond", [("cg", "ic1"), ("cg", "ic0"), ("minres", "ic0"), ("gmres", "ilu0"), ("bicgstab", None), ("direct", None)]
)
def test_solve_meets_tolerance_by_scipy(sheared2d, solver, precond):
    v = shear_velocity(sheared2d)
    xdot, stats = lmc_sph.solve(sheared2d, v, solver=solver, precond=precond, tol=TOL)
    assert xdot.shape == v.shape
    assert stats["reason"] == "converged"
    assert max(stats["true_residual"], stats["true_residual_inf"]) <= TOL
    assert residual(sheared2d, xdot, v) <= TOL + ROUNDOFF


def test_solve_columns_and_shapes(sheared3d):
    """v of shape (N,) gives xdot of shape (N,); (N, k) solves k right-hand sides at once,
    each to the tolerance."""
    v = shear_velocity(sheared3d)
    xdot, stats = lmc_sph.solve(sheared3d, v, tol=TOL)
    assert xdot.shape == (sheared3d.n, 3)
    assert residual(sheared3d, xdot[:, 1], v[:, 1]) <= TOL + ROUNDOFF
    one, _ = lmc_sph.solve(sheared3d, np.ascontiguousarray(v[:, 1]), tol=TOL)
    assert one.shape == (sheared3d.n,)
    assert residual(sheared3d, one, v[:, 1]) <= TOL + ROUNDOFF
    hist = stats["residual_history"]
    assert isinstance(hist, np.ndarray) and hist[0] > hist[-1]
    assert stats["applications"] >= stats["iterations"] + 1
    assert stats["setup_s"] >= 0 and stats["solve_s"] > 0


def test_our_preconditioners_in_scipy_gmres(open_varied2d):
    """ilu0 (built from A) as the preconditioner of scipy's GMRES on A."""
    config = open_varied2d
    v = np.cos(2 * np.pi * config.positions[:, 1])
    a = config.operator("average").as_linear_operator()
    m = lmc_sph.preconditioner(config, "ilu0")
    assert m.form == "average" and m.name == "ilu0"
    x, info = scipy.sparse.linalg.gmres(a, v, rtol=TOL, atol=0.0, M=m.as_linear_operator(), restart=50, maxiter=20)
    assert info == 0
    assert residual(config, x, v) <= 10 * TOL


def test_preconditioner_products(sheared2d):
    """M^-1 applied to k columns at once is each column's M^-1, and the exact
    preconditioner inverts S (to the conditioning's worth of round-off)."""
    ic = lmc_sph.preconditioner(sheared2d, "ic1")
    r = np.random.default_rng(4).standard_normal((sheared2d.n, 2))
    z = ic.matmat(r)
    for c in range(2):
        np.testing.assert_allclose(z[:, c], ic @ np.ascontiguousarray(r[:, c]), rtol=1e-14, atol=0)
    exact = lmc_sph.preconditioner(sheared2d, "exact")
    s = sheared2d.assemble("symmetric")
    y = s @ exact.matvec(r[:, 0].copy())
    assert np.linalg.norm(y - r[:, 0]) <= 1e6 * EPS * np.linalg.norm(r[:, 0])
