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

import hashlib
import os
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

__all__ = ["U", "cache_dir", "kernel", "njit"]

_ROOT = Path(__file__).resolve().parent
#: the packages whose code (constants included) is compiled, and this module
_COMPILED = frozenset({"genome", "network", "arena", "_jit.py"})


def cache_dir() -> Path:
    """Where our compiled kernels are cached: a folder keyed by a hash of the
    source of every module that compiles code.

    Numba checks only the timestamp of the file that defines a cached
    function, not of the files its callees live in, so an edit to (say) the
    vision sensor would leave the cached arena kernel running the old code.
    Keying the cache by the source of the compiled packages (genome,
    network, arena: their constants are compiled in too) and of every other
    module that uses Numba makes any edit there start a fresh cache, and an
    edit anywhere else (the command line, the reports) keep it. Hashing those
    files takes about a millisecond.
    """
    from swarmevo import __version__

    digest = hashlib.sha256(__version__.encode())
    for path in sorted(_ROOT.rglob("*.py")):
        text = path.read_bytes()
        part = path.relative_to(_ROOT).parts[0]
        if part in _COMPILED or b"numba" in text or b"swarmevo._jit" in text:
            digest.update(path.relative_to(_ROOT).as_posix().encode())
            digest.update(text)
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "swarmevo" / f"numba-{digest.hexdigest()[:16]}"


def _install_cache_locator() -> None:
    """Cache this package's kernels in :func:`cache_dir`, and nothing else's.

    A Numba cache locator (the object that says where a function's cache
    lives) that answers only for functions defined in this package goes first
    in Numba's list; every other package's functions fall through to Numba's
    own locators as if we were not there. ``numba.config`` and the environment
    are left alone, and a ``NUMBA_CACHE_DIR`` the user set wins for us too.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    from numba.core import caching

    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    if impl is None:  # a Numba whose caching we do not know: its own locators decide
        return
    if any(getattr(c, "swarmevo_locator", False) for c in impl._locator_classes):
        return

    class SwarmevoCacheLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
        swarmevo_locator = True

        def __init__(self, py_func: Any, py_file: str) -> None:
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = str(cache_dir() / self.get_suitable_cache_subpath(py_file))

        def get_cache_path(self) -> str:
            return self._cache_path

        @classmethod
        def from_function(cls, py_func: Any, py_file: str):  # noqa: ANN206 - Numba's protocol
            try:
                ours = Path(py_file).resolve().is_relative_to(_ROOT)
            except (OSError, ValueError):
                return None
            if not ours:
                return None
            try:
                return super().from_function(py_func, py_file)
            except OSError:  # no home or a read-only one: Numba's own locators decide
                return None

    impl._locator_classes = [SwarmevoCacheLocator, *impl._locator_classes]


_install_cache_locator()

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
