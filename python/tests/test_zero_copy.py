"""Must show 3 (the part that is a test): `assemble()` hands scipy three arrays that the
Rust code filled, and no copy of any of them is made on the Python side."""

import tracemalloc

import numpy as np
import pytest


def owner(a):
    """The object at the end of an array's chain of bases, with whether any array on the
    way owns its memory."""
    owns = False
    while isinstance(a, np.ndarray):
        owns |= a.flags.owndata
        a = a.base
    return a, owns


@pytest.mark.parametrize("form", ["average", "symmetric"])
def test_assemble_shares_the_rust_arrays(sheared2d, form):
    sheared2d.assemble(form)  # the first call imports scipy.sparse: not measured
    tracemalloc.start()
    try:
        a = sheared2d.assemble(form)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    n, nnz = sheared2d.n, int(sheared2d.neighbour_counts().sum())
    # The three arrays and their sizes: values float64, indices and offsets int32.
    assert a.nnz == nnz
    assert (a.data.dtype, a.data.size) == (np.float64, nnz)
    assert (a.indices.dtype, a.indices.size) == (np.int32, nnz)
    assert (a.indptr.dtype, a.indptr.size) == (np.int32, n + 1)
    # numpy reports every buffer it allocates to tracemalloc; Rust's allocations are not
    # traced. A copy of even the smallest array (the offsets, 4 (N + 1) bytes) on the Python
    # side would show in the peak; what is left is a few small objects.
    assert peak < a.indptr.nbytes // 4
    # Each array's memory belongs to the Rust vector it was handed over as: no array in its
    # chain of views owns memory, and the chain ends at a non-numpy owner.
    for arr in (a.data, a.indices, a.indptr):
        base, owns = owner(arr)
        assert not owns
        assert base is not None and not isinstance(base, np.ndarray)


def test_application_output_is_handed_over(sheared2d):
    """An application's result is the vector the Rust code wrote, not a copy of it."""
    op = sheared2d.operator()
    x = np.ones((sheared2d.n, 2))
    op.matmat(x)
    tracemalloc.start()
    try:
        y = op.matmat(x)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert y.shape == x.shape
    assert peak < y.nbytes // 4
    assert not owner(y)[1]
