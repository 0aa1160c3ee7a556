"""Package faces that import their modules on first use (PEP 562).

A package's ``__init__`` lists its public names and the module each lives in (``_WHERE``);
importing the package imports none of them, so ``from estimate import SourceEstimate`` (or
``navcert --help``) does not pay for pandas, scipy or matplotlib: ``from align import align``
imports ``align.core`` then, once. Other packages import a stage through its face only
(``tests/test_layering.py``).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_face(
    package: str, where: Mapping[str, str], namespace: dict[str, Any]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``__getattr__`` and ``__dir__`` for ``package``: ``where`` maps a public name to the
    module that defines it; a name is imported on first access and kept in ``namespace``."""

    def getattr_(name: str) -> Any:
        module = where.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        namespace[name] = value
        return value

    def dir_() -> list[str]:
        return sorted({*namespace, *where})

    return getattr_, dir_
