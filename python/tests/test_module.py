"""The rest of the module: test configurations, runs, threads, the GIL."""

import json
import threading
import time

import numpy as np
import pytest

import lmc_sph


def test_arrangements():
    lattice = lmc_sph.arrange("lattice", 400, dim=2)
    assert lattice.shape == (400, 2) and lattice.dtype == np.float64
    # A 20 x 20 lattice: every coordinate a multiple of 1/20.
    np.testing.assert_allclose(lattice * 20, np.round(lattice * 20), atol=1e-12)
    cube = lmc_sph.arrange("perturbed", 512, dim=3, seed=4)
    assert cube.shape == (512, 3) and np.all((cube >= 0) & (cube < 1))
    np.testing.assert_array_equal(cube, lmc_sph.arrange("perturbed", 512, dim=3, seed=4))
    assert not np.array_equal(cube, lmc_sph.arrange("perturbed", 512, dim=3, seed=5))


def test_glass_quality():
    pos, quality = lmc_sph.glass(400, dim=2, seed=1, tolerance=0.02)
    assert pos.shape == (400, 2)
    assert quality["converged"] and quality["max_abs_density_error"] <= 0.02
    # The quality is the density the configuration computes: masses 1/N, h = N^(-1/2).
    rho = lmc_sph.Configuration(pos, 1 / 400, 400**-0.5).density()
    assert abs(np.abs(rho - 1).max() - quality["max_abs_density_error"]) <= 1e-12


def test_shear_map():
    pos = lmc_sph.arrange("random", 100, dim=3, seed=2)
    out = lmc_sph.shear_map(pos, 0.3)
    # y moves by t sin(2 pi x), x and z do not (the sine may differ from numpy's by an ulp).
    np.testing.assert_array_equal(out[:, [0, 2]], pos[:, [0, 2]])
    np.testing.assert_allclose(out[:, 1], pos[:, 1] + 0.3 * np.sin(2 * np.pi * pos[:, 0]), rtol=0, atol=1e-15)
    assert not np.array_equal(out, pos)  # a copy: the input is left as it was


def test_spatial_order_is_a_permutation():
    pos = lmc_sph.arrange("random", 1000, dim=2, seed=3)
    for curve in ["morton", "hilbert"]:
        order = lmc_sph.spatial_order(pos, curve)
        np.testing.assert_array_equal(np.sort(order), np.arange(1000))
        # Consecutive particles along the curve are close: far closer than in random order.
        step = np.linalg.norm(np.diff(pos[order], axis=0), axis=1).mean()
        assert step < 0.25 * np.linalg.norm(np.diff(pos, axis=0), axis=1).mean()


def test_configuration_accessors():
    pos = lmc_sph.arrange("perturbed", 400, dim=2) + 1.0  # outside the box: wrapped
    c = lmc_sph.Configuration(pos, 1 / 400, 0.05)
    assert len(c) == c.n == 400 and c.dim == 2 and c.kernel == "gaussian"
    assert np.all((c.positions >= 0) & (c.positions < 1))
    np.testing.assert_allclose(c.positions, pos - 1.0, atol=1e-15)
    np.testing.assert_array_equal(c.masses, np.full(400, 1 / 400))
    assert "N=400" in repr(c)


def test_run_shear_returns_the_summary_it_writes(tmp_path):
    summary = lmc_sph.run_shear(n=400, arrangement="perturbed", t_end=0.2, out=str(tmp_path))
    with open(tmp_path / "summary.json") as f:
        assert summary == json.load(f)
    standard, conserving = summary["runs"]
    assert (standard["scheme"], conserving["scheme"]) == ("standard", "mass-conserving")
    assert summary["options"]["n"] == 400
    assert conserving["solves"]["max_true_residual"] <= 1e-10
    # The point of the scheme: the density error grows less than the standard scheme's.
    growth = [r["times"][-1]["mean_abs"] / r["times"][0]["mean_abs"] for r in (standard, conserving)]
    assert growth[1] < growth[0]


def test_threads():
    before = lmc_sph.threads()
    try:
        lmc_sph.set_threads(1)
        assert lmc_sph.threads() == 1
        pos = lmc_sph.arrange("perturbed", 900, dim=2)
        c = lmc_sph.Configuration(pos, 1 / 900, 900**-0.5)
        x = np.random.default_rng(1).standard_normal((900, 2))
        y1 = c.operator("symmetric", "on-the-fly") @ x
        lmc_sph.set_threads(2)
        assert lmc_sph.threads() == 2
        # Every thread count gives the same bits (the crate's reductions are ordered).
        np.testing.assert_array_equal(c.operator("symmetric", "on-the-fly") @ x, y1)
    finally:
        lmc_sph.set_threads(before)


def test_gil_is_released_during_a_long_call():
    """While one thread is inside a Rust call of a few tenths of a second, another keeps
    running Python: the longest pause it sees is far shorter than the call. With the GIL
    held it would pause for the whole call."""
    done = {}

    def work():
        t = time.perf_counter()
        lmc_sph.glass(3000, dim=2, seed=1, tolerance=1e-3, max_iterations=150)
        done["seconds"] = time.perf_counter() - t

    worker = threading.Thread(target=work)
    stamps = [time.perf_counter()]
    worker.start()
    while worker.is_alive():
        stamps.append(time.perf_counter())
    worker.join()
    gap = np.diff(stamps).max()
    assert done["seconds"] > 0.1, "the call must be long enough to tell"
    assert gap < 0.5 * done["seconds"]


def test_a_panic_becomes_a_runtime_error():
    """No input reaches Rust code that panics (every check comes first); the guard around
    every call is tested by a private function that panics on the pool on purpose."""
    with pytest.raises(RuntimeError, match="internal error .*a Rust panic.*: on purpose"):
        lmc_sph._panic_for_tests("on purpose")
    # The pool survives it.
    assert lmc_sph.arrange("lattice", 16).shape == (16, 2)


@pytest.mark.parametrize(
    "run,options",
    [
        (lmc_sph.run_sod, dict(nx=100, ny=12, t_end=0.02)),
        (lmc_sph.run_gresho, dict(n=256, t_end=0.02)),
        (lmc_sph.run_kh, dict(n=1024, t_end=0.02)),
        (lmc_sph.run_ring, dict(n=300, orbits=1, viscosity="balsara", kernel="gaussian", h_factor=0.6)),
        (lmc_sph.run_disc, dict(n=800, t_end=0.1, viscosity=["balsara"])),
    ],
)
def test_hydro_runs_return_the_summary_they_write(tmp_path, run, options):
    summary = run(out=str(tmp_path), **options)
    with open(tmp_path / "summary.json") as f:
        assert summary == json.load(f)
    schemes = [r["run"]["scheme"] if "run" in r else r["scheme"] for r in summary["runs"]]
    assert set(schemes) == {"standard", "mass-conserving"}


def test_hydro_run_options_are_checked():
    with pytest.raises(ValueError, match="takes one switch"):
        lmc_sph.run_sod(nx=100, ny=12, t_end=0.02, viscosity=["balsara", "constant"])
    with pytest.raises(ValueError, match="the ring runs `orbits` periods"):
        lmc_sph.run_ring(n=300, t_end=1.0)
    with pytest.raises(ValueError, match="not a square count"):
        lmc_sph.run_kh(n=1000)
    with pytest.raises(ValueError, match="unknown viscosity 'artificial'"):
        lmc_sph.run_gresho(n=256, viscosity="artificial")
    with pytest.raises(ValueError, match="unknown option.*nz"):
        lmc_sph.run_sod(nz=4)
