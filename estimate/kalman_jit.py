"""numba's kernels of the Kalman engine: the forward filter (the RTS pass's kernels are in
:mod:`estimate.rts_jit`, re-exported here), and the warm-up that compiles them. The engine runs
the C kernels of the package's extension where it is built, these where it is not or where
``NAVCERT_KERNELS=numba`` asks (:mod:`estimate.kernels`: the same arguments and results).

The same algebra as the NumPy reference in :mod:`estimate.kalman` (which documents it): Joseph-form
updates, definiteness checks of every innovation, predicted, filtered and smoothed covariance
(a failed one is a loss of definiteness; Cholesky factorisations, and the smoother's Cholesky
solves), the per-component innovation gate with re-acquisition after ``REACQUIRE_AFTER``
refusals. The gate is judged on each component's innovation against the prediction, as there;
the accepted components then update one after the other, each a scalar Joseph update
(:func:`estimate.jit_linalg.scalar_update`; R is diagonal): the joint update to rounding, its
innovation variances the pivots of the joint S's Cholesky factorisation (a non-positive one is
S's loss of definiteness), without a solve or a k × k product per component. A Python loop over
epochs costs ~200 µs per epoch in call overhead whatever the matrix size, the compiled loop
~6-8 µs for 16 states. Results agree with the NumPy engine to rounding
(``tests/test_kalman_jit.py``), and both with filterpy (``tests/test_kalman.py``).

Kernels return a status code and an epoch instead of raising (compiled code cannot build the
project's exceptions; the codes are :data:`estimate.kernels.FAILURES`); the runs turn them into
:class:`~estimate.errors.EstimationError` with the same messages. Compiled once per machine
(``cache=True``: the machine code is kept beside this file in ``__pycache__``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from numba import njit

from estimate.jit_linalg import chol as _chol
from estimate.jit_linalg import nonzeros as _nonzeros
from estimate.jit_linalg import predict as _predict
from estimate.jit_linalg import project as _project
from estimate.jit_linalg import scalar_update as _scalar_update
from estimate.jit_linalg import symmetrise as _symmetrise
from estimate.kalman import KalmanSetup
from estimate.rts_jit import rts, rts_gains, rts_lean, rts_recursion  # the smoother's kernels


@njit(cache=True, fastmath=False, nogil=True)
def forward(
    Phi: Any,
    Qd: Any,
    z: Any,
    H: Any,
    R: Any,
    x0: Any,
    P0: Any,
    gate: float,
    reacquire_after: int,
    predict_first: bool,
    streak: Any,
    x_pred: Any,
    P_pred: Any,
    x_filt: Any,
    P_filt: Any,
    innov: Any,
    innov_var: Any,
    nis: Any,
    dof: Any,
    rejected: Any,
) -> tuple[int, int]:  # pragma: no cover - compiled
    """The forward filter over all epochs into the output arrays; returns (status, epoch).
    ``P_pred`` (n, k, k), or (1, k, k) not to keep the predicted covariances (a lean run).
    ``predict_first``: epoch 0 of these arrays is predicted from ``x0``/``P0`` with ``Phi[0]``
    (a later chunk of a streamed run; else ``x0``/``P0`` are epoch 0's prior). ``streak`` (m,)
    int: consecutive gate refusals per component, carried from chunk to chunk (in/out)."""
    n, m = z.shape
    keep_pred = P_pred.shape[0] == n
    k = x0.shape[0]
    x = x0.copy()
    P = 0.5 * (P0 + P0.T)
    L = np.zeros((k, k))
    if not _chol(P, L, k):
        return 1, 0
    idx = np.empty(m, dtype=np.int64)
    nz = np.empty((m, k), dtype=np.int64)  # non-zero entries of each available row of H
    cnt = np.empty(m, dtype=np.int64)
    nu = np.empty(m)
    sd = np.empty(m)
    ok = np.empty(m, dtype=np.bool_)
    Ph = np.empty(k)
    K = np.empty(k)
    Mh = np.empty(k)
    M = np.empty((k, k))
    T = np.empty((k, k))
    xt = np.empty(k)
    for i in range(n):
        if i > 0 or predict_first:
            F = Phi[i]
            np.dot(F, x, xt)  # x ← F x, into the other buffer
            x, xt = xt, x
            _predict(F, P, Qd[i], T, P)
            _symmetrise(P)
        x_pred[i] = x
        P_pred[i if keep_pred else 0] = P
        a = 0
        for j in range(m):
            if math.isfinite(z[i, j]):
                idx[a] = j
                cnt[a] = _nonzeros(H[i, j], nz[a])
                a += 1
        if a > 0:
            for r in range(a):  # each component against the prediction: the gate's inputs
                j = idx[r]
                hPh = _project(P, H[i, j], nz[r], cnt[r], Ph)
                t = z[i, j]
                for e in range(cnt[r]):
                    t -= H[i, j, nz[r, e]] * x[nz[r, e]]
                nu[r] = t
                sd[r] = hPh + R[i, j]  # the diagonal of S = H P Hᵀ + R
                if not sd[r] > 0.0:
                    return 2, i
                innov[i, j] = nu[r]
                innov_var[i, j] = sd[r]
            n_ok = 0
            for r in range(a):
                good = abs(nu[r]) <= gate * math.sqrt(sd[r])
                j = idx[r]
                if good:
                    streak[j] = 0
                else:
                    streak[j] += 1
                    if streak[j] > reacquire_after:  # persistently refused: re-acquire
                        good = True
                ok[r] = good
                if good:
                    n_ok += 1
                else:
                    rejected[i, j] = True
            if n_ok > 0:  # the accepted components one after the other (R is diagonal)
                t = 0.0
                for r in range(a):
                    if ok[r]:
                        j = idx[r]
                        sr, v = _scalar_update(
                            x, P, H[i, j], nz[r], cnt[r], z[i, j], R[i, j], Ph, K, Mh, M
                        )
                        if not sr > 0.0:  # a pivot of S's Cholesky factorisation
                            return 3, i
                        t += v * v / sr
                nis[i] = t
                dof[i] = n_ok
        if not _chol(P, L, k):
            return 4, i
        x_filt[i] = x
        P_filt[i] = P
    return 0, 0


def warm_up(every_kernel: bool = True) -> None:
    """Compile the engine's kernels (or load them from numba's cache) on a tiny model, so that a
    first real run does not pay the compilation (~10-40 s, once per machine and kernel
    version); ``setup.sh`` calls it. ``every_kernel`` False: only those ``navcert process``
    runs (not the full-storage smoother, the smoother gains' mean or the covariance-only
    propagation of the planning tool: ~0.09 s less to load; any of them loads on first use).
    The public functions below run numba's kernels for the while (:func:`estimate.kernels.use`),
    whichever set the process otherwise uses."""
    from estimate import kernels

    before = kernels.BACKEND
    kernels.use("numba")
    try:
        _warm_up(every_kernel)
    finally:
        kernels.use(before)


def _warm_up(every_kernel: bool) -> None:
    from estimate import kernels
    from estimate.ins3d_model import discretise
    from estimate.kalman import filter_smooth
    from estimate.kalman_stats import log_likelihood as log_likelihood_of
    from estimate.kalman_stats import propagate_covariance, smoothed_mean

    rng = np.random.default_rng(0)
    n, k, m = 4, 2, 1
    setup = KalmanSetup(
        state_names=("a", "b"),
        x0=np.zeros(k),
        P0=np.eye(k),
        Phi=np.broadcast_to(np.eye(k), (n, k, k)).copy(),
        Qd=np.broadcast_to(0.1 * np.eye(k), (n, k, k)).copy(),
        z=rng.standard_normal((n, m)),
        H=np.ones((n, m, k)),
        R=np.ones((n, m)),
    )
    rows = np.eye(k)
    smoothed_mean(filter_smooth(setup, keep_filtered=False, mean_rows=rows), setup.Phi, rows)
    from estimate.kalman_stream import run_streamed  # the streamed run's split smoother

    def transitions(lo: int, hi: int) -> tuple[np.ndarray, np.ndarray]:
        return setup.Phi[lo:hi].copy(), setup.Qd[lo:hi].copy()

    empty = np.zeros((0, k, k))
    streamed = dataclasses.replace(setup, Phi=empty, Qd=empty, transitions=transitions)
    run_streamed(streamed, slice(0, 1), lambda lo, hi: np.tile(rows, (hi - lo, 1, 1)), chunk=2)
    if every_kernel:
        filter_smooth(setup)
        smoothed_mean(filter_smooth(setup, keep_filtered=False), setup.Phi, np.eye(k))
        propagate_covariance(setup.Phi, setup.Qd, setup.P0, slice(0, k))
    log_likelihood_of(setup.Phi[None], setup.Qd[None], setup.x0, setup.P0, setup.z, setup.H,
                      setup.R)  # fmt: skip
    kk = 16  # the 3-D model's discretisation series (estimate.discretise_jit)
    discretise(np.zeros((2, kk, kk)), np.eye(kk), np.array([0.1, 3.0]))
    steps = np.arange(1, n, dtype=np.int64)  # the channel model's constant fit
    kernels.transition_rows(setup.Phi, steps, setup.H, np.empty((n, m, k)))


__all__ = [
    "forward", "rts", "rts_gains", "rts_lean", "rts_recursion", "warm_up",
]  # fmt: skip
