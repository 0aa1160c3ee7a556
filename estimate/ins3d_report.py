"""Packing a ``3d`` smoother run into the :class:`~estimate.result.Estimate`.

Flight-mean sources (body biases, nav-frame drifts and accelerometer biases, the determined
drift-minus-heading-rate combinations) are means over the epochs of the smoothed states, and
their σ is the exact smoothed covariance of that mean (``kalman_stats.smoothed_mean``), which
counts the correlation of the smoothed states across epochs. Two-recorder runs also report the
residual clock states and the refined clock relation (``estimate.ins3d_clock``). Whether the
model fits the flight (variance factor, gated share, bias excursions) is ``Estimate.fit``,
from ``estimate.fit``, which also decides the inconsistency and model-mismatch warnings.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from estimate.evidence import (
    consistency,
    correlation,
    innovations_frame,
    separation,
    smoothed_residual_rms,
)
from estimate.fit import fit_warnings, judge_fit
from estimate.ins3d_clock import clock_sources
from estimate.ins3d_model import (
    ATT,
    BA,
    BG,
    COMPONENTS,
    FLIGHT_MEANS,
    HEADING,
    N_STATES,
    earth_rates,
)
from estimate.kalman import KalmanRun, KalmanSetup
from estimate.kalman_stats import smoothed_mean
from estimate.names import Derived, Model, Source
from estimate.options import SmootherOptions
from estimate.parallel import meanwhile
from estimate.result import (
    Confound,
    Estimate,
    EstimateWarning,
    EstimateWarningKind,
    SourceEstimate,
    VerticalModel,
)

if TYPE_CHECKING:
    from estimate.ins3d import Inputs3d

#: |ρ| at or above which two quantities are reported as confounded
CONFOUND_RHO = 0.8
#: observability ratio (posterior/prior σ) above which a source is reported as weakly observed
WEAK_OBSERVABILITY = 0.8

_NAV_NAMES = ("gyro_drift_n_radps", "gyro_drift_e_radps", "accel_bias_n_mps2", "accel_bias_e_mps2")

_CONFOUNDS: tuple[tuple[str, str, str], ...] = (
    (
        "tilt_n",
        "accel_bias_e",
        "a north tilt φ_N and an east accelerometer bias make the same east velocity error "
        "(−g·φ_N and b_E); only heading changes, which rotate the body-fixed bias relative to "
        "the navigation frame, separate them",
    ),
    (
        "tilt_e",
        "accel_bias_n",
        "an east tilt φ_E and a north accelerometer bias make the same north velocity error "
        "(g·φ_E and b_N); only heading changes separate them",
    ),
    (
        "gyro_drift_e",
        "heading",
        "a heading error ψ turns the horizontal Earth rate Ω·cos L (plus the transport rate "
        "v_E/R) into an apparent east-axis rate; on a straight flight the data determine only "
        "the difference gyro_drift_e_minus_heading_rate",
    ),
    (
        "gyro_drift_n",
        "heading",
        "the transport rate v_N/R turns a heading error ψ into an apparent north-axis rate; on "
        "a straight flight the data determine only gyro_drift_n_minus_heading_rate",
    ),
)


def _states_frame(inp: Inputs3d, run: KalmanRun) -> pd.DataFrame:
    x, P = run.x_smooth, run.P_smooth
    data: dict[str, np.ndarray] = {"t_gps_s": inp.t_gps_ns.astype(np.float64) / 1e9}
    for j, name in enumerate(run.state_names):
        data[name] = x[:, j]
        data[f"sigma_{name}"] = np.sqrt(P[:, j, j])
    C = inp.C_nb
    for blk, names in ((BG, _NAV_NAMES[0:2]), (BA, _NAV_NAMES[2:4])):
        val = np.einsum("nij,nj->ni", C, x[:, blk])
        cov = C @ P[:, blk, blk] @ np.swapaxes(C, 1, 2)
        for a, name in enumerate(names):
            data[name] = val[:, a]
            data[f"sigma_{name}"] = np.sqrt(cov[:, a, a])
    return pd.DataFrame(data)


def mean_rows(inp: Inputs3d, lo: int = 0, hi: int | None = None) -> np.ndarray:
    """A (hi − lo, q, k) of the flight-mean quantities :data:`~estimate.ins3d_model.FLIGHT_MEANS`
    (body, nav, determined) at epochs ``lo:hi`` (default all)."""
    s = slice(lo, inp.t_s.size if hi is None else hi)
    C, lat, h, vel = inp.C_nb[s], inp.lat_rad[s], inp.h_m[s], inp.vel_ned_mps[s]
    A = np.zeros((C.shape[0], len(FLIGHT_MEANS), inp.n_states))
    for a in range(3):
        A[:, a, BG.start + a] = 1.0
        A[:, 3 + a, BA.start + a] = 1.0
    A[:, 6, BG] = C[:, 0]
    A[:, 7, BG] = C[:, 1]
    A[:, 8, BA] = C[:, 0]
    A[:, 9, BA] = C[:, 1]
    w_ie, w_en = earth_rates(lat, h, vel)
    w_in = w_ie + w_en
    # φ̇_N ∋ −(b_N + ω_E ψ), φ̇_E ∋ −(b_E − ω_N ψ): the combinations the data determine
    A[:, 10, BG] = C[:, 0]
    A[:, 10, HEADING] = w_in[:, 1]
    A[:, 11, BG] = C[:, 1]
    A[:, 11, HEADING] = -w_in[:, 0]
    return A


def heading_rate_coefficients(inp: Inputs3d) -> np.ndarray:
    """(n, 2): the rates a unit heading error induces on the N and E axes, (−ω_E, ω_N) [rad/s]."""
    w_ie, w_en = earth_rates(inp.lat_rad, inp.h_m, inp.vel_ned_mps)
    w = w_ie + w_en
    return np.stack([-w[:, 1], w[:, 0]], -1)


def pack_estimate(
    inp: Inputs3d,
    setup: KalmanSetup,
    run: KalmanRun,
    options: SmootherOptions,
    vertical: VerticalModel | None = None,
) -> Estimate:
    """The full Estimate of one ``3d`` run (see ``estimate/result.py`` for each field);
    ``vertical``: the vertical-channel model used (``estimate.vertical``)."""
    T = float(inp.t_s[-1])
    warnings = list(inp.warnings)
    # summed by a streamed run on its way back, else here
    y, cov = run.flight_mean or smoothed_mean(run, setup.Phi, mean_rows(inp))
    sig = np.sqrt(np.diag(cov))
    bg0 = math.sqrt(
        options.gyro_bias_sigma0_radps**2 + options.gyro_bias_rw_radps_per_sqrt_s**2 * T / 3
    )
    ba0 = math.sqrt(
        options.accel_bias_sigma0_mps2**2 + options.accel_bias_rw_mps2_per_sqrt_s**2 * T / 3
    )
    w_h = np.abs(heading_rate_coefficients(inp)).mean(axis=0)
    prior = [bg0] * 3 + [ba0] * 3 + [bg0] * 2 + [ba0] * 2
    prior += [math.hypot(bg0, w_h[0] * options.heading_sigma0_rad)]
    prior += [math.hypot(bg0, w_h[1] * options.heading_sigma0_rad)]
    sources: dict[str, SourceEstimate] = {}
    derived: dict[str, SourceEstimate] = {}
    name: str
    for q, name in enumerate(FLIGHT_MEANS):
        unit = "rad/s" if name.startswith("gyro") else "m/s2"
        obs = float(sig[q] / prior[q])
        if isinstance(name, Derived):
            axis = name[11]
            desc = (
                f"flight mean of the {axis.upper()}-axis gyro drift minus the rate a heading "
                "error induces through the Earth and transport rates; determined even when "
                "the drift itself is confounded with heading"
            )
            derived[name] = SourceEstimate(name, float(y[q]), float(sig[q]), unit, obs, desc)
        else:
            frame = "body" if name[-1] in "xyz" else "navigation-frame (C_nb · body)"
            desc = f"flight mean of the smoothed {frame} {name.replace('_', ' ')}"
            sources[name] = SourceEstimate(name, float(y[q]), float(sig[q]), unit, obs, desc)
    x_end, P_end = run.x_smooth[-1], run.P_smooth[-1]
    for name, j, s0 in (
        (Source.TILT_N_FINAL, ATT.start, options.tilt_sigma0_rad),
        (Source.TILT_E_FINAL, ATT.start + 1, options.tilt_sigma0_rad),
        (Source.HEADING_ERROR_FINAL, HEADING, options.heading_sigma0_rad),
    ):
        s = math.sqrt(P_end[j, j])
        desc = f"attitude error φ at the last epoch ({name.split('_')[0]} axis)"
        sources[name] = SourceEstimate(name, float(x_end[j]), s, "rad", s / s0, desc)
    if inp.clock is not None:
        c_src, c_der, c_warn = clock_sources(inp.clock, x_end, P_end, N_STATES)
        sources |= c_src
        derived |= c_der
        warnings += c_warn

    # correlations at the end, in the navigation frame
    Cend = inp.C_nb[-1]
    Tm = np.zeros((7, P_end.shape[0]))
    Tm[0:3, ATT] = np.eye(3)
    Tm[3:5, BG] = Cend[0:2]
    Tm[5:7, BA] = Cend[0:2]
    P_nav = Tm @ P_end @ Tm.T
    idx = {"tilt_n": 0, "tilt_e": 1, "heading": 2, "gyro_drift_n": 3, "gyro_drift_e": 4}
    idx |= {"accel_bias_n": 5, "accel_bias_e": 6}
    correlations: dict[str, float] = {}
    confounds: list[Confound] = []
    for a, b, why in _CONFOUNDS:
        rho = correlation(P_nav, idx[a], idx[b])
        correlations[f"{a}~{b}"] = rho
        if abs(rho) >= CONFOUND_RHO:
            confounds.append(Confound(a, b, rho, why))
            warnings.append(
                EstimateWarning(
                    EstimateWarningKind.CONFOUNDED,
                    f"{a} and {b} are confounded (ρ = {rho:+.3f})",
                )
            )

    t_s = inp.t_gps_ns.astype(np.float64) / 1e9
    # the fit tests (~0.1 s at 3 h, NumPy over the epochs) in a second thread while the
    # tables are made
    with meanwhile(lambda: judge_fit(run, setup, inp.t_s, COMPONENTS, options)) as fit_result:
        states = _states_frame(inp, run)
        innovations = innovations_frame(t_s, run, COMPONENTS)
        separated = separation(run, {n: j for j, n in enumerate(run.state_names)})
        resid = smoothed_residual_rms(
            inp.z, setup.H, run.x_smooth, {"pos_m": (0, 1, 2), "vel_mps": (3, 4, 5)}
        )
        cons = consistency(run, options.gate_sigma)
        if cons.outliers_rejected:
            warnings.append(
                EstimateWarning(
                    EstimateWarningKind.OUTLIERS,
                    f"{cons.outliers_rejected} measurement components rejected by the "
                    f"{options.gate_sigma:g}σ innovation gate",
                )
            )
        # inconsistency and model mismatch from the fit statistics (estimate.fit), not from the
        # χ² band of the mean NIS (±1 % over 10⁴ updates: it trips on any small unmodelled effect)
        fit = fit_result()
    warnings += fit_warnings(fit)
    observability = {name: src.observability for name, src in sources.items()}
    observability |= {name: src.observability for name, src in derived.items()}
    for name, src in sources.items():
        if src.observability > WEAK_OBSERVABILITY:
            warnings.append(
                EstimateWarning(
                    EstimateWarningKind.WEAK_OBSERVABILITY,
                    f"{name}: posterior σ is {src.observability:.0%} of the prior; "
                    "the flight tells little about it",
                )
            )
    return Estimate(
        model=Model.THREE_D,
        t_gps_ns=inp.t_gps_ns,
        states=states,
        sources=sources,
        innovations=innovations,
        consistency=cons,
        separation=separated,
        observability=observability,
        correlations=correlations,
        confounds=tuple(confounds),
        derived=derived,
        residual_rms=resid,
        warnings=tuple(warnings),
        fit=fit,
        vertical=vertical,
    )
