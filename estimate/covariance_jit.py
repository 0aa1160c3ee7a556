"""Compiled covariance kernels beside the filter (numba): the batched innovation likelihood of
candidate models (the vertical loop's identification), covariance propagation without data
(the planning tool), the cross-epoch terms of a flight mean from kept smoother gains, and the
rows H_i Φ(t_i) of the channel model's constant fit.
Same conventions as :mod:`estimate.kalman_jit` (status codes, ``cache=True``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from estimate.jit_linalg import nonzeros as _nonzeros
from estimate.jit_linalg import predict as _predict
from estimate.jit_linalg import scalar_update as _scalar_update
from estimate.jit_linalg import symmetrise as _symmetrise


@njit(cache=True, fastmath=False, nogil=True)
def log_likelihood(
    Phi: Any, Qd: Any, x0: Any, P0: Any, z: Any, H: Any, R: Any, ll: Any
) -> tuple[int, int]:  # pragma: no cover - compiled
    """:func:`estimate.kalman_stats.log_likelihood` compiled: the innovation log-likelihood of each
    of the ``b`` models (``Phi``/``Qd`` (b, n, k, k)) into ``ll`` (b,); no gate, the components
    of an epoch as scalar Joseph updates one after the other (the forward filter's,
    :mod:`estimate.kalman_jit`), the NumPy reference's numbers to rounding. (status, epoch)."""
    b, n, k = Phi.shape[0], Phi.shape[1], Phi.shape[2]
    m = z.shape[1]
    log_2pi = math.log(2.0 * math.pi)
    nz = np.empty(k, dtype=np.int64)
    Ph = np.empty(k)
    K = np.empty(k)
    Mh = np.empty(k)
    M = np.empty((k, k))
    T = np.empty((k, k))
    x = np.empty(k)
    xt = np.empty(k)
    for c in range(b):
        x[:] = x0
        P = 0.5 * (P0 + P0.T)
        total = 0.0
        for i in range(n):
            if i > 0:
                F = Phi[c, i]
                np.dot(F, x, xt)  # x ← F x, into the other buffer
                x, xt = xt, x
                _predict(F, P, Qd[c, i], T, P)
                _symmetrise(P)
            a = 0
            t = 0.0
            for j in range(m):  # the components one after the other (R is diagonal)
                if not math.isfinite(z[i, j]):
                    continue
                cnt = _nonzeros(H[i, j], nz)
                s, v = _scalar_update(x, P, H[i, j], nz, cnt, z[i, j], R[i, j], Ph, K, Mh, M)
                if not s > 0.0:  # a pivot of S's Cholesky factorisation
                    return 3, i
                t += v * v / s + math.log(s)  # ν̃²/s̃ sum to νᵀS⁻¹ν, ln s̃ to ln det S
                a += 1
            if a > 0:
                total -= 0.5 * (t + a * log_2pi)
        ll[c] = total
    return 0, 0


@njit(cache=True, fastmath=False, nogil=True)
def propagate(Phi: Any, Qd: Any, P0: Any, lo: int, hi: int, out: Any) -> None:  # pragma: no cover
    """Covariance propagation without data, P_i = Φ_i P_{i−1} Φ_iᵀ + Q_d,i from ``P0`` at
    epoch 0 (Φ_0, Q_d,0 ignored), the block ``lo:hi`` of every P_i into ``out`` (n, b, b)."""
    n, k = Phi.shape[0], Phi.shape[1]
    P = P0.copy()
    T = np.empty((k, k))
    out[0] = P[lo:hi, lo:hi]
    for i in range(1, n):
        _predict(Phi[i], P, Qd[i], T, P)
        out[i] = P[lo:hi, lo:hi]


@njit(cache=True, fastmath=False, nogil=True)
def mean_cross(A: Any, G: Any, Ps: Any) -> Any:  # pragma: no cover - compiled
    """Σ_{i<j} A_i cov(x_i, x_j) A_jᵀ of the smoothed states, (q, q): the cross-epoch terms
    of the covariance of a flight mean, with cov(x_i, x_j) = G_i ⋯ G_{j−1} P_s[j] (i < j).
    ``A`` (n, q, k), or (1, q, k) for every epoch; ``G`` and ``Ps`` (n, k, k)."""
    n, k = Ps.shape[0], Ps.shape[1]
    q = A.shape[1]
    per_epoch = A.shape[0] > 1  # A (n, q, k), or (1, q, k) for every epoch
    U = np.zeros((q, k))
    cross = np.zeros((q, q))
    for j in range(1, n):
        U = (U + A[j - 1 if per_epoch else 0]) @ G[j - 1]
        cross += U @ Ps[j] @ A[j if per_epoch else 0].T
    return cross


@njit(cache=True, fastmath=False, nogil=True)
def transition_rows(Phi_u: Any, step: Any, H: Any, A: Any) -> None:  # pragma: no cover
    """A[i] = H[i] Φ(t_i) (n, m, k) with Φ(t_0) = I and Φ(t_i) = Phi_u[step[i − 1]] Φ(t_{i−1})
    carried epoch to epoch (``Phi_u`` (u, k, k), ``step`` (n − 1,) int, ``H`` (n, m, k))."""
    n, k = H.shape[0], H.shape[2]
    cum = np.eye(k)
    nxt = np.empty((k, k))
    np.dot(H[0], cum, A[0])
    for i in range(1, n):
        np.dot(Phi_u[step[i - 1]], cum, nxt)
        cum, nxt = nxt, cum
        np.dot(H[i], cum, A[i])


__all__ = ["log_likelihood", "mean_cross", "propagate", "transition_rows"]
