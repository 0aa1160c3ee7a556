"""Small dense linear algebra for the compiled kernels (numba): Cholesky factor and solve of a
leading block, symmetrisation, the Joseph-form measurement update. Written out because the
kernels call them per epoch on 16×16 matrices, where a LAPACK call costs more in overhead than
the arithmetic; shared by :mod:`estimate.kalman_jit` and :mod:`estimate.covariance_jit`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit


@njit(cache=True, fastmath=False, nogil=True)
def chol(A: Any, L: Any, a: int) -> bool:  # pragma: no cover - compiled
    """Lower Cholesky factor of A[:a, :a] into L[:a, :a]; False when not positive definite."""
    for j in range(a):
        s = A[j, j]
        for p in range(j):
            s -= L[j, p] * L[j, p]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, a):
            t = A[i, j]
            for p in range(j):
                t -= L[i, p] * L[j, p]
            L[i, j] = t / d
        for i in range(j):
            L[i, j] = 0.0
    return True


@njit(cache=True, fastmath=False, nogil=True)
def chol_solve(L: Any, a: int, B: Any, c: int) -> None:  # pragma: no cover - compiled
    """B[:a, :c] ← (L Lᵀ)⁻¹ B[:a, :c] in place (forward then back substitution).

    Row by row, all columns at once (the inner loop runs along a row of B, which the compiler
    vectorises); each element sees the same operations in the same order as a column-by-column
    substitution, so the result is the same to the bit."""
    for i in range(a):
        for p in range(i):
            f = L[i, p]
            for col in range(c):
                B[i, col] -= f * B[p, col]
        d = L[i, i]
        for col in range(c):
            B[i, col] /= d
    for i in range(a - 1, -1, -1):
        for p in range(i + 1, a):
            f = L[p, i]
            for col in range(c):
                B[i, col] -= f * B[p, col]
        d = L[i, i]
        for col in range(c):
            B[i, col] /= d


@njit(cache=True, fastmath=False, nogil=True)
def symmetrise(P: Any) -> None:  # pragma: no cover - compiled
    k = P.shape[0]
    for i in range(k):
        for j in range(i + 1, k):
            v = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = v
            P[j, i] = v


@njit(cache=True, fastmath=False, nogil=True)
def predict(F: Any, P: Any, Q: Any, T: Any, out: Any) -> None:  # pragma: no cover - compiled
    """out ← (F P) Fᵀ + Q, the products into preallocated (k, k) arrays (``T`` work space;
    ``out`` may be ``P``): the operations of ``F @ P @ F.T + Q`` without its allocations."""
    np.dot(F, P, T)
    np.dot(T, F.T, out)
    out += Q


@njit(cache=True, fastmath=False, nogil=True)
def joseph_update(
    x: Any,
    P: Any,
    B: Any,
    nu: Any,
    Hs: Any,
    Rs: Any,
    a: int,
    K: Any,
    IKH: Any,
    T: Any,
    KRK: Any,
    work: Any,
    out: Any,
) -> None:  # pragma: no cover - compiled
    """The measurement update of ``a`` components: ``B`` holds [S⁻¹ H P | S⁻¹ ν] (a, k + 1),
    ``Hs`` (a, k) and ``Rs`` (a,) the accepted rows and their variances; x += K ν in place and
    the Joseph-form P⁺ = (I − K H) P (I − K H)ᵀ + K R Kᵀ (symmetrised) into ``out`` (k, k; may
    be ``P``); ``K`` (k, m), ``IKH``, ``T``, ``KRK`` (k, k) and ``work`` (≥ 2 k m) are work
    space (nothing is allocated per call)."""
    k = x.shape[0]
    for q in range(k):
        for r in range(a):
            K[q, r] = B[r, q]
    for q in range(k):
        t = 0.0
        for r in range(a):
            t += K[q, r] * nu[r]
        x[q] += t
    for q in range(k):
        for p in range(k):
            t = 0.0
            for r in range(a):
                t += K[q, r] * Hs[r, p]
            IKH[q, p] = (1.0 if q == p else 0.0) - t
    # K R and K[:, :a]: contiguous (k, a) views of the flat work buffer (nothing allocated)
    KR = work[: k * a].reshape((k, a))
    Ka = work[k * a : 2 * k * a].reshape((k, a))
    for q in range(k):
        for r in range(a):
            KR[q, r] = K[q, r] * Rs[r]
            Ka[q, r] = K[q, r]
    np.dot(KR, Ka.T, KRK)
    np.dot(IKH, P, T)
    np.dot(T, IKH.T, out)
    out += KRK
    symmetrise(out)


@njit(cache=True, fastmath=False, nogil=True)
def innovation(
    x: Any,
    P: Any,
    z: Any,
    H: Any,
    R: Any,
    idx: Any,
    a: int,
    nu: Any,
    Hs: Any,
    Rs: Any,
    PHt: Any,
    S: Any,
) -> None:  # pragma: no cover - compiled
    """The innovation of the ``a`` components ``idx[:a]`` of one epoch (``z`` (m,), ``H``
    (m, k), ``R`` (m,)): their rows into ``Hs``/``Rs``, ν = z − H x into ``nu``, P Hᵀ (k, a)
    into ``PHt`` and S = H P Hᵀ + R (a, a) into ``S``."""
    k = x.shape[0]
    for r in range(a):
        j = idx[r]
        Rs[r] = R[j]
        t = z[j]
        for q in range(k):
            Hs[r, q] = H[j, q]
            t -= H[j, q] * x[q]
        nu[r] = t
    for q in range(k):
        for r in range(a):
            t = 0.0
            for p in range(k):
                t += P[q, p] * Hs[r, p]
            PHt[q, r] = t
    for r in range(a):
        for c in range(a):
            t = 0.0
            for p in range(k):
                t += Hs[r, p] * PHt[p, c]
            S[r, c] = t
        S[r, r] += Rs[r]


@njit(cache=True, fastmath=False, nogil=True)
def gain_solve(L: Any, a: int, PHt: Any, nu: Any, B: Any) -> None:  # pragma: no cover - compiled
    """B[:a] ← S⁻¹ [ (P Hᵀ)ᵀ | ν ] (a, k + 1) with ``L`` the Cholesky factor of S: the rows
    the Joseph update (:func:`joseph_update`) and the NIS read."""
    k = PHt.shape[0]
    for r in range(a):
        for q in range(k):
            B[r, q] = PHt[q, r]
        B[r, k] = nu[r]
    chol_solve(L, a, B, k + 1)


__all__ = [
    "chol",
    "chol_solve",
    "gain_solve",
    "innovation",
    "joseph_update",
    "predict",
    "symmetrise",
]
