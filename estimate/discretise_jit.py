"""Compiled kernel of the 3-D model's discretisation (numba): the third-order series of
:func:`estimate.ins3d_model.discretise` epoch by epoch, skipping the zero entries of F.

F of the 16-state model has ~50 non-zero entries of 256, so the batched dense products of the
NumPy version (5 per epoch) spend most of their time multiplying zeros; here each product
visits only the non-zero entries of its left factor. The same terms, summed in a different
order: Φ and Q_d agree with the NumPy series to rounding (``tests/test_plan_speed.py``).
Compiled once per machine (``cache=True``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit


@njit(cache=True, fastmath=False, nogil=True)
def _mul(A: Any, B: Any, out: Any) -> None:  # pragma: no cover - compiled
    """out ← A B, visiting only the non-zero entries of A."""
    k = A.shape[0]
    out[:, :] = 0.0
    for i in range(k):
        for p in range(k):
            a = A[i, p]
            if a != 0.0:
                for j in range(k):
                    out[i, j] += a * B[p, j]


@njit(cache=True, fastmath=False, nogil=True)
def _is_diagonal(Q: Any, e: int) -> bool:  # pragma: no cover - compiled
    k = Q.shape[1]
    for i in range(k):
        for j in range(k):
            if i != j and Q[e, i, j] != 0.0:
                return False
    return True


@njit(cache=True, fastmath=False, nogil=True)
def series(
    F: Any, Q: Any, h: Any, Phi: Any, Qd: Any, symmetrise: bool
) -> None:  # pragma: no cover - compiled
    """Φ = I + Fh + (Fh)²/2 + (Fh)³/6 and Q_d = Qh + (FQ + QFᵀ)h²/2 + (F²Q + 2FQFᵀ + QFᵀ²)h³/6
    per epoch into ``Phi``/``Qd`` (c, k, k); ``F`` (c, k, k), ``Q`` (c, k, k) or (1, k, k) for
    every epoch, ``h`` (c,) [s]. ``symmetrise``: Q_d ← (Q_d + Q_dᵀ)/2 here (the caller's
    0.5 (Q_d + Q_dᵀ), the same operations), else the caller does after composing.

    Two shortcuts give the sparse products' own sums, bit for bit: a diagonal Q (the 3-D
    model's white noises) makes FQ = F diag(Q) one product per entry (the sparse product adds
    only zeros besides it), and F Q Fᵀ is summed into its transpose, row by row over
    contiguous memory, in the same order over the non-zero entries of F."""
    c, k = F.shape[0], F.shape[1]
    per_epoch = Q.shape[0] > 1
    Fh = np.empty((k, k))
    Qh = np.empty((k, k))
    F2 = np.empty((k, k))
    F3 = np.empty((k, k))
    FQ = np.empty((k, k))
    FQ_t = np.empty((k, k))  # (FQ)ᵀ
    FQFt_t = np.empty((k, k))  # (F Q Fᵀ)ᵀ
    F2Q = np.empty((k, k))
    diagonal = False
    for e in range(c):
        he = h[e]
        qe = e if per_epoch else 0
        if e == 0 or per_epoch:
            diagonal = _is_diagonal(Q, qe)
        for i in range(k):
            for j in range(k):
                Fh[i, j] = F[e, i, j] * he
                Qh[i, j] = Q[qe, i, j] * he
        _mul(Fh, Fh, F2)
        _mul(Fh, F2, F3)  # F³ = F F² (sparse left factor)
        if diagonal:
            for i in range(k):
                for j in range(k):
                    FQ[i, j] = 0.0 + Fh[i, j] * Qh[j, j]
        else:
            _mul(Fh, Qh, FQ)
        for i in range(k):
            for p in range(k):
                FQ_t[p, i] = FQ[i, p]
        FQFt_t[:, :] = 0.0  # row j: Σ over the non-zero Fh[j, p] of FQ[:, p] Fh[j, p]
        for j in range(k):
            for p in range(k):
                b = Fh[j, p]
                if b != 0.0:
                    for i in range(k):
                        FQFt_t[j, i] += FQ_t[p, i] * b
        _mul(Fh, FQ, F2Q)
        for i in range(k):
            for j in range(k):
                Phi[e, i, j] = (1.0 if i == j else 0.0) + Fh[i, j] + F2[i, j] / 2.0 + F3[i, j] / 6.0
                Qd[e, i, j] = (
                    Qh[i, j]
                    + (FQ[i, j] + FQ[j, i]) / 2.0
                    + (F2Q[i, j] + F2Q[j, i] + 2 * FQFt_t[j, i]) / 6.0
                )
        if symmetrise:
            for i in range(k):
                for j in range(i + 1, k):
                    v = 0.5 * (Qd[e, i, j] + Qd[e, j, i])
                    Qd[e, i, j] = v
                    Qd[e, j, i] = v


@njit(cache=True, fastmath=False, nogil=True)
def compose(Phi: Any, Qd: Any, j: Any) -> None:  # pragma: no cover - compiled
    """Square each epoch's step ``j[e]`` times in place: Q_d ← Φ Q_d Φᵀ + Q_d, Φ ← Φ Φ (the
    series on dt / 2^j composed back to dt), then Q_d ← (Q_d + Q_dᵀ)/2; ``Phi``/``Qd``
    (c, k, k), ``j`` (c,) int."""
    c, k = Phi.shape[0], Phi.shape[1]
    A = np.empty((k, k))
    B = np.empty((k, k))
    T = np.empty((k, k))
    U = np.empty((k, k))
    for e in range(c):
        if j[e] == 0:
            continue
        P = Phi[e]  # Φ squared from Φ[e] itself, into two buffers in turn (no copies)
        Q = Qd[e]
        for level in range(j[e]):
            # Q ← (P Q) Pᵀ + Q, P ← P P: the products into preallocated arrays
            np.dot(P, Q, T)
            np.dot(T, P.T, U)
            Q += U
            P2 = A if level % 2 == 0 else B
            np.dot(P, P, P2)
            P = P2
        Phi[e] = P
        for a in range(k):
            for b in range(a, k):
                v = 0.5 * (Q[a, b] + Q[b, a])
                Q[a, b] = v
                Q[b, a] = v


__all__ = ["compose", "series"]
