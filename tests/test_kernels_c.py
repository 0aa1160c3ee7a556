"""The C kernels (``estimate/_kernels.c``) against numba's, kernel by kernel.

Both sets take the same arguments and must give the same numbers to rounding, the same gate
decisions and the same status codes and epochs, for 3, 10, 16 and 18 states (16 and 10 are the
C kernels' specialised sizes, 3 and 18 their general code), with missing components, outliers,
a re-acquired step, per-epoch and shared flight-mean rows. Arguments the C code cannot take
raise ValueError naming the argument, before anything is written. (Both sets are checked
against the NumPy reference engine in ``tests/test_kalman_jit.py``, which runs the default set,
and the reference against filterpy in ``tests/test_kalman.py``.)
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from estimate import covariance_jit, discretise_jit, kalman_jit, kernels
from estimate.errors import EstimationError
from estimate.kalman import REACQUIRE_AFTER, KalmanSetup
from tests.test_kalman_jit import damaged_system

C: Any = kernels._c_module()
pytestmark = pytest.mark.skipif(C is None, reason="estimate._kernels is not built here")
SIZES = [3, 10, 16, 18]
SAMPLE = Path(__file__).resolve().parents[1] / "sample_logs" / "an148_20min" / "flight.bin"


def _both(c_fn: Callable[..., Any], nb_fn: Callable[..., Any], args: list[Any]) -> Any:
    """Run both kernels on copies of ``args``; return (C's args after, numba's, C's return,
    numba's)."""
    a = [x.copy() if isinstance(x, np.ndarray) else x for x in args]
    b = [x.copy() if isinstance(x, np.ndarray) else x for x in args]
    return a, b, c_fn(*a), nb_fn(*b)


def _close(a: list[Any], b: list[Any], rtol: float = 1e-10) -> None:
    for i, (x, y) in enumerate(zip(a, b, strict=True)):
        if not isinstance(x, np.ndarray):
            continue
        if x.dtype.kind == "f":
            scale = float(np.nanmax(np.abs(y))) if y.size and np.isfinite(y).any() else 1.0
            np.testing.assert_allclose(
                x, y, rtol=0, atol=rtol * (scale or 1.0), equal_nan=True, err_msg=f"arg {i}"
            )
        else:
            np.testing.assert_array_equal(x, y, err_msg=f"arg {i}")


def _forward_args(s: KalmanSetup, keep_pred: bool, predict_first: bool) -> list[Any]:
    n, m = s.z.shape
    k = s.x0.shape[0]
    return [
        s.Phi, s.Qd, s.z, s.H, s.R, s.x0, s.P0, s.gate_sigma, REACQUIRE_AFTER, predict_first,
        np.zeros(m, dtype=np.int64), np.empty((n, k)), np.empty((n if keep_pred else 1, k, k)),
        np.empty((n, k)), np.empty((n, k, k)), np.full((n, m), np.nan), np.full((n, m), np.nan),
        np.full(n, np.nan), np.zeros(n, dtype=np.int64), np.zeros((n, m), dtype=bool),
    ]  # fmt: skip


def test_the_c_kernels_are_built_where_a_compiler_is_and_run_by_default() -> None:
    """setup.sh builds them with the package (optional, so a machine without a C compiler
    still installs, on numba's kernels); where a compiler exists they must be built and, unless
    NAVCERT_KERNELS asks for numba's, be the set in use."""
    if not (shutil.which("cc") or shutil.which("gcc")):
        pytest.skip("no C compiler on this machine: numba's kernels run every filter")
    assert kernels.available(), "estimate._kernels was not built (pip install -e .)"
    if os.environ.get(kernels.KERNELS_ENV, "c") == "c":
        assert kernels.BACKEND == "c"


@pytest.mark.parametrize("k", SIZES)
@pytest.mark.parametrize("keep_pred, predict_first", [(True, False), (False, True)])
def test_the_forward_filter_equals_numbas(k: int, keep_pred: bool, predict_first: bool) -> None:
    s = damaged_system(np.random.default_rng(k), n=300, k=k, m=4)
    a, b, ra, rb = _both(C.forward, kalman_jit.forward, _forward_args(s, keep_pred, predict_first))
    assert ra == rb == (0, 0)
    assert b[19].any() and np.isnan(b[15]).any()  # the gate refused some; some are missing
    _close(a, b)


def _filtered(k: int, n: int = 200) -> tuple[KalmanSetup, list[Any]]:
    s = damaged_system(np.random.default_rng(100 + k), n=n, k=k, m=3)
    args = _forward_args(s, True, False)
    assert kalman_jit.forward(*args) == (0, 0)
    return s, args


@pytest.mark.parametrize("k", SIZES)
def test_every_smoother_kernel_equals_numbas(k: int) -> None:
    s, f = _filtered(k)
    n = s.z.shape[0]
    x_pred, P_pred, x_filt, P_filt = f[11], f[12], f[13], f[14]
    rng = np.random.default_rng(k)
    full = [x_filt, P_filt, x_pred, P_pred, s.Phi, np.empty((n, k)), np.empty((n, k, k)),
            np.empty((n, k, k))]  # fmt: skip
    a, b, ra, rb = _both(C.rts, kalman_jit.rts, full)
    assert ra == rb == (0, 0)
    _close(a, b)
    for A in (np.zeros((1, 0, k)), rng.standard_normal((1, 2, k)), rng.standard_normal((n, 3, k))):
        q = A.shape[1]
        for G in (np.empty((n, k, k)), np.empty((1, k, k))):
            lean = [x_filt, P_filt, x_pred, s.Phi, s.Qd, G, A, np.zeros((k, q)), np.zeros((q, q))]
            a, b, ra, rb = _both(C.rts_lean, kalman_jit.rts_lean, lean)
            assert ra == rb == (0, 0)
            _close(a, b, rtol=1e-9)
        gains = [P_filt, s.Phi, s.Qd, np.empty((n, k, k)), np.empty((n, k, k))]
        a, b, ra, rb = _both(C.rts_gains, kalman_jit.rts_gains, gains)
        assert ra == rb == (0, 0)
        _close(a, b, rtol=1e-9)
        rec = [x_filt, P_filt, x_pred, b[3], b[4], A, np.zeros((k, q)), np.zeros((q, q)), 0]
        a, b, ra, rb = _both(C.rts_recursion, kalman_jit.rts_recursion, rec)
        assert ra == rb == (0, 0)
        _close(a, b, rtol=1e-9)


def _sparse_F(rng: np.random.Generator, c: int, k: int) -> np.ndarray:
    F = rng.standard_normal((c, k, k)) * 0.05
    F[:, rng.random((k, k)) < 0.75] = 0.0  # ~25 % non-zero, as the 3-D model's F
    return F


@pytest.mark.parametrize("k", SIZES)
def test_the_discretisation_kernels_equal_numbas(k: int) -> None:
    rng = np.random.default_rng(k)
    c = 40
    F = _sparse_F(rng, c, k)
    h = rng.uniform(0.05, 1.0, c)
    M = rng.standard_normal((c, k, k))
    for Q in (np.diag(rng.uniform(0.1, 1.0, k))[None], M @ np.swapaxes(M, 1, 2)):
        for sym in (True, False):
            args = [F, Q, h, np.empty((c, k, k)), np.empty((c, k, k)), sym]
            a, b, _, _ = _both(C.series, discretise_jit.series, args)
            _close(a, b, rtol=1e-13)
    j = rng.integers(0, 4, c).astype(np.int64)
    args = [b[3], b[4], j]
    a, b, _, _ = _both(C.compose, discretise_jit.compose, args)
    _close(a, b, rtol=1e-12)
    composed = a[1][j > 0]
    assert np.array_equal(composed, np.swapaxes(composed, 1, 2))  # symmetrised


@pytest.mark.parametrize("k", SIZES)
def test_the_covariance_kernels_equal_numbas(k: int) -> None:
    s, f = _filtered(k, n=120)
    n, m = s.z.shape
    rng = np.random.default_rng(k)
    scale = np.stack([s.Qd, 3.0 * s.Qd])
    ll = [np.stack([s.Phi, s.Phi]), scale, s.x0, s.P0, s.z, s.H, s.R, np.zeros(2)]
    a, b, ra, rb = _both(C.log_likelihood, covariance_jit.log_likelihood, ll)
    assert ra == rb == (0, 0)
    np.testing.assert_allclose(a[7], b[7], rtol=1e-11)
    lo, hi = 1, max(2, k - 1)
    prop = [s.Phi, s.Qd, s.P0, lo, hi, np.empty((n, hi - lo, hi - lo))]
    a, b, _, _ = _both(C.propagate, covariance_jit.propagate, prop)
    _close(a, b, rtol=1e-11)
    G = rng.standard_normal((n, k, k)) * (0.3 / k)
    for A in (rng.standard_normal((1, 2, k)), rng.standard_normal((n, 3, k))):
        want = covariance_jit.mean_cross(A, G, f[14])
        got = kernels.mean_cross(A, G, f[14])  # the set in use, through its wrapper
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12 * np.abs(want).max())
        out = np.full((A.shape[1], A.shape[1]), np.nan)
        C.mean_cross(A, G, f[14], out)
        np.testing.assert_allclose(out, want, rtol=1e-9, atol=1e-12 * np.abs(want).max())
    step = rng.integers(0, 5, n - 1).astype(np.int64)
    rows = [s.Phi[:5].copy(), step, s.H, np.empty((n, m, k))]
    a, b, _, _ = _both(C.transition_rows, covariance_jit.transition_rows, rows)
    _close(a, b, rtol=1e-11)


