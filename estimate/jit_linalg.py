"""Small dense linear algebra for the compiled kernels (numba): Cholesky factor and solve of a
leading block, symmetrisation, the prediction, and the Joseph-form update with one scalar
measurement (components with a diagonal R are processed one after the other). Written out
because the kernels call them per epoch on 16×16 matrices, where a LAPACK call costs more in
overhead than the arithmetic; shared by :mod:`estimate.kalman_jit` and
:mod:`estimate.covariance_jit`.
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
def nonzeros(h: Any, nz: Any) -> int:  # pragma: no cover - compiled
    """The indices of the non-zero entries of ``h`` (k,) into ``nz``; returns their count."""
    c = 0
    for p in range(h.shape[0]):
        if h[p] != 0.0:
            nz[c] = p
            c += 1
    return c


@njit(cache=True, fastmath=False, nogil=True)
def project(P: Any, h: Any, nz: Any, c: int, Ph: Any) -> float:  # pragma: no cover
    """Ph ← P hᵀ (k,) for a symmetric ``P`` (k, k), as the sum of the rows of P at the ``c``
    non-zero entries ``nz`` of the measurement row ``h`` (k,); returns h P hᵀ."""
    k = P.shape[0]
    for q in range(k):
        Ph[q] = 0.0
    for e in range(c):
        p = nz[e]
        hp = h[p]
        for q in range(k):
            Ph[q] += hp * P[p, q]
    s = 0.0
    for e in range(c):
        s += h[nz[e]] * Ph[nz[e]]
    return s


@njit(cache=True, fastmath=False, nogil=True)
def scalar_update(
    x: Any, P: Any, h: Any, nz: Any, c: int, z: float, r: float, Ph: Any, K: Any, Mh: Any, M: Any
) -> tuple[float, float]:  # pragma: no cover - compiled
    """The Joseph-form update of ``x``/``P`` (k,)/(k, k) in place with one scalar measurement
    z = h x + v, var(v) = r (``h`` (k,) with its ``c`` non-zero entries ``nz``; ``P``
    symmetric on entry and, exactly, on return). Returns (s, ν): the innovation variance
    s = h P hᵀ + r and the innovation ν = z − h x; s ≤ 0 (not positive definite) updates
    nothing. With K = P hᵀ / s:

        P⁺ = (I − K h) P (I − K h)ᵀ + K r Kᵀ,

    its two terms evaluated as such through the structure of I − K h: M = P − K (h P), then
    M − (M hᵀ) Kᵀ, plus r K Kᵀ, over the upper triangle (mirrored). ``Ph``, ``K``, ``Mh``
    (k,) and ``M`` (k, k) are work space. Components with a diagonal R updated one after
    the other give the joint update (to rounding): the s are the squared pivots of the
    Cholesky factorisation of the joint S, ν²/s sum to νᵀ S⁻¹ ν and ln s to ln det S."""
    k = x.shape[0]
    s = project(P, h, nz, c, Ph) + r
    if not s > 0.0:
        return s, 0.0
    nu = z
    for e in range(c):
        nu -= h[nz[e]] * x[nz[e]]
    for q in range(k):
        K[q] = Ph[q] / s
    for q in range(k):
        x[q] += K[q] * nu
    for q in range(k):  # M = (I − K h) P = P − K (h P), h P = (P hᵀ)ᵀ
        f = K[q]
        for j in range(k):
            M[q, j] = P[q, j] - f * Ph[j]
    for q in range(k):  # M hᵀ
        t = 0.0
        for e in range(c):
            t += M[q, nz[e]] * h[nz[e]]
        Mh[q] = t
    for q in range(k):  # (M − (M hᵀ) Kᵀ) + r K Kᵀ
        a = Mh[q]
        b = r * K[q]
        for j in range(q, k):
            P[q, j] = (M[q, j] - a * K[j]) + b * K[j]
    for q in range(k):
        for j in range(q + 1, k):
            P[j, q] = P[q, j]
    return s, nu


__all__ = [
    "chol",
    "chol_solve",
    "nonzeros",
    "predict",
    "project",
    "scalar_update",
    "symmetrise",
]
