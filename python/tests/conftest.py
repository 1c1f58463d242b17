"""Shared configurations: small, so the whole suite runs in seconds."""

import numpy as np
import pytest

import lmc_sph

# Machine epsilon of float64: the unit of every round-off bound in these tests.
EPS = np.finfo(np.float64).eps


def unit_box(positions, kernel="gaussian", h_factor=1.0, **kw):
    """Equal masses 1/N and h = h_factor N^(-1/d) in the periodic unit box (as the crate's
    `unit_box_particles`)."""
    n, d = positions.shape
    return lmc_sph.Configuration(positions, 1.0 / n, h_factor * n ** (-1.0 / d), kernel=kernel, **kw)


@pytest.fixture(scope="session")
def sheared2d():
    """The 2D perturbed lattice sheared to t = 1 by the exact map (N = 2500): the
    configuration of the paper's test after one dynamical time of the standard scheme."""
    return unit_box(lmc_sph.shear_map(lmc_sph.arrange("perturbed", 2500, dim=2, seed=1), 1.0))


@pytest.fixture(scope="session")
def sheared3d():
    """The same in 3D (N = 1000)."""
    return unit_box(lmc_sph.shear_map(lmc_sph.arrange("perturbed", 1000, dim=3, seed=2), 1.0))


@pytest.fixture(scope="session")
def open_varied2d():
    """A 2D random arrangement in a box of lengths (2, 1), open along y, with per-particle
    masses and smoothing lengths and the Wendland C4 kernel: every row scale different."""
    rng = np.random.default_rng(3)
    n = 800
    pos = rng.random((n, 2)) * [2.0, 1.0]
    masses = rng.uniform(0.5, 1.5, n) / n
    h = rng.uniform(0.8, 1.2, n) * 2.0 * n**-0.5
    return lmc_sph.Configuration(
        pos, masses, h, box=(2.0, 1.0), periodic=(True, False), kernel="wendland-c4"
    )


@pytest.fixture(scope="session", params=["sheared2d", "sheared3d", "open_varied2d"])
def config(request):
    return request.getfixturevalue(request.param)