def test_failures_give_numbas_status_and_epoch() -> None:
    """Each way of losing definiteness: the same status code and epoch from both sets."""
    k = 4
    s, f = _filtered(k, n=120)
    cases: list[tuple[str, list[Any]]] = []
    bad_P0 = _forward_args(s, True, False)
    bad_P0[6] = -np.eye(k)
    cases.append(("forward", bad_P0))
    bad_R = _forward_args(s, True, False)
    bad_R[4] = s.R.copy()
    bad_R[4][40] = -10.0  # a negative innovation variance at epoch 40
    cases.append(("forward", bad_R))
    bad_Q = _forward_args(s, True, False)
    bad_Q[1] = s.Qd.copy()
    bad_Q[1][61] = -50.0 * np.eye(k)  # an epoch without data: no update, P is not definite
    cases.append(("forward", bad_Q))
    P = f[14].copy()
    P[50] = -np.eye(k)
    n = s.z.shape[0]
    cases.append(("rts_gains", [P, s.Phi, s.Qd, np.empty((n, k, k)), np.empty((n, k, k))]))
    Qd, P2 = s.Qd.copy(), f[14].copy()
    Qd[91], P2[91] = 0.0, 1e-30 * np.eye(k)
    A = np.ones((n, 1, k))
    cases.append(("rts_lean", [f[13], P2, f[11], s.Phi, Qd, np.empty((1, k, k)), A,
                               np.zeros((k, 1)), np.zeros((1, 1))]))  # fmt: skip
    R_bad = s.R.copy()
    R_bad[30] = -10.0
    cases.append(("log_likelihood", [s.Phi[None], s.Qd[None], s.x0, s.P0, s.z, s.H, R_bad,
                                     np.zeros(1)]))  # fmt: skip
    numba_sets = {"forward": kalman_jit, "rts_gains": kalman_jit, "rts_lean": kalman_jit,
                  "log_likelihood": covariance_jit}  # fmt: skip
    seen = set()
    for name, args in cases:
        _, _, ra, rb = _both(getattr(C, name), getattr(numba_sets[name], name), args)
        assert ra == rb and ra[0] != 0, (name, ra, rb)
        seen.add(ra[0])
    assert seen == {1, 2, 3, 4, 5, 6}


