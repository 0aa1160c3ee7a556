"""The ``3d`` model run without data: the σ a flight over a trajectory will give (``navcert plan``).

Covariance-only: the filter's and the RTS smoother's covariances do not depend on the data
(the innovations of an error-free trajectory are zero and never meet the gate), so the
estimator itself — :func:`~estimate.ins3d.prepare_inputs`, :func:`~estimate.ins3d.build_setup`
(its Φ, Q_d, H, R and prior), :func:`~estimate.kalman.filter_smooth` (compiled engine) and
:func:`~estimate.ins3d_report.pack_estimate` (flight means with ``smoothed_mean``'s exact σ,
observability = posterior/prior, confounds) — runs over an error-free pair (e.g.
:func:`~estimate.ins3d_synth.zero_difference_pair`) and returns the σ that processing the
flight will report. The vertical channel is the options' fixed one
(:func:`~estimate.ins3d_dynamics.fixed_channel`); ``vertical = "identify"`` identifies the loop
from the flight, whose gains' uncertainty widens accel_bias_z (and little else) beyond this.

σ(t): the forward filter's σ at t, the σ of each quantity had the flight ended at t (exact for
the final tilt and heading; for the flight-mean biases, the σ of the bias state itself).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from align import AlignedPair
from estimate.ins3d import build_setup, prepare_inputs
from estimate.ins3d_dynamics import fixed_channel
from estimate.ins3d_model import ATT, BA, BG, HEADING
from estimate.ins3d_report import pack_estimate
from estimate.kalman import KalmanSetup, filter_smooth
from estimate.kalman_stats import propagate_covariance
from estimate.names import Source
from estimate.options import SmootherOptions
from estimate.result import Estimate

#: the states whose filtered covariance σ(t) needs: attitude (tilt, heading) to the biases
FILTERED = slice(ATT.start, BA.stop)
#: the navigation-frame (C_nb · body) horizontal components of the gyro and accelerometer biases
_NAV = {
    "gyro": (Source.GYRO_DRIFT_N, Source.GYRO_DRIFT_E),
    "accel": (Source.ACCEL_BIAS_N, Source.ACCEL_BIAS_E),
}
_BODY = {
    "gyro": (Source.GYRO_BIAS_X, Source.GYRO_BIAS_Y, Source.GYRO_BIAS_Z),
    "accel": (Source.ACCEL_BIAS_X, Source.ACCEL_BIAS_Y, Source.ACCEL_BIAS_Z),
}


@dataclass(frozen=True)
class CovarianceRun:
    """The estimator's run without data: the packed Estimate (values zero, σ as the flight's),
    ``sigma_t`` the forward σ(t) (n,) in SI of the tilts and heading at t and of the bias
    sources (keyed by :class:`~estimate.names.Source`), ``t_s`` (n,) [s] since the first valid
    epoch, and the model (``setup``: Φ, Q_d, prior)."""

    estimate: Estimate
    sigma_t: dict[str, np.ndarray]
    t_s: np.ndarray
    setup: KalmanSetup


def covariance_run(pair: AlignedPair, options: SmootherOptions) -> CovarianceRun:
    """Run the ``3d`` model over ``pair`` (zero differences, one clock) and pack it."""
    inp = prepare_inputs(pair, options, with_clock=False)
    setup = build_setup(inp, options, fixed_channel(options, inp))
    # a lean run (no predicted-covariance stack) that keeps the filtered attitude/bias block
    run = filter_smooth(setup, options.kalman_engine, keep_filtered=False, filtered_block=FILTERED)
    est = pack_estimate(inp, setup, run, options)
    P = run.P_filt_block  # σ(t) as known at t: the forward filter's covariance
    assert P is not None  # kept (filtered_block)
    C = inp.C_nb
    o = FILTERED.start
    sig: dict[str, np.ndarray] = {
        Source.TILT_N_FINAL: np.sqrt(P[:, ATT.start - o, ATT.start - o]),
        Source.TILT_E_FINAL: np.sqrt(P[:, ATT.start + 1 - o, ATT.start + 1 - o]),
        Source.HEADING_ERROR_FINAL: np.sqrt(P[:, HEADING - o, HEADING - o]),
    }
    for full, pre in ((BG, "gyro"), (BA, "accel")):
        blk = slice(full.start - o, full.stop - o)
        cov = C @ P[:, blk, blk] @ np.swapaxes(C, 1, 2)
        for a, name in enumerate(_NAV[pre]):
            sig[name] = np.sqrt(cov[:, a, a])
        for a, name in enumerate(_BODY[pre]):
            sig[name] = np.sqrt(P[:, blk.start + a, blk.start + a])
    return CovarianceRun(est, sig, inp.t_s, setup)


def free_position_cov(
    setup: KalmanSetup, gyro_bias_sigma_radps: float, accel_bias_sigma_mps2: float
) -> np.ndarray:
    """(n, 2, 2) north/east position-error covariance [m²] of the model run without any data
    (Φ, Q_d of ``setup``) from its prior with the body gyro [rad/s] and accelerometer [m/s²]
    biases' 1σ replaced: the position error of an INS with biases of that size."""
    p0 = np.diag(setup.P0).copy()
    p0[BG] = gyro_bias_sigma_radps**2
    p0[BA] = accel_bias_sigma_mps2**2
    return propagate_covariance(setup.Phi, setup.Qd, np.diag(p0), slice(0, 2))
