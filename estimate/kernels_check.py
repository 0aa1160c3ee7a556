"""The C kernels' check on load: small systems through every kernel against the NumPy engine.

A compiler that miscompiles the kernels gives wrong numbers without any error (GCC 12 did, for
the 16-state Cholesky solve with ``-march=native`` on an AVX-512 machine; the build now uses
x86-64-v3, see ``setup.py``). So before :mod:`estimate.kernels` uses a built extension, it runs
random stable systems of 16 and 10 states (the sizes the kernels are specialised for) and 5
(their general code), 12 epochs each, through the forward filter, the full-storage and lean
smoothers (flight-mean rows included), the split smoother, the discretisation series and
squaring, and the likelihood, and compares them with the NumPy reference
(:func:`estimate.kalman.filter_smooth` ``engine="numpy"``, the NumPy series, a NumPy
likelihood) to 1e-8 relative; rounding differs at ~1e-14. ~5-10 ms, once per process.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from estimate.kalman import REACQUIRE_AFTER, KalmanSetup, filter_smooth

#: relative agreement the check asks for (the kernels agree to ~1e-14 where they are right)
RTOL = 1e-8
#: state counts checked: the kernels' specialised sizes and their general code
SIZES = (16, 10, 5)


def _system(rng: np.random.Generator, k: int, n: int = 12, m: int = 3) -> KalmanSetup:
    M = rng.standard_normal((k, k))
    A = 0.5 * (M - M.T) - 0.05 * np.eye(k)
    A[rng.random((k, k)) < 0.4] = 0.0  # zeros, as F and Φ have
    Phi = np.broadcast_to(np.eye(k) + 0.1 * A, (n, k, k)).copy()
    Qd = np.broadcast_to(np.diag(rng.uniform(0.01, 0.1, k)), (n, k, k)).copy()
    H = rng.standard_normal((n, m, k))
    z = rng.standard_normal((n, m))
    z[3, 1] = np.nan
    names = tuple(f"s{j}" for j in range(k))
    R = rng.uniform(0.1, 0.5, (n, m))
    return KalmanSetup(names, np.zeros(k), np.eye(k), Phi, Qd, z, H, R, gate_sigma=np.inf)


def _off(got: np.ndarray, want: np.ndarray) -> bool:
    scale = float(np.nanmax(np.abs(want))) or 1.0
    return not np.allclose(got, want, rtol=RTOL, atol=RTOL * scale, equal_nan=True)


def _smoothers(c: Any, s: KalmanSetup, ref: Any, rng: np.random.Generator) -> str | None:
    """forward, rts, rts_lean and rts_gains + rts_recursion against the NumPy run ``ref``."""
    n, m = s.z.shape
    k = s.x0.shape[0]
    x_pred, x_f = np.empty((n, k)), np.empty((n, k))
    P_pred, P_f = np.empty((n, k, k)), np.empty((n, k, k))
    out = [np.full((n, m), np.nan), np.full((n, m), np.nan), np.full(n, np.nan)]
    dof, rej = np.zeros(n, dtype=np.int64), np.zeros((n, m), dtype=bool)
    status = c.forward(s.Phi, s.Qd, s.z, s.H, s.R, s.x0, s.P0, s.gate_sigma, REACQUIRE_AFTER,
                       False, np.zeros(m, dtype=np.int64), x_pred, P_pred, x_f, P_f, *out, dof,
                       rej)  # fmt: skip
    if status != (0, 0) or _off(x_f, ref.x_filt) or _off(P_f, ref.P_filt) or _off(out[2], ref.nis):
        return "forward"
    xs, Ps, G = np.empty((n, k)), np.empty((n, k, k)), np.empty((n, k, k))
    if c.rts(x_f, P_f, x_pred, P_pred, s.Phi, xs, Ps, G) != (0, 0) or _off(Ps, ref.P_smooth):
        return "rts"
    A = rng.standard_normal((n, 2, k))
    A[:, :, ::2] = 0.0
    x, P, W, cross = x_f.copy(), P_f.copy(), np.zeros((k, 2)), np.zeros((2, 2))
    status = c.rts_lean(x, P, x_pred, s.Phi, s.Qd, np.empty((1, k, k)), A, W, cross)
    if status != (0, 0) or _off(x, ref.x_smooth) or _off(P, ref.P_smooth):
        return "rts_lean"
    U, full = np.zeros((2, k)), np.zeros((2, 2))
    for j in range(1, n):  # Σ_{i<j} A_i G_i ⋯ G_{j−1} P_s[j] A_jᵀ, the definition
        U = (U + A[j - 1]) @ G[j - 1]
        full += U @ Ps[j] @ A[j].T
    if _off(cross, full):
        return "rts_lean (flight mean)"
    Pp, B = np.empty((n, k, k)), np.empty((n, k, k))
    x2, P2 = x_f.copy(), P_f.copy()
    if c.rts_gains(P2, s.Phi, s.Qd, Pp, B) != (0, 0):
        return "rts_gains"
    status = c.rts_recursion(x2, P2, x_pred, Pp, B, A, np.zeros((k, 2)), np.zeros((2, 2)), 0)
    if status != (0, 0) or _off(P2, ref.P_smooth):
        return "rts_recursion"
    return None


def _discretisation(c: Any, rng: np.random.Generator, k: int) -> str | None:
    from estimate.ins3d_model import _series_numpy

    F = 0.1 * rng.standard_normal((4, k, k))
    F[:, rng.random((k, k)) < 0.7] = 0.0
    Q = np.diag(rng.uniform(0.1, 1.0, k))[None]
    h = np.array([0.2, 0.5, 1.0, 0.1])
    Phi, Qd = np.empty((4, k, k)), np.empty((4, k, k))
    c.series(F, Q, h, Phi, Qd, True)
    P_ref, Q_ref = _series_numpy(F, Q, h[:, None, None])
    if _off(Phi, P_ref) or _off(Qd, 0.5 * (Q_ref + np.swapaxes(Q_ref, 1, 2))):
        return "series"
    j = np.array([0, 1, 2, 0], dtype=np.int64)
    P_c, Q_c = Phi.copy(), Qd.copy()
    c.compose(P_c, Q_c, j)
    for e in (1, 2):
        P_e, Q_e = Phi[e], Qd[e]
        for _ in range(j[e]):
            Q_e, P_e = P_e @ Q_e @ P_e.T + Q_e, P_e @ P_e
        if _off(P_c[e], P_e) or _off(Q_c[e], Q_e):
            return "compose"
    return None


def _likelihood(c: Any, s: KalmanSetup) -> str | None:
    ll = np.zeros(1)
    if c.log_likelihood(s.Phi[None], s.Qd[None], s.x0, s.P0, s.z, s.H, s.R, ll) != (0, 0):
        return "log_likelihood"
    from estimate.kalman_stats import log_likelihood

    ref_ll = log_likelihood(s.Phi[None], s.Qd[None], s.x0, s.P0, s.z, s.H, s.R, engine="numpy")
    return "log_likelihood" if _off(ll, ref_ll) else None


def disagreement(c: Any) -> str | None:
    """None when the extension ``c`` reproduces the NumPy engine, else the first kernel that
    does not (and the state count)."""
    rng = np.random.default_rng(20261221)
    for k in SIZES:
        s = _system(rng, k)
        ref = filter_smooth(s, engine="numpy")
        bad = _smoothers(c, s, ref, rng) or _discretisation(c, rng, k) or _likelihood(c, s)
        if bad:
            return f"{bad}, {k} states"
    return None


__all__ = ["RTOL", "SIZES", "disagreement"]