def test_arguments_the_c_code_cannot_take_raise_value_error_naming_them() -> None:
    s, _ = _filtered(4, n=30)
    good = _forward_args(s, True, False)
    assert C.forward(*[x.copy() if isinstance(x, np.ndarray) else x for x in good]) == (0, 0)

    def bad(i: int, value: Any, match: str) -> None:
        args = [x.copy() if isinstance(x, np.ndarray) else x for x in good]
        args[i] = value
        before = args[11].copy()
        with pytest.raises(ValueError, match=match):
            C.forward(*args)
        np.testing.assert_array_equal(args[11], before)  # nothing written

    bad(2, s.z.astype(np.float32), "z: dtype float64")
    bad(3, s.H[:, :, :3].copy(), "H: size 4 expected in dimension 2")
    bad(0, np.asfortranarray(s.Phi), "Phi: not a C-contiguous")
    bad(10, np.zeros(s.z.shape[1], dtype=np.int32), "streak: dtype int64")
    ro = np.empty_like(s.x0[None].repeat(30, 0))
    ro.setflags(write=False)
    bad(13, ro, "x_filt: not a C-contiguous writable")
    bad(19, np.zeros(s.z.shape, dtype=np.uint8), "rejected: dtype bool")
    bad(12, np.empty((2, 4, 4)), "P_pred")
    k = 65
    with pytest.raises(ValueError, match="65 states"):
        C.series(np.zeros((1, k, k)), np.zeros((1, k, k)), np.ones(1), np.empty((1, k, k)),
                 np.empty((1, k, k)), True)  # fmt: skip
    with pytest.raises(ValueError, match=r"step\[2\] = 7"):
        C.transition_rows(np.zeros((3, 4, 4)), np.array([0, 1, 7], dtype=np.int64),
                          np.zeros((4, 2, 4)), np.empty((4, 2, 4)))  # fmt: skip
    with pytest.raises(ValueError, match="A: 30 or 1 epochs"):
        C.rts_recursion(s.x0[None].repeat(30, 0), np.empty((30, 4, 4)), np.empty((30, 4)),
                        np.empty((30, 4, 4)), np.empty((30, 4, 4)), np.zeros((2, 1, 4)),
                        np.zeros((4, 1)), np.zeros((1, 1)), 0)  # fmt: skip


