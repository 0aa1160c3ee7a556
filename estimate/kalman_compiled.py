"""The compiled engine's run of :func:`estimate.kalman.filter_smooth` on a stored setup: the
forward filter and the RTS pass, full-storage or lean, through the kernels of
:mod:`estimate.kernels` (C, or numba's), their status codes turned into
:class:`~estimate.errors.EstimationError` with the same messages as the NumPy engine's. (The
streamed run, whose transitions are made chunk by chunk, is :mod:`estimate.kalman_stream`.)
"""

from __future__ import annotations

import numpy as np

from estimate import kernels
from estimate.errors import EstimationError
from estimate.kalman import REACQUIRE_AFTER, KalmanRun, KalmanSetup, _check_setup


def run_compiled(
    setup: KalmanSetup,
    keep_filtered: bool,
    filtered_block: slice | None = None,
    mean_rows: np.ndarray | None = None,
) -> KalmanRun:
    """:func:`estimate.kalman.filter_smooth` with the compiled kernels (see there)."""
    n, k, m = _check_setup(setup)
    lean = not keep_filtered
    f64 = np.float64
    Phi, Qd = np.ascontiguousarray(setup.Phi, f64), np.ascontiguousarray(setup.Qd, f64)
    z, H = np.ascontiguousarray(setup.z, f64), np.ascontiguousarray(setup.H, f64)
    R = np.ascontiguousarray(setup.R, f64)
    x_pred, x_filt = np.empty((n, k)), np.empty((n, k))
    # a lean run keeps no predicted covariance (its smoother recomputes each one)
    P_pred, P_filt = np.empty((1 if lean else n, k, k)), np.empty((n, k, k))
    innov = np.full((n, m), np.nan)
    innov_var = np.full((n, m), np.nan)
    nis = np.full(n, np.nan)
    dof = np.zeros(n, dtype=np.int64)
    rejected = np.zeros((n, m), dtype=bool)
    status, epoch = kernels.forward(
        Phi, Qd, z, H, R,
        np.ascontiguousarray(setup.x0, f64), np.ascontiguousarray(setup.P0, f64),
        float(setup.gate_sigma), REACQUIRE_AFTER, False, np.zeros(m, dtype=np.int64),
        x_pred, P_pred, x_filt, P_filt, innov, innov_var, nis, dof, rejected,
    )  # fmt: skip
    gain: np.ndarray | None = None
    cross: np.ndarray | None = None
    block: np.ndarray | None = None
    if status == 0 and filtered_block is not None:
        block = P_filt[:, filtered_block, filtered_block].copy()
    kept_filt: np.ndarray | None = P_filt
    kept_pred: np.ndarray | None = P_pred
    if status == 0 and keep_filtered:
        x_smooth, P_smooth, gain = np.empty((n, k)), np.empty((n, k, k)), np.empty((n, k, k))
        status, epoch = kernels.rts(x_filt, P_filt, x_pred, P_pred, Phi, x_smooth, P_smooth, gain)
    elif status == 0:
        kept_pred = kept_filt = None
        x_smooth, P_smooth = x_filt.copy(), P_filt
        if mean_rows is None:  # the gains kept for smoothed_mean
            gain, A = np.empty((n, k, k)), np.zeros((1, 0, k))
        else:  # the flight mean's cross terms summed on the way: no gains kept
            A = np.ascontiguousarray(mean_rows[None] if mean_rows.ndim == 2 else mean_rows, f64)
        cross = np.zeros((A.shape[1], A.shape[1]))
        G = gain if gain is not None else np.empty((1, k, k))
        W = np.zeros((k, A.shape[1]))
        status, epoch = kernels.rts_lean(x_smooth, P_smooth, x_pred, Phi, Qd, G, A, W, cross)
        if mean_rows is None:
            cross = None
    if status:
        raise EstimationError(f"{kernels.FAILURES[status]} (compiled engine)", epoch=epoch)
    return KalmanRun(
        state_names=tuple(setup.state_names),
        x_filt=x_filt,
        P_filt=kept_filt,
        x_pred=x_pred,
        P_pred=kept_pred,
        x_smooth=x_smooth,
        P_smooth=P_smooth,
        innov=innov,
        innov_var=innov_var,
        nis=nis,
        dof=dof,
        rejected=rejected,
        gain=gain,
        P_filt_block=block,
        mean_rows=mean_rows if cross is not None else None,
        mean_cross=cross,
    )


__all__ = ["run_compiled"]
