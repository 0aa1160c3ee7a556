"""Compiled kernels of the RTS smoother (numba), beside the forward filter of
:mod:`estimate.kalman_jit` (which documents the engine): the full-storage pass (``rts``), the
lean pass that recomputes each predicted covariance from the filtered one (``rts_lean``), and
that pass split in two for the streamed run (:mod:`estimate.kalman_stream`): the gains, which
need only the filtered covariances (``rts_gains``), and the recursion over them
(``rts_recursion``), the same numbers as rts_lean. Every predicted and smoothed covariance is
checked positive definite (its Cholesky factorisation), the gains are Cholesky solves.
Status codes as :data:`estimate.kernels.FAILURES` (5: predicted, 6: smoothed covariance).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from estimate.jit_linalg import chol as _chol
from estimate.jit_linalg import chol_solve as _chol_solve
from estimate.jit_linalg import symmetrise as _symmetrise


@njit(cache=True, fastmath=False, nogil=True)
def rts(
    x_filt: Any, P_filt: Any, x_pred: Any, P_pred: Any, Phi: Any, xs: Any, Ps: Any, G: Any
) -> tuple[int, int]:  # pragma: no cover - compiled
    """The RTS backward pass into ``xs``/``Ps`` (the last epoch: the filtered values), the
    smoother gains into ``G`` (n, k, k) (``G[n − 1]`` = 0; what ``smoothed_mean`` needs);
    returns (status, epoch)."""
    n, k = x_filt.shape
    L = np.zeros((k, k))
    B = np.empty((k, k))
    xs[n - 1] = x_filt[n - 1]
    Ps[n - 1] = P_filt[n - 1]
    G[n - 1] = 0.0
    for i in range(n - 2, -1, -1):
        Pp = P_pred[i + 1]
        if not _chol(Pp, L, k):
            return 5, i + 1
        B[:, :] = Phi[i + 1] @ P_filt[i]
        _chol_solve(L, k, B, k)  # Cᵀ = P_p⁻¹ Φ P_f
        C = B.T.copy()
        G[i] = C
        xs[i] = x_filt[i] + C @ (xs[i + 1] - x_pred[i + 1])
        P = P_filt[i] + C @ (Ps[i + 1] - Pp) @ B
        _symmetrise(P)
        if not _chol(P, L, k):
            return 6, i
        Ps[i] = P
    return 0, 0


@njit(cache=True, fastmath=False, nogil=True)
def _gain_step(
    F: Any, Q: Any, Pf: Any, Pp: Any, B: Any, L: Any
) -> bool:  # pragma: no cover - compiled
    """One epoch's smoother gain from its filtered covariance ``Pf``: the predicted
    covariance P_p = (Φ P_f) Φᵀ + Q_d into ``Pp`` (the forward pass's operations) and
    Cᵀ = P_p⁻¹ Φ P_f into ``B``; False when P_p is not positive definite. ``L`` work space."""
    k = Pf.shape[0]
    np.dot(F, Pf, B)
    np.dot(B, F.T, Pp)
    Pp += Q
    _symmetrise(Pp)
    if not _chol(Pp, L, k):
        return False
    _chol_solve(L, k, B, k)
    return True


@njit(cache=True, fastmath=False, nogil=True)
def _smooth_step(
    x: Any, P: Any, x_pred: Any, i: int, Pp: Any, B: Any, A: Any, W: Any, cross: Any, work: Any
) -> bool:  # pragma: no cover - compiled
    """The RTS step of epoch ``i`` in place (``x[i]``/``P[i]`` filtered on entry, smoothed on
    return; ``x[i + 1]``/``P[i + 1]`` smoothed) from its :func:`_gain_step` (``Pp``, ``B``),
    with the flight mean's cross terms (see :func:`rts_lean`); False when the smoothed
    covariance is not positive definite. ``work`` (≥ 4 k² + 2 k q + q² + 2 k) work space."""
    k = x.shape[1]
    q = A.shape[1]
    per_epoch = A.shape[0] > 1
    C = work[: k * k].reshape((k, k))
    D = work[k * k : 2 * k * k].reshape((k, k))
    T = work[2 * k * k : 3 * k * k].reshape((k, k))
    L = work[3 * k * k : 4 * k * k].reshape((k, k))
    o = 4 * k * k
    PA = work[o : o + k * q].reshape((k, q))
    At = work[o + k * q : o + 2 * k * q].reshape((k, q))
    AW = work[o + 2 * k * q : o + 2 * k * q + q * q].reshape((q, q))
    o += 2 * k * q + q * q
    d = work[o : o + k]
    Cd = work[o + k : o + 2 * k]
    C[:, :] = B.T
    if q > 0:  # P[i + 1] is already the smoothed covariance
        Ai = A[i + 1 if per_epoch else 0]
        for p in range(k):
            for r in range(q):
                At[p, r] = Ai[r, p]
        np.dot(P[i + 1], At, PA)
        PA += W
        np.dot(C, PA, W)
        np.dot(A[i if per_epoch else 0], W, AW)
        cross += AW
    for p in range(k):
        d[p] = x[i + 1, p] - x_pred[i + 1, p]
    np.dot(C, d, Cd)
    for p in range(k):
        x[i, p] += Cd[p]  # x_s = x_f + C (x_s[i+1] − x_p[i+1])
    D[:, :] = P[i + 1]
    D -= Pp
    np.dot(C, D, T)
    np.dot(T, B, D)
    D += P[i]  # P_s = P_f + C (P_s[i+1] − P_p) B
    _symmetrise(D)
    if not _chol(D, L, k):
        return False
    P[i] = D
    return True


@njit(cache=True, fastmath=False, nogil=True)
def rts_lean(
    x: Any, P: Any, x_pred: Any, Phi: Any, Qd: Any, G: Any, A: Any, W: Any, cross: Any
) -> tuple[int, int]:  # pragma: no cover - compiled
    """The RTS pass in place: ``x``/``P`` hold the filtered states on entry and the smoothed
    ones on return; the predicted covariances are recomputed from the filtered ones exactly as
    the forward pass made them (the same operations on the same operands), so they need not be
    kept. ``G`` (n, k, k) receives the smoother gains (``G[n − 1]`` = 0), or (1, k, k): not
    kept. ``A`` (n, q, k) or (1, q, k) (q may be 0): rows of a flight mean whose cross-epoch
    covariance term Σ_{i<j} A_i cov(x_i, x_j) A_jᵀ is summed into ``cross`` (q, q) on the way,
    as :func:`mean_cross` sums it from kept gains, by the backward recursion
    W_i = G_i (P_s[i+1] A_{i+1}ᵀ + W_{i+1}), cross = Σ_i A_i W_i; ``W`` (k, q) and ``cross``
    are carried in and out (zero at the last epoch), so that a run can be smoothed chunk by
    chunk backwards, each chunk's last epoch the next one's first. (status, epoch)."""
    n, k = x.shape
    keep_gain = G.shape[0] == n
    L = np.zeros((k, k))
    B = np.empty((k, k))
    Pp = np.empty((k, k))
    work = np.empty(4 * k * k + 2 * k * A.shape[1] + A.shape[1] ** 2 + 2 * k)
    G[G.shape[0] - 1] = 0.0
    for i in range(n - 2, -1, -1):
        if not _gain_step(Phi[i + 1], Qd[i + 1], P[i], Pp, B, L):
            return 5, i + 1
        if keep_gain:
            G[i] = B.T
        if not _smooth_step(x, P, x_pred, i, Pp, B, A, W, cross, work):
            return 6, i
    return 0, 0


@njit(cache=True, fastmath=False, nogil=True)
def rts_gains(P: Any, Phi: Any, Qd: Any, Pp: Any, B: Any) -> tuple[int, int]:  # pragma: no cover
    """The first half of :func:`rts_lean` over a span, which needs only the filtered
    covariances ``P`` (n, k, k): each epoch i < n − 1's predicted covariance and gain
    (:func:`_gain_step`) into ``Pp[i]``, ``B[i]`` (n, k, k). It can run ahead of the second
    half (:func:`rts_recursion`) in another thread; the two give rts_lean's numbers."""
    n, k = P.shape[0], P.shape[1]
    L = np.zeros((k, k))
    for i in range(n - 2, -1, -1):
        if not _gain_step(Phi[i + 1], Qd[i + 1], P[i], Pp[i], B[i], L):
            return 5, i + 1
    return 0, 0


@njit(cache=True, fastmath=False, nogil=True)
def rts_recursion(
    x: Any, P: Any, x_pred: Any, Pp: Any, B: Any, A: Any, W: Any, cross: Any, lowest: int
) -> tuple[int, int]:  # pragma: no cover - compiled
    """The second half of :func:`rts_lean` over a span, from :func:`rts_gains`' ``Pp``, ``B``:
    the smoothed states and covariances in place and the flight mean's cross terms (the
    arguments as rts_lean's), epochs n − 2 down to ``lowest`` (0, or the epoch where the
    gains failed: rts_lean would have met a failure above it first). (status, epoch)."""
    n, k = x.shape
    work = np.empty(4 * k * k + 2 * k * A.shape[1] + A.shape[1] ** 2 + 2 * k)
    for i in range(n - 2, lowest - 1, -1):
        if not _smooth_step(x, P, x_pred, i, Pp[i], B[i], A, W, cross, work):
            return 6, i
    return 0, 0


__all__ = ["rts", "rts_gains", "rts_lean", "rts_recursion"]
