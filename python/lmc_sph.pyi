"""SPH with local mass conservation (Imaeda & Inutsuka): Eq. (1), A xdot = v, from Python.

A `Configuration` holds particles in a box with a kernel, their neighbour lists and
density. Its `operator()` applies A (or S = diag(m rho) A) through the Rust code, with
scipy's `LinearOperator` interface; `assemble()` returns the matrix as a
`scipy.sparse.csr_matrix`; `preconditioner()` builds the Rust preconditioners (usable as
scipy's `M=`); `solve()` runs the Rust solvers. Bad input raises `ValueError`; a solve
that stops short raises `SolverError`, a `RuntimeError` with the statistics in `.stats`.
Every call releases the GIL while it computes, on a thread pool `set_threads` sizes.
"""

from os import PathLike
from typing import Any, Literal, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt
import scipy.sparse
import scipy.sparse.linalg

__version__: str

Form = Literal["average", "symmetric"]
Strategy = Literal["cached-weights", "cached-neighbours", "on-the-fly"]
KernelName = Literal[
    "gaussian", "cubic-spline", "quintic-spline", "wendland-c2", "wendland-c4", "wendland-c6"
]
SolverName = Literal["cg", "gmres", "minres", "bicgstab", "direct"]
PrecondName = Literal[
    "none", "jacobi", "ssor", "ic0", "ic1", "ilu0", "chebyshev", "block-jacobi", "exact"
]
ArrangementName = Literal["lattice", "hex", "random", "perturbed", "glass"]
Floats = npt.NDArray[np.float64]
PerParticle = Union[float, npt.NDArray[np.float64]]

class SolverError(RuntimeError):
    """A solve (or run) that stopped without meeting its tolerance."""

    stats: Optional[dict[str, Any]]
    """The statistics up to the stop (the dict `solve` returns); None where the failure
    had none (e.g. an I/O error of a run)."""

class Configuration:
    """Particles in a box with a kernel: neighbour lists (every pair within the support,
    each particle with itself) and the summation density, built once.

    positions: float64 (N, 2) or (N, 3), wrapped into the box along periodic axes.
    masses, h: a number or a float64 (N,) array, positive.
    box: the box lengths (unit box by default), lower corner at the origin.
    periodic: per axis (all by default; the support must be below half a periodic length).
    """

    def __init__(
        self,
        positions: Floats,
        masses: PerParticle,
        h: PerParticle,
        box: Optional[Sequence[float]] = None,
        periodic: Optional[Sequence[bool]] = None,
        kernel: KernelName = "gaussian",
    ) -> None: ...
    def __len__(self) -> int: ...
    @property
    def n(self) -> int:
        """The number of particles."""
    @property
    def dim(self) -> int:
        """The dimension (2 or 3)."""
    @property
    def kernel(self) -> str:
        """The kernel's name."""
    @property
    def positions(self) -> Floats:
        """The positions as stored (wrapped), a new (N, d) array."""
    @property
    def masses(self) -> Floats:
        """The masses, a new (N,) array."""
    @property
    def h(self) -> Floats:
        """The smoothing lengths, a new (N,) array."""
    def density(self) -> Floats:
        """rho_i = sum_j m_j W_ij, a new (N,) array."""
    def neighbour_counts(self) -> npt.NDArray[np.int64]:
        """Neighbours of each particle, itself included (the nonzeros of each row)."""
    def operator(self, form: Form = "average", strategy: Strategy = "cached-weights") -> Operator:
        """A (rows summing to one) or S = diag(m rho) A, applied by the Rust code."""
    def assemble(self, form: Form = "average") -> scipy.sparse.csr_matrix:
        """The operator as a csr_matrix over the three CSR arrays the Rust code filled
        (float64 values, int32 indices and offsets; int64 from 2^31 entries), no copy."""

class Operator:
    """The operator of one configuration. Products take float64 (N,), (N, 1) or (N, k)
    arrays and return a new array of the same shape; the GIL is released meanwhile."""

    @property
    def shape(self) -> Tuple[int, int]: ...
    @property
    def dtype(self) -> np.dtype[np.float64]: ...
    @property
    def form(self) -> Form: ...
    @property
    def strategy(self) -> Strategy: ...
    def matvec(self, x: Floats, out: Optional[Floats] = None) -> Floats:
        """A @ x, x of shape (N,) or (N, 1); into `out` (float64, C-contiguous, x's shape,
        not sharing x's memory) when given, which is returned."""
    def matmat(self, x: Floats, out: Optional[Floats] = None) -> Floats:
        """A @ X, X of shape (N, k): one neighbour traversal for the k columns."""
    def __matmul__(self, x: Floats) -> Floats: ...
    def as_linear_operator(self) -> scipy.sparse.linalg.LinearOperator:
        """A scipy LinearOperator applied by this operator (rmatvec for the symmetric form)."""

