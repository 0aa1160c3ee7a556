"""What a Kalman run's covariances give beyond the smoother itself: the mean of a flight's
states with its exact smoothed covariance (:func:`smoothed_mean`), covariance propagation
without data (:func:`propagate_covariance`, the planning tool) and the innovation
log-likelihood of candidate models at once (:func:`log_likelihood`, the vertical loop's
identification). Each has a compiled kernel (:mod:`estimate.kernels`: C, or numba's
:mod:`estimate.covariance_jit`) and, where it is the reference, a NumPy form beside it.
"""

from __future__ import annotations

import math

import numpy as np

from estimate.errors import EstimationError
from estimate.kalman import ENGINES, KalmanRun


def summed_quadratic(a: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Σ_n a_n P_n a_nᵀ (q, q) of ``a`` (n, q, k) and ``P`` (n, k, k), as two batched products
    summed over the epochs: ``np.einsum("nqk,nrk->qr", a @ P, a)`` to rounding, whose own loop
    is ~5x slower for these shapes (4096 epochs, 12 rows, 18 states: ~14 against ~3 ms; the
    streamed run's backward pass does it once per span on its main thread)."""
    out: np.ndarray = np.matmul(a @ P, np.swapaxes(a, 1, 2)).sum(axis=0)
    return out


def smoothed_mean(
    run: KalmanRun, Phi: np.ndarray, A: np.ndarray, chunk: int = 4096
) -> tuple[np.ndarray, np.ndarray]:
    """Mean over the epochs of ``y_i = A[i] x_i`` and its exact smoothed covariance.

    ``A`` (n, q, k) or (q, k); returns ``y_mean`` (q,) and ``cov`` (q, q), including the
    correlation of the smoothed states across epochs: cov(x_i, x_j) = G_i ⋯ G_{j−1} P_s[j] for
    i < j, with G_i = P_f[i] Φ[i+1]ᵀ P_p[i+1]⁻¹ the RTS gains (the cross terms the smoother
    summed, ``run.mean_cross``, when ``A`` is the run's ``mean_rows``; ``run.gain`` when the
    run kept them, else recomputed here in chunks of ``chunk`` epochs).
    """
    from estimate import kernels

    n, k = run.x_smooth.shape
    A3 = np.broadcast_to(A, (n, *A.shape[-2:])) if A.ndim == 2 else A
    q = A3.shape[1]
    y_mean = np.einsum("nqk,nk->q", A3, run.x_smooth) / n
    cov = np.zeros((q, q))
    for c0 in range(0, n, chunk):  # Σ A P Aᵀ (batched matmul first), in chunks
        a3 = A3[c0 : c0 + chunk]
        cov += summed_quadratic(a3, run.P_smooth[c0 : c0 + chunk])
    A_k = np.ascontiguousarray(A[None] if A.ndim == 2 else A, dtype=np.float64)
    if run.mean_cross is not None and run.mean_rows is A:
        cross = run.mean_cross
    elif run.gain is not None:
        cross = kernels.mean_cross(A_k, run.gain, run.P_smooth)
    else:  # the gains recomputed from the kept covariances, in chunks (U carried across)
        if run.P_pred is None or run.P_filt is None:
            raise EstimationError(
                "smoothed_mean needs the run's gains or its P_pred and P_filt (a lean run given "
                "mean_rows serves those rows only)"
            )
        U = np.zeros((q, k))
        cross = np.zeros((q, q))
        for c0 in range(0, n - 1, chunk):
            c1 = min(c0 + chunk, n - 1)
            # Gᵀ = P_p[i+1]⁻¹ Φ[i+1] P_f[i], batched
            Gt = np.linalg.solve(
                run.P_pred[c0 + 1 : c1 + 1], Phi[c0 + 1 : c1 + 1] @ run.P_filt[c0:c1]
            )
            G = np.swapaxes(Gt, 1, 2)
            for i in range(c1 - c0):
                j = c0 + i + 1
                U = (U + A3[j - 1]) @ G[i]
                cross += U @ run.P_smooth[j] @ A3[j].T
    cov = (cov + cross + cross.T) / (n * n)
    return y_mean, 0.5 * (cov + cov.T)


def propagate_covariance(
    Phi: np.ndarray, Qd: np.ndarray, P0: np.ndarray, block: slice
) -> np.ndarray:
    """The covariance of a model run without any data, P_i = Φ_i P_{i−1} Φ_iᵀ + Q_d,i from
    ``P0`` at epoch 0 (``Phi``/``Qd`` (n, k, k), index 0 ignored as in :class:`KalmanSetup`):
    the ``block`` (start:stop) of every P_i, (n, b, b). Compiled (``kernels.propagate``)."""
    from estimate import kernels

    lo, hi, step = block.indices(P0.shape[0])
    if step != 1 or hi <= lo:
        raise EstimationError(f"propagate_covariance: block must be a contiguous slice, {block}")
    out = np.empty((Phi.shape[0], hi - lo, hi - lo))
    f64 = np.float64
    kernels.propagate(
        np.ascontiguousarray(Phi, f64),
        np.ascontiguousarray(Qd, f64),
        np.ascontiguousarray(P0, f64),
        lo,
        hi,
        out,
    )
    return out


def log_likelihood(
    Phi: np.ndarray,
    Qd: np.ndarray,
    x0: np.ndarray,
    P0: np.ndarray,
    z: np.ndarray,
    H: np.ndarray,
    R: np.ndarray,
    engine: str = "compiled",
) -> np.ndarray:
    """Innovation log-likelihood ln p(z₁ … zₙ) of ``b`` linear-Gaussian models at once.

    The models share the measurements ``z`` (n, m) (NaN = missing), ``H`` (n, m, k), ``R``
    (n, m) and the prior ``x0`` (k,), ``P0`` (k, k); they differ in ``Phi`` and ``Qd``
    (b, n, k, k), epoch 0 ignored as in :class:`KalmanSetup`. Forward filter only, no gate (every
    candidate model is judged on every measurement; a gate would let a wrong model discard the
    data that refute it), Joseph-form updates. Returns (b,): Σᵢ −½ (νᵢᵀ Sᵢ⁻¹ νᵢ + ln det 2πSᵢ).
    Raises :class:`EstimationError` when an innovation covariance is not positive definite.
    ``engine``: ``"compiled"`` (``estimate.kernels.log_likelihood``, the default) or
    ``"numpy"`` (the batched loop below, the reference it is tested against).
    """
    if engine == "compiled":
        from estimate import kernels

        f64 = np.float64
        out = np.zeros(Phi.shape[0])
        c = [np.ascontiguousarray(a, f64) for a in (Phi, Qd, x0, P0, z, H, R)]
        status, epoch = kernels.log_likelihood(c[0], c[1], c[2], c[3], c[4], c[5], c[6], out)
        if status:
            raise EstimationError(
                "innovation covariance lost positive definiteness (likelihood)", epoch=epoch
            )
        return out
    if engine != "numpy":
        raise EstimationError(f"unknown Kalman engine {engine!r}; choose one of {ENGINES}")
    b, n, k, _ = Phi.shape
    avail = np.isfinite(z)
    x = np.broadcast_to(np.asarray(x0, dtype=np.float64), (b, k)).copy()
    P = np.broadcast_to(0.5 * (P0 + P0.T), (b, k, k)).copy()
    ll = np.zeros(b)
    eye = np.eye(k)
    log_2pi = math.log(2.0 * math.pi)
    # --- the one sequential loop of the likelihood ---
    for i in range(n):
        if i > 0:
            F = Phi[:, i]
            x = np.einsum("bij,bj->bi", F, x)
            P = F @ P @ np.swapaxes(F, 1, 2) + Qd[:, i]
        idx = np.flatnonzero(avail[i])
        if not idx.size:
            continue
        Hi, zi, Ri = H[i, idx], z[i, idx], R[i, idx]
        PHt = P @ Hi.T  # (b, k, a)
        S = Hi @ PHt
        S += np.diag(Ri)
        try:
            L = np.linalg.cholesky(S)
        except np.linalg.LinAlgError as err:
            raise EstimationError(
                "innovation covariance lost positive definiteness (likelihood)", epoch=i
            ) from err
        Sinv = np.linalg.inv(S)
        nu = zi - x @ Hi.T  # (b, a)
        K = PHt @ Sinv  # (b, k, a)
        ll -= 0.5 * (
            np.einsum("ba,bac,bc->b", nu, Sinv, nu)
            + 2.0 * np.log(np.diagonal(L, axis1=1, axis2=2)).sum(axis=1)
            + idx.size * log_2pi
        )
        x = x + np.einsum("bka,ba->bk", K, nu)
        IKH = eye - K @ Hi
        P = IKH @ P @ np.swapaxes(IKH, 1, 2) + (K * Ri) @ np.swapaxes(K, 1, 2)
        P = 0.5 * (P + np.swapaxes(P, 1, 2))
    return ll