def test_the_set_can_be_switched_and_an_unknown_one_is_refused(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    try:
        assert kernels.use("numba") == "numba" and kernels.forward is kalman_jit.forward
        assert kernels.use("c") == "c" and kernels.forward is C.forward
        monkeypatch.setenv(kernels.KERNELS_ENV, "cuda")
        with pytest.raises(EstimationError, match="NAVCERT_KERNELS='cuda': choose one of c, numba"):
            kernels.use()
    finally:
        monkeypatch.delenv(kernels.KERNELS_ENV, raising=False)
        kernels.use()


def test_a_flight_on_the_c_kernels_does_not_import_numba() -> None:
    """The point of the C kernels for a process: numba's import and kernel loading (~0.4-0.7 s)
    are not paid. A fresh process preloads and estimates the sample flight (both models, the
    vertical identification) without numba ever imported; its report records the set."""
    code = f"""
import sys
from estimate.smoother import preload, run
from align import AlignOptions, align
from ingest.registry import load_flight
preload()
run(align(load_flight({str(SAMPLE)!r}), AlignOptions()), "both")
print("numba" in sys.modules)
"""
    env = {k: v for k, v in os.environ.items() if k != kernels.KERNELS_ENV}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=600, env=env
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "False", out.stdout + out.stderr


#: an output argument of each kernel (x_filt, Ps, P, P, Phi, Qd, ll)
_OUTPUT = {"forward": 13, "rts": 6, "rts_lean": 1, "rts_recursion": 1, "series": 3, "compose": 1,
           "log_likelihood": 7}  # fmt: skip


class _Perturbed:
    """The C extension with one kernel's output nudged by 1e-6 relative: a miscompile."""

    def __init__(self, name: str) -> None:
        self.name = name

    def __getattr__(self, attr: str) -> Any:
        fn = getattr(C, attr)
        if attr != self.name:
            return fn

        def nudged(*args: Any) -> Any:
            got = fn(*args)
            args[_OUTPUT[attr]][...] *= 1.0 + 1e-6
            return got

        return nudged


@pytest.mark.parametrize(
    "name", ["forward", "rts", "rts_lean", "rts_recursion", "series", "compose", "log_likelihood"]
)
def test_the_load_check_finds_a_miscompiled_kernel(name: str) -> None:
    """The check ``estimate.kernels`` runs on loading the extension passes on the build and
    names the kernel whose numbers are off by 1e-6 (far above rounding, far below anything a
    flight's report would show)."""
    from estimate.kernels_check import disagreement

    assert disagreement(C) is None
    bad = disagreement(_Perturbed(name))
    assert bad is not None and bad.startswith(name.split("_recursion")[0]), bad


def test_a_disagreeing_build_is_not_used(monkeypatch: pytest.MonkeyPatch) -> None:
    """Where the check fails, numba's kernels run, with a typed warning naming the kernel."""
    import estimate.kernels_check

    monkeypatch.setattr(estimate.kernels_check, "disagreement", lambda c: "rts, 16 states")
    monkeypatch.setattr(kernels, "_CHECKED", {})
    try:
        with pytest.warns(kernels.KernelCheckWarning, match=r"disagrees .*\(rts, 16 states\)"):
            assert kernels.use("c") == "numba"
        assert not kernels.available()
    finally:
        monkeypatch.undo()
        kernels.use()
    assert kernels.BACKEND == "c"
