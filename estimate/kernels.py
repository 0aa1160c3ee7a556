"""The compiled engine's kernels: the package's C extension (``estimate/_kernels.c``, built with
the package), or numba's where it is not built or is switched off.

Both sets run the same algorithms with the same arguments, outputs and status codes
(:data:`FAILURES`); :mod:`estimate.kalman_jit` documents the algebra (Joseph-form scalar
updates, Cholesky factorisations as definiteness checks, the innovation gate, the lean RTS pass).
Their numbers agree to rounding (``tests/test_kernels_c.py``), and both agree with the NumPy
reference of :mod:`estimate.kalman` and with filterpy. The C kernels are the default: they need
no compiler at run time (numba's import and the loading of its cached machine code are
~0.4-0.7 s of every process) and run the 16-state filter step in ~60-75 % of numba's time: the
small products skip the zero entries of Φ, F and the flight-mean rows and sum only the upper
triangle of a symmetric result, with each kernel specialised for 16 and 10 states.

The kernels are looked up here at call time (``kernels.forward(...)``), so that :func:`use`
can switch the set (the numba warm-up of ``setup.sh`` does, to compile numba's kernels for the
fallback and the tests).
"""

from __future__ import annotations

import os
import warnings
from types import ModuleType
from typing import Any

import numpy as np

from estimate.errors import EstimationError

#: set to ``numba`` to run numba's kernels even where the C ones are built (``c``, or unset:
#: the C kernels where built)
KERNELS_ENV = "NAVCERT_KERNELS"
#: the kernel sets
BACKENDS = ("c", "numba")

#: status codes of the kernels (0 = fine) -> what lost definiteness
FAILURES = {
    1: "prior covariance P0 lost positive definiteness",
    2: "innovation variance is not positive",
    3: "innovation covariance lost positive definiteness",
    4: "filtered covariance lost positive definiteness",
    5: "predicted covariance (smoother) lost positive definiteness",
    6: "smoothed covariance lost positive definiteness",
}

#: the kernels (see :mod:`estimate.kalman_jit`, :mod:`estimate.rts_jit`,
#: :mod:`estimate.discretise_jit` and :mod:`estimate.covariance_jit` for their arguments)
forward: Any
rts: Any
rts_lean: Any
rts_gains: Any
rts_recursion: Any
series: Any
compose: Any
log_likelihood: Any
propagate: Any
transition_rows: Any
_mean_cross: Any
#: the set in use: ``"c"`` or ``"numba"``
BACKEND: str
#: the kernels by the numba module that holds each (the C extension holds them all)
_NUMBA = {
    "kalman_jit": ("forward", "rts", "rts_lean", "rts_gains", "rts_recursion"),
    "discretise_jit": ("series", "compose"),
    "covariance_jit": ("log_likelihood", "propagate", "transition_rows"),
}
_NAMES = tuple(name for names in _NUMBA.values() for name in names)


class KernelCheckWarning(UserWarning):
    """The built C kernels disagree with the NumPy engine (a miscompiled extension): numba's
    kernels run instead."""


_CHECKED: dict[str, ModuleType | None] = {}


def _c_module() -> ModuleType | None:
    """The C extension, checked once per process against the NumPy engine
    (:func:`estimate.kernels_check.disagreement`); None where it is not built or disagrees
    (with a :class:`KernelCheckWarning` naming the kernel)."""
    if "c" in _CHECKED:
        return _CHECKED["c"]
    try:
        from estimate import _kernels  # type: ignore[attr-defined]
    except ImportError:
        _CHECKED["c"] = None
        return None
    from estimate.kernels_check import disagreement

    bad = disagreement(_kernels)
    if bad:
        warnings.warn(
            f"estimate._kernels ({_kernels.__file__}) disagrees with the NumPy engine ({bad}): "
            "the extension is miscompiled; numba's kernels run instead (rebuild with "
            "NAVCERT_PORTABLE_BUILD=1 pip install -e .)",
            KernelCheckWarning,
            stacklevel=2,
        )
    _CHECKED["c"] = None if bad else _kernels
    return _CHECKED["c"]


def available() -> bool:
    """Whether the C kernels are built (``pip install -e .`` builds them where a compiler is)."""
    return _c_module() is not None


def use(backend: str | None = None) -> str:
    """Switch to the kernel set ``backend`` (``"c"`` or ``"numba"``; None: what
    :data:`KERNELS_ENV` asks for, else the C kernels where built); returns the set now in use.
    ``"c"`` where the extension is not built gives numba's (the caller can read the return).
    An unknown set raises :class:`~estimate.errors.EstimationError` (the command line reports
    it as the user's error, not an internal one)."""
    global BACKEND, _mean_cross
    wanted = backend or os.environ.get(KERNELS_ENV, "").strip().lower() or "c"
    if wanted not in BACKENDS:
        raise EstimationError(f"{KERNELS_ENV}={wanted!r}: choose one of {', '.join(BACKENDS)}")
    c = _c_module() if wanted == "c" else None
    if c is not None:
        found = {name: getattr(c, name) for name in _NAMES}
        _mean_cross, BACKEND = c.mean_cross, "c"
    else:
        import importlib

        modules = {m: importlib.import_module(f"estimate.{m}") for m in _NUMBA}
        found = {name: getattr(modules[m], name) for m, names in _NUMBA.items() for name in names}
        _mean_cross, BACKEND = modules["covariance_jit"].mean_cross, "numba"
    globals().update(found)
    return BACKEND


def kalman_kernels(switch_to: str | None = None) -> str:
    """The compiled kernel set in use, ``"c"`` or ``"numba"`` (what a report records); with
    ``switch_to``, :func:`use` it first (``"c"`` where it is not built gives ``"numba"``)."""
    return use(switch_to) if switch_to else BACKEND


def mean_cross(A: np.ndarray, G: np.ndarray, Ps: np.ndarray) -> np.ndarray:
    """Σ_{i<j} A_i cov(x_i, x_j) A_jᵀ (q, q) of the smoothed states from kept gains ``G``
    (:func:`estimate.covariance_jit.mean_cross`); ``A`` (n, q, k) or (1, q, k)."""
    if BACKEND == "numba":
        return np.asarray(_mean_cross(A, G, Ps))
    out = np.zeros((A.shape[1], A.shape[1]))
    _mean_cross(A, G, Ps, out)
    return out


use()

__all__ = [
    "BACKEND", "BACKENDS", "FAILURES", "KERNELS_ENV", "KernelCheckWarning", "available",
    "compose", "forward", "kalman_kernels", "log_likelihood", "mean_cross", "propagate", "rts",
    "rts_gains", "rts_lean", "rts_recursion", "series", "transition_rows", "use",
]  # fmt: skip
