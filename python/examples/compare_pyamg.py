"""Our ic0 and ic1 against pyamg's smoothed aggregation on the sheared configurations.

The system: Eq. (1) on the 2D perturbed lattice sheared to t = 1 by the exact map (the
standard scheme's particles after one dynamical time), equal masses, h = N^(-1/2), the
Gaussian, particles renumbered along a Morton curve (as `lmc-sph bench` does), v = (0, sin
2 pi x). Every method solves the symmetric form S xdot = diag(m rho) v from zero to a
relative residual of 1e-10:

- `lmc_sph.solve` with CG + ic0 and CG + ic1 (stopping on ||v - A xdot|| / ||v|| in the
  2-norm and the max norm);
- pyamg's smoothed aggregation on the assembled S (built by `Configuration.assemble`),
  as a preconditioner of CG (`accel="cg"`, stopping on ||b - S x|| / ||b||);
- scipy's CG with our operator and our ic0 as `M`.

Times are wall-clock seconds of setup (preconditioner or hierarchy) and solve; the
residual column is ||v - A xdot|| / ||v|| recomputed with scipy on the assembled A.

    pip install ./python pyamg && python python/examples/compare_pyamg.py [N ...]
"""

import sys
import time

import numpy as np
import scipy.sparse.linalg

import lmc_sph

try:
    import pyamg
except ImportError:  # the table's other rows do not need it
    pyamg = None

TOL = 1e-10


def configuration(n):
    pos = lmc_sph.shear_map(lmc_sph.arrange("perturbed", n, dim=2, seed=1), 1.0)
    config = lmc_sph.Configuration(pos, 1.0 / n, n**-0.5)
    order = lmc_sph.spatial_order(config.positions, "morton")
    return lmc_sph.Configuration(config.positions[order], 1.0 / n, n**-0.5)


def rows(n):
    config = configuration(n)
    v = np.sin(2 * np.pi * config.positions[:, 0])
    a = config.assemble("average")
    x0 = np.zeros(n)

    def residual(x):
        return np.linalg.norm(a @ x - v) / np.linalg.norm(v)

    for pc in ["ic0", "ic1"]:
        x, s = lmc_sph.solve(config, v, solver="cg", precond=pc, tol=TOL, x0=x0)
        yield f"lmc_sph cg + {pc}", s["iterations"], s["setup_s"], s["solve_s"], residual(x)

    s_op = config.operator("symmetric").as_linear_operator()
    b = config.masses * config.density() * v
    m = lmc_sph.preconditioner(config, "ic0")
    count = []
    t = time.perf_counter()
    x, info = scipy.sparse.linalg.cg(
        s_op, b, x0=x0, rtol=TOL, atol=0.0, M=m.as_linear_operator(), maxiter=1000,
        callback=lambda xk: count.append(1),
    )
    solve_s = time.perf_counter() - t
    yield "scipy cg + our ic0", len(count) if info == 0 else f"> {len(count)}", m.setup_s, solve_s, residual(x)

    if pyamg is None:
        return
    s = config.assemble("symmetric")
    t = time.perf_counter()
    ml = pyamg.smoothed_aggregation_solver(s, symmetry="symmetric")
    setup_s = time.perf_counter() - t
    res = []
    t = time.perf_counter()
    x = ml.solve(b, x0=x0, tol=TOL, accel="cg", maxiter=1000, residuals=res)
    solve_s = time.perf_counter() - t
    yield f"pyamg SA + cg ({len(ml.levels)} levels)", len(res) - 1, setup_s, solve_s, residual(x)


def main(counts):
    print(f"lmc_sph {lmc_sph.__version__} on {lmc_sph.threads()} threads; "
          f"pyamg {pyamg.__version__ if pyamg else 'not installed'}; tolerance {TOL:g}")
    print()
    print("| N | method | iterations | setup s | solve s | total s | ‖v − A ẋ‖/‖v‖ |")
    print("|---:|---|---:|---:|---:|---:|---:|")
    for n in counts:
        for name, iters, setup, solve, res in rows(n):
            print(f"| {n:.0e} | {name} | {iters} | {setup:.3f} | {solve:.3f} | {setup + solve:.3f} | {res:.1e} |",
                  flush=True)


if __name__ == "__main__":
    main([int(float(a)) for a in sys.argv[1:]] or [10_000, 100_000])
