"""Lazy package attributes (PEP 562), shared by the package ``__init__`` files.

Importing a package then costs nothing: no Numba kernel compiles and no
matplotlib loads until a name is used.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(
    package: str, namespace: dict[str, Any], exports: Mapping[str, str],
    keep_module_names: frozenset[str] = frozenset(),
) -> tuple[Callable[[str], Any], Callable[[], list[str]], list[str]]:
    """``(__getattr__, __dir__, __all__)`` for ``package``.

    ``exports`` maps each public name to the module defining it. A resolved
    name is cached in ``namespace`` (the package's globals) so later look-ups
    skip ``__getattr__``, except names in ``keep_module_names``: a function
    named like one of the package's submodules must not shadow that module.
    """
    names = sorted(exports)

    def __getattr__(name: str) -> Any:  # noqa: N807 - the PEP 562 hook
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        if name not in keep_module_names:
            namespace[name] = value
        return value

    def __dir__() -> list[str]:  # noqa: N807
        return list(names)

    return __getattr__, __dir__, names