class Preconditioner:
    """z = M^-1 r by a Rust preconditioner; scipy's `M=` through `as_linear_operator()`."""

    @property
    def shape(self) -> Tuple[int, int]: ...
    @property
    def dtype(self) -> np.dtype[np.float64]: ...
    @property
    def name(self) -> str: ...
    @property
    def form(self) -> Form:
        """The form of the matrix it was built from."""
    @property
    def setup_s(self) -> float:
        """Seconds its construction took."""
    def matvec(self, x: Floats, out: Optional[Floats] = None) -> Floats: ...
    def matmat(self, x: Floats, out: Optional[Floats] = None) -> Floats: ...
    def __matmul__(self, x: Floats) -> Floats: ...
    def as_linear_operator(self) -> scipy.sparse.linalg.LinearOperator: ...

def preconditioner(
    config: Configuration,
    kind: PrecondName = "ic0",
    form: Optional[Form] = None,
    *,
    ssor_omega: Optional[float] = None,
    chebyshev_degree: Optional[int] = None,
    block_size: Optional[int] = None,
    block_overlap: Optional[int] = None,
) -> Preconditioner:
    """A preconditioner built from the weights in `form` (default symmetric; average for
    ilu0). ic0 and ic1 need the symmetric form."""

def solve(
    config: Configuration,
    v: Floats,
    solver: SolverName = "cg",
    precond: Optional[PrecondName] = None,
    tol: float = 1e-10,
    max_iter: int = 1000,
    x0: Optional[Floats] = None,
    *,
    strategy: Strategy = "cached-weights",
    atol: float = 0.0,
    restart: int = 50,
    joint: bool = False,
) -> Tuple[Floats, dict[str, Any]]:
    """Solves A xdot = v (v of shape (N,) or (N, k)); returns (xdot, stats). x0 defaults
    to v. stats: solver, precond, iterations, applications, precond_applications, setup_s,
    solve_s, true_residual, true_residual_inf, reason, residual_history. Raises
    SolverError when the solve stops short."""

def arrange(
    arrangement: ArrangementName,
    n: int,
    dim: int = 2,
    seed: int = 1,
    kernel: KernelName = "gaussian",
    h_factor: float = 1.0,
) -> Floats:
    """n positions in the periodic unit box, (n, dim)."""

def glass(
    n: int,
    dim: int = 2,
    seed: int = 1,
    kernel: KernelName = "gaussian",
    h_factor: float = 1.0,
    *,
    tolerance: float = 0.01,
    max_iterations: int = 1000,
    start: Literal["random", "jittered"] = "random",
) -> Tuple[Floats, dict[str, Any]]:
    """A glass relaxed to max |rho - 1| <= tolerance, and its quality."""

def shear_map(positions: Floats, t: float) -> Floats:
    """y <- y + t sin(2 pi x) on a copy of positions (not wrapped)."""

def spatial_order(
    positions: Floats, curve: Literal["morton", "hilbert"] = "morton"
) -> npt.NDArray[np.int64]:
    """The permutation along a space-filling curve: positions[order] is renumbered."""

def run_shear(
    *,
    n: int = ...,
    dim: int = ...,
    arrangement: ArrangementName = ...,
    seed: int = ...,
    kernel: KernelName = ...,
    h_factor: float = ...,
    t_end: float = ...,
    dt: float = ...,
    courant: Optional[float] = ...,
    integrator: str = ...,
    solver: SolverName = ...,
    precond: Optional[PrecondName] = ...,
    strategy: Strategy = ...,
    tol: float = ...,
    max_iter: int = ...,
    velocity: Literal["prescribed", "evolved"] = ...,
    gradient: str = ...,
    schemes: Sequence[Literal["standard", "mass-conserving"]] = ...,
    diag_every: float = ...,
    snapshot_times: Sequence[float] = ...,
    figure_time: float = ...,
    out: Optional[Union[str, PathLike[str]]] = ...,
    restart: Optional[Union[str, PathLike[str]]] = ...,
) -> dict[str, Any]:
    """The paper's shear test with `lmc-sph shear`'s defaults; the summary dict it writes
    as summary.json."""

def run_sod(**options: Any) -> dict[str, Any]:
    """The Sod shock tube, both schemes (`lmc-sph sod`'s defaults and options: dim, nx, ny,
    smooth and the shared schemes, kernel, h_factor, integrator, solver, precond, strategy,
    tol, max_iter, t_end, dt, courant, gamma, viscosity, alpha, out, vtk, restart); the
    summary dict it writes."""

def run_gresho(**options: Any) -> dict[str, Any]:
    """The Gresho–Chan vortex (n, seed, convergence, n_max and the shared options)."""

def run_kh(**options: Any) -> dict[str, Any]:
    """McNally's Kelvin–Helmholtz instability (n, a square count; seed_amplitude; shared)."""

def run_ring(**options: Any) -> dict[str, Any]:
    """The cold Keplerian ring (n, orbits, viscosity a name or a list; shared, no t_end)."""

def run_disc(**options: Any) -> dict[str, Any]:
    """Hopkins' uniform disc (n, viscosity a name or a list; shared)."""

def set_threads(threads: int) -> None:
    """Threads of every later call (0: rayon's default, RAYON_NUM_THREADS or one per CPU).
    Any time; a call already running keeps its pool."""

def threads() -> int:
    """Threads the next call runs on."""
