"""The decorator of every compiled kernel function (docs/design.md, "Speed").

``@kernel(...)`` is ``numba.njit(cache=True, _nrt=False, ...)``. Without NRT
(Numba's runtime for reference-counted arrays) Numba emits no atomic
``NRT_incref``/``NRT_decref`` around array arguments and views. Those atomics
were measured at 28% of a vision call (perf: two ``lock inc/dec``
instructions), and in a ``prange`` the threads update the same counters of
the shared state arrays, so the cache line bounces between cores. Turning
them off doubled the single-arena tick (253k -> 504k robot-ticks/s) and gave
+42% batched, with the same bits (the fingerprint tests).

The price: a kernel function cannot allocate (``np.empty`` inside it fails
to compile, loudly) nor return an array to Python. The kernels never do:
the caller (:class:`swarmevo.arena.batch.ArenaBatch`, ``PackedNetworks``)
owns every array and keeps it alive for the whole call, which is what makes
skipping the counts safe. Functions that allocate (``step_all``) use plain
``njit``. ``_nrt`` is a Numba compiler flag (``numba.core.options``) present
in every release this package supports; tests/arena/test_kernel_nrt.py checks the
compiled code of the tick has no reference counting left.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

__all__ = ["U", "kernel"]

#: The index type of the kernels' hot array accesses, ``a[U(i)]``. Numba wraps a
#: negative signed index around (a compare, a conditional move and an add on
#: every access: they tripled the instructions of the network's inner loop and
#: cost 15% of the whole tick); an unsigned index it takes as it is. Convert the
#: finished index, never mix uint64 and int64 in arithmetic (Numba makes that
#: float64), and only where the index cannot be negative.
U = np.uint64


def kernel(**options: Any):
    """``numba.njit(cache=True, _nrt=False, **options)`` (see the module docstring)."""
    return njit(cache=True, _nrt=False, **options)
