"""Load another checkout's copy of one kernel module, for side-by-side timings.

On a shared machine whole-benchmark figures move by 10-30% from one minute to
the next, and by up to 2x over an hour: only versions timed in the same
process, in alternating rounds, compare. The developer's tools
:mod:`tools.vision_ab` and :mod:`tools.network_ab`
load both copies with :func:`load_copy`.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

__all__ = ["find_module_file", "load_copy"]


def find_module_file(path: Path | str, relative: str) -> Path:
    """``relative`` (e.g. ``"arena/vision.py"``) under a checkout's root, its ``src``
    folder, or ``path`` itself when it is the file."""
    path = Path(path)
    for candidate in (path, path / "swarmevo" / relative, path / "src/swarmevo" / relative):
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"no swarmevo/{relative} under {path}")


def load_copy(file: Path, name: str, folder: Path) -> ModuleType:
    """The module in ``file``, compiled afresh without the on-disk cache, as the module
    ``name`` (its patched copy in ``folder``); its imports of other swarmevo
    modules resolve to the installed package."""
    src = Path(file).read_text()
    # swarmevo._jit.kernel and njit without cache=True: a fresh compile of exactly
    # this text, and no cache files left behind for the temporary copy
    src = src.replace("from swarmevo._jit import kernel\n",
                      "from numba import njit as _njit\n\n\n"
                      "def kernel(**options):\n"
                      "    return _njit(cache=False, _nrt=False, **options)\n", 1)
    src = src.replace("@njit(cache=True", "@njit(cache=False")
    target = Path(folder) / f"{name}.py"
    target.write_text(src)
    spec = importlib.util.spec_from_file_location(name, target)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load {target}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module
