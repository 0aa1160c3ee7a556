"""The Kalman engine: one forward filter and one Rauch-Tung-Striebel smoother over a linear model.

Everything sequential in the estimator happens here and in :mod:`estimate.kalman_stats`
(STYLE §9): the forward filter and the RTS pass in :func:`filter_smooth`; there, the
cross-epoch covariance recursion of ``smoothed_mean`` (flight means with their exact σ) and the
innovation log-likelihood of many candidate models at once, ``log_likelihood`` (the vertical
loop's identification, ``estimate.vertical``).
The models (``estimate.ins3d``, ``estimate.channel``) build their transition matrices, noise
and measurements as stacked arrays and hand them over in a :class:`KalmanSetup`.

Shapes: ``n`` epochs, ``k`` states, ``m`` measurement components per epoch.

- Epoch ``i`` is predicted from ``i − 1`` with ``Phi[i]`` and ``Qd[i]`` (``Phi[0]``/``Qd[0]`` are
  ignored: epoch 0 starts from ``x0``/``P0``), then updated with the components of ``z[i]`` that
  are finite (NaN = missing) and pass the innovation gate.
- Updates are Joseph-form with Cholesky solves (LAPACK ``potrf``/``potrs``); every covariance is
  kept symmetric and checked positive definite; a loss of definiteness raises
  :class:`~estimate.errors.EstimationError` naming the epoch, never returns NaN. (The compiled
  kernels update the accepted components one after the other, scalar Joseph updates whose
  innovation variances are the pivots of S's Cholesky factorisation: R is diagonal, so this is
  the joint update to rounding.)
- Gate: a component whose innovation exceeds ``gate_sigma`` times its predicted innovation σ
  (``sqrt(H P⁻ Hᵀ + R)`` diagonal) is rejected and counted; the others update together. After
  :data:`REACQUIRE_AFTER` consecutive rejections a component is used again (not counted) until
  it passes the gate: a step in the data is followed, isolated outliers are not.

Two engines run this algebra: the compiled kernels of :mod:`estimate.kernels` (the default: the
package's C extension, or numba's kernels where it is not built; ~24 µs per epoch for 16 states
with numba's full-storage smoother against ~120 µs for the NumPy loop, which is per-call
overhead, not arithmetic; ~6 µs per epoch for numba's lean forward pass, ~4 µs for C's) and the
plain NumPy/LAPACK loop here, the reference the kernels are
tested against (``tests/test_kalman_jit.py``: the same numbers to rounding, the same gate
decisions and failure epochs). filterpy's ``KalmanFilter`` gives the same numbers (checked in
``tests/test_kalman.py``) at several times the NumPy loop's overhead; ``benchmarks/estimate.py``
measures all three in one run.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from estimate.errors import EstimationError

#: a component refused by the gate on this many consecutive epochs is taken again (and until its
#: innovation passes the gate): data that disagree persistently are not outliers, and a filter
#: that ignored them would diverge silently
REACQUIRE_AFTER = 10

_potrf = lapack.dpotrf
_potrs = lapack.dpotrs


@dataclass(frozen=True)
class KalmanSetup:
    """A linear-Gaussian model over ``n`` epochs (units are the caller's; shapes below).

    ``state_names`` (k,); ``x0`` (k,) and ``P0`` (k, k) at epoch 0; ``Phi`` (n, k, k) and
    ``Qd`` (n, k, k) with ``Phi[i]`` propagating epoch ``i − 1`` to ``i`` (index 0 ignored);
    ``z`` (n, m) measurements, NaN where a component is missing; ``H`` (n, m, k); ``R`` (n, m)
    measurement noise variances (must be > 0 wherever ``z`` is finite); ``gate_sigma``: innovation
    gate in σ per component (``math.inf`` disables it). ``transitions``: Φ and Q_d made on
    demand instead, ``transitions(lo, hi)`` → (hi − lo, k, k) each for epochs lo … hi − 1
    (``Phi``/``Qd`` then (0, k, k)): a streamed setup, run lean by the compiled engine chunk by
    chunk (:mod:`estimate.kalman_stream`) so that no (n, k, k) stack of them is ever held.
    ``keep_transitions``: a streamed run may keep its forward pass's Φ and Q_d for the backward
    one (up to ``kalman_stream.KEEP_BYTES``); False where they cost little to make again.
    """

    state_names: tuple[str, ...]
    x0: np.ndarray
    P0: np.ndarray
    Phi: np.ndarray
    Qd: np.ndarray
    z: np.ndarray
    H: np.ndarray
    R: np.ndarray
    gate_sigma: float = 5.0
    transitions: Callable[[int, int], tuple[np.ndarray, np.ndarray]] | None = None
    keep_transitions: bool = True


@dataclass(frozen=True)
class KalmanRun:
    """Filter and smoother output (shapes with ``n`` epochs, ``k`` states, ``m`` components).

    ``x_pred``/``P_pred`` (n, k)/(n, k, k): before the update at each epoch (epoch 0: the prior);
    ``x_filt``/``P_filt``: after it; ``x_smooth``/``P_smooth``: RTS smoothed. ``gain`` (n, k, k):
    the smoother gains G_i = P_f[i] Φ[i+1]ᵀ P_p[i+1]⁻¹ (``G[n − 1]`` = 0) when the engine kept
    them (the compiled engine does; the NumPy loop does not). A lean run
    (``filter_smooth(..., keep_filtered=False)``) keeps ``gain`` instead of
    ``P_pred`` and ``P_filt`` (both None): two (n, k, k) stacks fewer.
    ``innov`` (n, m): z − H x⁻, NaN where the component was missing; rejected components keep their
    innovation and are flagged in ``rejected`` (n, m) bool. ``innov_var`` (n, m): H P⁻ Hᵀ + R
    diagonal, NaN where missing. ``nis`` (n,): νᵀ S⁻¹ ν over the accepted components (NaN when
    none), ``dof`` (n,) int: number of accepted components.
    """

    state_names: tuple[str, ...]
    x_filt: np.ndarray
    P_filt: np.ndarray | None
    x_pred: np.ndarray
    P_pred: np.ndarray | None
    x_smooth: np.ndarray
    P_smooth: np.ndarray
    innov: np.ndarray
    innov_var: np.ndarray
    nis: np.ndarray
    dof: np.ndarray
    rejected: np.ndarray
    gain: np.ndarray | None = None
    #: the filtered covariance's block ``filtered_block`` (n, b, b), kept by a lean run asked
    #: for it (``filter_smooth(..., filtered_block=slice(a, b))``); None otherwise
    P_filt_block: np.ndarray | None = None
    #: a lean run given ``mean_rows`` A (n, q, k) or (q, k): those rows and the cross-epoch
    #: term Σ_{i<j} A_i cov(x_i, x_j) A_jᵀ (q, q) of their flight mean, summed by the smoother
    #: (``kalman_stats.smoothed_mean`` uses it for these rows; no gains are kept then)
    mean_rows: np.ndarray | None = None
    mean_cross: np.ndarray | None = None
    #: a streamed run (:mod:`estimate.kalman_stream`): the flight mean of its rows, (y (q,),
    #: cov (q, q)), and of its transitions what the fit tests need: the diagonal of Q_d
    #: (n − 1, k) over epochs 1 … n − 1 and which rows of Φ are unit rows at every epoch (k,)
    flight_mean: tuple[np.ndarray, np.ndarray] | None = None
    transition_summary: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def n_rejected(self) -> int:
        """Measurement components rejected by the gate over the whole run."""
        return int(self.rejected.sum())


def _check_setup(s: KalmanSetup) -> tuple[int, int, int]:
    """Validate shapes and values; return (n, k, m)."""
    k = len(s.state_names)
    if s.x0.shape != (k,) or s.P0.shape != (k, k):
        raise EstimationError(
            f"Kalman setup: x0 {s.x0.shape} / P0 {s.P0.shape} do not match {k} state names"
        )
    if s.z.ndim != 2:
        raise EstimationError(f"Kalman setup: z must be (n, m), got shape {s.z.shape}")
    n, m = s.z.shape
    if n < 1:
        raise EstimationError("Kalman setup: no epochs")
    nt = 0 if s.transitions is not None else n  # a streamed setup holds no Φ, Q_d
    expected = {"Phi": (nt, k, k), "Qd": (nt, k, k), "H": (n, m, k), "R": (n, m)}
    for name, shape in expected.items():
        got = getattr(s, name).shape
        if got != shape:
            raise EstimationError(f"Kalman setup: {name} has shape {got}, expected {shape}")
    for name in ("x0", "P0", "Phi", "Qd", "H"):
        if not np.all(np.isfinite(getattr(s, name))):
            raise EstimationError(f"Kalman setup: {name} contains NaN or infinity")
    used = np.isfinite(s.z)
    bad_r = used & ~(s.R > 0.0)
    if bad_r.any():
        i, j = np.argwhere(bad_r)[0]
        raise EstimationError(
            f"Kalman setup: measurement variance R[{i}, {j}] = {s.R[i, j]} is not > 0", epoch=int(i)
        )
    if not s.gate_sigma > 0.0:
        raise EstimationError(f"Kalman setup: gate_sigma must be > 0, got {s.gate_sigma}")
    return n, k, m


def _chol_or_raise(A: np.ndarray, what: str, epoch: int) -> np.ndarray:
    """Lower Cholesky factor of a symmetric matrix, or EstimationError naming the epoch."""
    c, info = _potrf(A, lower=1, clean=0)
    if info != 0:
        raise EstimationError(
            f"{what} lost positive definiteness (LAPACK potrf info={info})", epoch=epoch
        )
    return np.asarray(c)


#: the engines of :func:`filter_smooth`: the compiled kernels (``estimate.kernels``, the
#: default) and this module's NumPy loop (the reference they are tested against)
ENGINES = ("compiled", "numpy")


def filter_smooth(
    setup: KalmanSetup,
    engine: str = "compiled",
    *,
    keep_filtered: bool = True,
    filtered_block: slice | None = None,
    mean_rows: np.ndarray | Callable[[int, int], np.ndarray] | None = None,
) -> KalmanRun:
    """Run the forward Kalman filter and the RTS smoother over ``setup``; see the module doc.

    ``engine``: ``"compiled"`` (the C or numba kernels, ~4-6x faster per epoch) or ``"numpy"``
    (the plain NumPy/LAPACK loop below); the two agree to rounding. ``keep_filtered=False``
    (compiled engine): a lean run, the filtered covariances smoothed in place and the predicted
    ones not kept, the smoother gains kept instead (what ``kalman_stats.smoothed_mean``
    needs): the same numbers with two (n, k, k) stacks fewer. ``filtered_block``: also keep
    that block of the filtered covariance (``KalmanRun.P_filt_block``), e.g. for σ(t) as known
    at t from a lean run.
    ``mean_rows`` A (n, q, k) or (q, k) (or a function of (lo, hi) giving A's epochs lo … hi − 1,
    what a streamed setup needs), with a lean compiled run: the rows of the flight mean
    the caller will ask ``kalman_stats.smoothed_mean`` for; the smoother sums its cross-epoch
    terms on the way and keeps no gains (one (n, k, k) stack fewer again); ignored otherwise."""
    if setup.transitions is not None:
        if engine != "compiled" or keep_filtered or isinstance(mean_rows, np.ndarray):
            raise EstimationError(
                "a streamed Kalman setup runs lean on the compiled engine, its flight-mean rows "
                "given as a function of (lo, hi)"
            )
        from estimate.kalman_stream import run_streamed

        return run_streamed(setup, filtered_block, mean_rows)
    if engine == "compiled":
        from estimate.kalman_compiled import run_compiled

        rows = mean_rows(0, setup.z.shape[0]) if callable(mean_rows) else mean_rows
        return run_compiled(setup, keep_filtered, filtered_block, rows)
    if engine != "numpy":
        raise EstimationError(f"unknown Kalman engine {engine!r}; choose one of {ENGINES}")
    run = _filter_smooth_numpy(setup)
    if filtered_block is not None:
        assert run.P_filt is not None  # the NumPy loop keeps every stack
        blk = run.P_filt[:, filtered_block, filtered_block].copy()
        run = dataclasses.replace(run, P_filt_block=blk)
    return run


def _filter_smooth_numpy(setup: KalmanSetup) -> KalmanRun:
    n, k, m = _check_setup(setup)
    Phi, Qd, z, H, R = setup.Phi, setup.Qd, setup.z, setup.H, setup.R
    gate = float(setup.gate_sigma)
    avail_all = np.isfinite(z)
    n_avail = avail_all.sum(axis=1).tolist()
    streak = np.zeros(m, dtype=np.int64)  # consecutive rejections per component
    in_streak = False
    all_idx = np.arange(m)

    x_pred = np.empty((n, k))
    P_pred = np.empty((n, k, k))
    x_filt = np.empty((n, k))
    P_filt = np.empty((n, k, k))
    innov = np.full((n, m), np.nan)
    innov_var = np.full((n, m), np.nan)
    nis = np.full(n, np.nan)
    dof = np.zeros(n, dtype=np.int64)
    rejected = np.zeros((n, m), dtype=bool)
    eye = np.eye(k)

    x = np.array(setup.x0, dtype=np.float64)
    P = 0.5 * (setup.P0 + setup.P0.T)
    _chol_or_raise(P, "prior covariance P0", 0)
    # --- the one sequential loop, forward ---
    for i in range(n):
        if i > 0:
            F = Phi[i]
            x = F @ x
            P = F @ P @ F.T + Qd[i]
            P = 0.5 * (P + P.T)
        x_pred[i] = x
        P_pred[i] = P
        n_av = n_avail[i]
        if n_av:
            if n_av == m:  # the common case: no fancy indexing
                idx, Hi, zi, Ri = all_idx, H[i], z[i], R[i]
            else:
                idx = np.flatnonzero(avail_all[i])
                Hi, zi, Ri = H[i, idx], z[i, idx], R[i, idx]
            nu = zi - Hi @ x
            PHt = P @ Hi.T
            S = Hi @ PHt
            S.flat[:: idx.size + 1] += Ri
            s_diag = S.diagonal().copy()
            if not np.all(s_diag > 0.0):
                raise EstimationError("innovation variance is not positive", epoch=i)
            innov[i, idx] = nu
            innov_var[i, idx] = s_diag
            ok = np.abs(nu) <= gate * np.sqrt(s_diag)
            if ok.all():
                if in_streak:
                    streak[idx] = 0
                    in_streak = bool(streak.any())
            else:
                streak[idx[ok]] = 0
                streak[idx[~ok]] += 1
                in_streak = True
                ok |= streak[idx] > REACQUIRE_AFTER  # persistently refused: re-acquire the data
            if not ok.all():
                rejected[i, idx[~ok]] = True
                Hi, nu, PHt, Ri = Hi[ok], nu[ok], PHt[:, ok], Ri[ok]
                S = S[np.ix_(ok, ok)]
                idx = idx[ok]
            if idx.size:
                c = _chol_or_raise(S, "innovation covariance", i)
                Sinv_HP, _ = _potrs(c, PHt.T, lower=1)  # S⁻¹ H P, (a, k)
                K = Sinv_HP.T
                Sinv_nu, _ = _potrs(c, nu, lower=1)
                nis[i] = float(nu @ Sinv_nu)
                dof[i] = idx.size
                x = x + K @ nu
                IKH = eye - K @ Hi
                P = IKH @ P @ IKH.T + (K * Ri) @ K.T
                P = 0.5 * (P + P.T)
        _chol_or_raise(P, "filtered covariance", i)
        x_filt[i] = x
        P_filt[i] = P

    x_smooth, P_smooth = _rts(x_filt, P_filt, x_pred, P_pred, Phi)
    return KalmanRun(
        state_names=tuple(setup.state_names),
        x_filt=x_filt,
        P_filt=P_filt,
        x_pred=x_pred,
        P_pred=P_pred,
        x_smooth=x_smooth,
        P_smooth=P_smooth,
        innov=innov,
        innov_var=innov_var,
        nis=nis,
        dof=dof,
        rejected=rejected,
    )


def _rts(
    x_filt: np.ndarray, P_filt: np.ndarray, x_pred: np.ndarray, P_pred: np.ndarray, Phi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Rauch-Tung-Striebel backward pass (the sequential part of the smoother)."""
    n = x_filt.shape[0]
    xs = x_filt.copy()
    Ps = P_filt.copy()
    for i in range(n - 2, -1, -1):
        Pp = P_pred[i + 1]
        c = _chol_or_raise(Pp, "predicted covariance (smoother)", i + 1)
        # gain C = P_f Φᵀ P_p⁻¹  →  Cᵀ = P_p⁻¹ Φ P_f
        Ct, _ = _potrs(c, Phi[i + 1] @ P_filt[i], lower=1)
        C = Ct.T
        xs[i] = x_filt[i] + C @ (xs[i + 1] - x_pred[i + 1])
        P = P_filt[i] + C @ (Ps[i + 1] - Pp) @ Ct
        P = 0.5 * (P + P.T)
        _chol_or_raise(P, "smoothed covariance", i)
        Ps[i] = P
    return xs, Ps
