"""The ``channel`` smoother: the seed paper's method, one single-channel model per horizontal axis.

:func:`estimate_channel` fits the model of :mod:`estimate.channel_model` (north: δS_N, δV_N,
φ_E, ε_E, b_N; east: δS_E, δV_E, φ_N, ε_N, b_E) to the INS − reference differences of an
:class:`~align.pair.AlignedPair` with the Kalman filter + RTS smoother of
:mod:`estimate.kalman`, and fills an :class:`~estimate.result.Estimate` with the same source
names and sign conventions as the 3-D model. It is the paper's method shown beside the 3-D
model's headline numbers: it neglects Earth rate and the coupling between channels, so on a
real flight it leaves a model-mismatch residual (reported) and biases the drifts (MODEL.md §5).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from align import AlignedPair
from estimate.channel_model import (
    BIAS,
    COMPONENT_STATE,
    COMPONENTS,
    DRIFT,
    EAST,
    IDX,
    N_STATES,
    NORTH,
    PHI,
    STATE_NAMES,
    StepTransitions,
    continuous_F,
    continuous_Q,
    fit_constants,
    reference_noise_Q,
    step_transitions,
)
from estimate.errors import EstimationError
from estimate.evidence import (
    consistency,
    correlation,
    innovations_frame,
    separation,
    smoothed_residual_rms,
)
from estimate.fit import fit_warnings, judge_fit
from estimate.kalman import KalmanRun, KalmanSetup, filter_smooth
from estimate.kalman_stats import smoothed_mean
from estimate.loop import FREE_INERTIAL, Gains
from estimate.names import Model, Source
from estimate.options import SmootherOptions
from estimate.result import (
    Confound,
    Estimate,
    EstimateWarning,
    EstimateWarningKind,
    SourceEstimate,
)
from navbase.earth import gravity_linear_free_air_mps2, radii_plus_height_m
from navbase.units import RAD_PER_S_TO_DEG_PER_H, WGS84_OMEGA_IE_RADPS

#: |ρ| at or above which two estimates are reported as confounded (as the 3-D model)
CONFOUND_RHO = 0.8
#: posterior/prior σ above which a source is reported as weakly observed (as the 3-D model)
WEAK_OBSERVABILITY = 0.8
#: a heading-induced apparent drift above this fraction of the drift prior is a confound
HEADING_CONFOUND_FRACTION = 0.1
#: velocity prior when neither the options nor the log give one [m/s]
DEFAULT_VEL_SIGMA0_MPS = 0.1

#: Estimate source name -> (state, description)
_MEAN_SOURCES = {
    Source.GYRO_DRIFT_N: ("gyro_drift_n_radps", "rad/s"),
    Source.GYRO_DRIFT_E: ("gyro_drift_e_radps", "rad/s"),
    Source.ACCEL_BIAS_N: ("accel_bias_n_mps2", "m/s2"),
    Source.ACCEL_BIAS_E: ("accel_bias_e_mps2", "m/s2"),
}
#: pairs whose correlation is reported: the tilt/accelerometer-bias pair of each channel
#: (δV' = ±g φ + b: inseparable on a straight leg) and each tilt with its drift
_PAIRS = (
    ("tilt_e", "accel_bias_n"),
    ("tilt_n", "accel_bias_e"),
    ("gyro_drift_e", "tilt_e"),
    ("gyro_drift_n", "tilt_n"),
)


def _radii_plus_height_m(lat_rad: float, h_m: float) -> tuple[float, float]:
    """(R_M + h, R_N + h) [m] at one latitude [rad] and height [m], as Python floats."""
    r_m, r_n = radii_plus_height_m(np.array(lat_rad), np.array(h_m))
    return float(r_m), float(r_n)


def _measurements(
    pair: AlignedPair, options: SmootherOptions
) -> tuple[np.ndarray, np.ndarray, int]:
    """z (n, 4) and R (n, 4) in COMPONENTS order; NaN where missing. Also the count of
    components dropped for a missing or non-positive stated accuracy."""
    n = len(pair)
    z = np.full((n, 4), np.nan)
    sig = np.full((n, 4), np.nan)
    z[:, 0:2] = pair.dpos_ned_m[:, 0:2]
    sig[:, 0:2] = pair.sigma_pos_ned_m[:, 0:2]
    if options.use_velocity:
        z[:, 2:4] = pair.dvel_ned_mps[:, 0:2]
        sig[:, 2:4] = pair.sigma_vel_ned_mps[:, 0:2]
    z[~np.asarray(pair.valid, dtype=bool)] = np.nan
    bad_sigma = np.isfinite(z) & ~(np.isfinite(sig) & (sig > 0.0))
    z[bad_sigma] = np.nan
    return z, sig**2, int(bad_sigma.sum())


def _prior(
    z: np.ndarray, R: np.ndarray, t_s: np.ndarray, options: SmootherOptions
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x0 (10,), P0 (10, 10) and z with the measurements used for the prior removed.

    Position (and velocity) errors start from their first measurement with its stated
    variance (or the options' σ); that measurement is then not used a second time.
    """
    x0 = np.zeros(N_STATES)
    p0 = np.zeros(N_STATES)
    z = z.copy()
    vel_sigma0 = options.vel_sigma0_mps
    for j, state in enumerate(COMPONENT_STATE):
        is_pos = j < 2
        finite = np.flatnonzero(np.isfinite(z[:, j]))
        given = options.pos_sigma0_m if is_pos else vel_sigma0
        if finite.size == 0:
            p0[state] = (given if given is not None else DEFAULT_VEL_SIGMA0_MPS) ** 2
            continue
        i0 = int(finite[0])
        x0[state] = z[i0, j]
        var = R[i0, j] if given is None else given**2
        if is_pos and i0 > 0:  # the first fix comes late: allow for the velocity error meanwhile
            v0 = vel_sigma0 if vel_sigma0 is not None else DEFAULT_VEL_SIGMA0_MPS
            var += (v0 * (t_s[i0] - t_s[0])) ** 2
        p0[state] = var
        z[i0, j] = np.nan
    for base in (NORTH, EAST):
        p0[base + PHI] = options.tilt_sigma0_rad**2
        p0[base + DRIFT] = options.gyro_bias_sigma0_radps**2
        p0[base + BIAS] = options.accel_bias_sigma0_mps2**2
    return x0, np.diag(p0), z


def estimate_channel(
    pair: AlignedPair, options: SmootherOptions, gains: Gains = FREE_INERTIAL
) -> Estimate:
    """Fit the two single-channel models to ``pair`` (free inertial unless ``gains`` given).

    Raises :class:`EstimationError` when the pair has fewer than two usable position epochs
    or its epoch times are not strictly increasing.
    """
    n = len(pair)
    t_s = pair.t_s
    z, R, n_bad_sigma = _measurements(pair, options)
    if n < 2 or np.isfinite(z[:, 0]).sum() < 2:
        raise EstimationError(f"channel model needs ≥ 2 usable position epochs, got {n} epochs")
    ok = np.asarray(pair.valid, dtype=bool) & np.all(np.isfinite(pair.ins_llh), axis=1)
    llh = pair.ins_llh[ok] if ok.any() else pair.ins_llh
    lat, h = float(np.mean(llh[:, 0])), float(np.mean(llh[:, 2]))
    R_north, R_east = _radii_plus_height_m(lat, h)
    g = float(gravity_linear_free_air_mps2(np.array(lat), np.array(h)))

    F = continuous_F(R_north, R_east, g, gains)
    Qc = continuous_Q(
        options.velocity_random_walk_mps_per_sqrt_s,
        options.angle_random_walk_rad_per_sqrt_s,
        options.gyro_bias_rw_radps_per_sqrt_s,
        options.accel_bias_rw_mps2_per_sqrt_s,
    )
    if gains != FREE_INERTIAL:
        dt_med = float(np.median(np.diff(t_s)))
        s_v = float(np.nanmedian(np.sqrt(R[:, 2:4]))) if np.isfinite(z[:, 2:4]).any() else 0.0
        s_p = float(np.nanmedian(np.sqrt(R[:, 0:2])))
        Qc = Qc + reference_noise_Q(gains, s_v, s_p, dt_med)
    steps = step_transitions(F, Qc, t_s)
    x0, P0, z_used = _prior(z, R, t_s, options)
    H = np.zeros((n, 4, N_STATES))
    for j, state in enumerate(COMPONENT_STATE):
        H[:, j, state] = 1.0
    A = _mean_rows()
    if options.kalman_engine == "compiled":  # streamed: Φ, Q_d made per chunk from the steps
        empty = np.zeros((0, N_STATES, N_STATES))  # (copies of a few distinct steps' Φ, Q_d:
        setup = KalmanSetup(STATE_NAMES, x0, P0, empty, empty, z_used, H,  # made again, not kept)
                            np.nan_to_num(R, nan=1.0), options.gate_sigma,
                            transitions=steps.make, keep_transitions=False)  # fmt: skip

        def rows(lo: int, hi: int) -> np.ndarray:
            return np.broadcast_to(A, (hi - lo, *A.shape))

        run = filter_smooth(setup, options.kalman_engine, keep_filtered=False, mean_rows=rows)
    else:
        Phi, Qd = steps.make(0, n)
        setup = KalmanSetup(STATE_NAMES, x0, P0, Phi, Qd, z_used, H, np.nan_to_num(R, nan=1.0),
                            options.gate_sigma)  # fmt: skip
        run = filter_smooth(setup, options.kalman_engine, keep_filtered=False, mean_rows=A)
    residual = _residuals(steps, setup, run, z, R, H)
    return _pack(pair, options, gains, setup, run, residual, lat, h, n_bad_sigma, A)


def _mean_rows() -> np.ndarray:
    """A (q, k): the states whose flight means are the sources (``_MEAN_SOURCES``)."""
    A = np.zeros((len(_MEAN_SOURCES), N_STATES))
    for q, (state, _unit) in enumerate(_MEAN_SOURCES.values()):
        A[q, IDX[state]] = 1.0
    return A


def _residuals(
    steps: StepTransitions,
    setup: KalmanSetup,
    run: KalmanRun,
    z: np.ndarray,
    R: np.ndarray,
    H: np.ndarray,
) -> dict[str, float]:
    """RMS residuals [m, m/s]: of the constant-parameter fit (``pos_m`` … : model mismatch plus
    reference noise), of the smoother (``*_smoothed``), and the reference noise alone."""
    Rf = np.nan_to_num(R, nan=1.0)
    fit = fit_constants(steps, z, Rf, H, np.sqrt(np.diag(setup.P0)))
    zero = np.zeros_like(run.x_smooth)
    groups = {"pos_m": (0, 1), "vel_mps": (2, 3), "pos_n_m": (0,), "pos_e_m": (1,)}
    out = smoothed_residual_rms(fit.residual, H, zero, groups)
    smoothed = smoothed_residual_rms(z, H, run.x_smooth, {"pos_m": (0, 1), "vel_mps": (2, 3)})
    out["pos_smoothed_m"], out["vel_smoothed_mps"] = smoothed["pos_m"], smoothed["vel_mps"]
    both = np.isfinite(z[:, 0]) & np.isfinite(z[:, 1])
    out["pos_noise_m"] = (
        float(np.sqrt(np.mean(R[both, 0] + R[both, 1]))) if both.any() else math.nan
    )
    return out


def _pack(
    pair: AlignedPair, options: SmootherOptions, gains: Gains, setup: KalmanSetup,
    run: KalmanRun, residual: dict[str, float], lat: float, h: float, n_bad_sigma: int,
    A: np.ndarray,
) -> Estimate:  # fmt: skip
    t_s = pair.t_s
    T = float(t_s[-1] - t_s[0])
    t_gps_s = pair.t_gps_ns.astype(np.float64) / 1e9
    sig_s = np.sqrt(np.einsum("nkk->nk", run.P_smooth))
    data: dict[str, np.ndarray] = {"t_gps_s": t_gps_s}
    for j, name in enumerate(STATE_NAMES):
        data[name] = run.x_smooth[:, j]
        data[f"sigma_{name}"] = sig_s[:, j]
    states = pd.DataFrame(data)

    # flight means of the drifts and biases (rows A), with their exact smoothed σ (summed by a
    # streamed run on its way back)
    y, cov = run.flight_mean or smoothed_mean(run, setup.Phi, A)
    drift0 = math.hypot(options.gyro_bias_sigma0_radps,
                        options.gyro_bias_rw_radps_per_sqrt_s * math.sqrt(T / 3))  # fmt: skip
    bias0 = math.hypot(options.accel_bias_sigma0_mps2,
                       options.accel_bias_rw_mps2_per_sqrt_s * math.sqrt(T / 3))  # fmt: skip
    loop = "free inertial" if gains == FREE_INERTIAL else f"gains {gains.as_tuple()}"
    sources: dict[str, SourceEstimate] = {}
    for q, (name, (_state, unit)) in enumerate(_MEAN_SOURCES.items()):
        s = math.sqrt(cov[q, q])
        prior = drift0 if unit == "rad/s" else bias0
        desc = (
            f"flight mean of the navigation-frame {name.replace('_', ' ')} from the paper's "
            f"single-channel model ({loop}); biased by the neglected Earth rate and coupling"
        )
        sources[name] = SourceEstimate(name, float(y[q]), s, unit, s / prior, desc)
    for name, state in ((Source.TILT_N_FINAL, "tilt_n_rad"), (Source.TILT_E_FINAL, "tilt_e_rad")):
        j = IDX[state]
        s = float(sig_s[-1, j])
        desc = f"φ_{name[5]} at the last epoch (single-channel model)"
        sources[name] = SourceEstimate(
            name, float(run.x_smooth[-1, j]), s, "rad", s / options.tilt_sigma0_rad, desc
        )

    observability = {name: src.observability for name, src in sources.items()}
    sep = separation(run, {name: j for j, name in enumerate(STATE_NAMES)})
    idx = {
        "tilt_n": IDX["tilt_n_rad"], "tilt_e": IDX["tilt_e_rad"],
        "gyro_drift_n": IDX["gyro_drift_n_radps"], "gyro_drift_e": IDX["gyro_drift_e_radps"],
        "accel_bias_n": IDX["accel_bias_n_mps2"], "accel_bias_e": IDX["accel_bias_e_mps2"],
    }  # fmt: skip
    P_end = run.P_smooth[-1]
    correlations = {f"{a}~{b}": correlation(P_end, idx[a], idx[b]) for a, b in _PAIRS}

    warnings: list[EstimateWarning] = [
        EstimateWarning(
            EstimateWarningKind.MODEL_MISMATCH,
            "the channel model neglects Earth rate and the coupling between channels, so its "
            "drifts are biased on a real flight (MODEL.md §5); with constant parameters it "
            f"leaves {residual['pos_m']:.3g} m RMS horizontal position residual against "
            f"{residual['pos_noise_m']:.3g} m from the reference noise alone; use the 3-D "
            "model for headline numbers",
        )
    ]
    confounds: list[Confound] = []
    for a, b in _PAIRS[:2]:
        rho = correlations[f"{a}~{b}"]
        if abs(rho) >= CONFOUND_RHO:
            confounds.append(Confound(a, b, rho, (
                f"in one channel δV' = ±g·{a} + {b}: a constant tilt and an accelerometer bias "
                "act alike unless heading changes rotate the bias"
            )))  # fmt: skip
            warnings.append(EstimateWarning(
                EstimateWarningKind.CONFOUNDED, f"{a} and {b} are confounded (ρ = {rho:+.3f})"
            ))  # fmt: skip
    # a heading error ψ (not a state here) turns ω_in into apparent horizontal drifts: the
    # 3-D model has φ_N' ∋ −(ε_N + ω_E ψ), φ_E' ∋ −(ε_E − ω_N ψ), so what this model calls
    # ε_N is ε_N + ω_E ψ and ε_E is ε_E − ω_N ψ: structurally confounded (ρ = −sign(c))
    vel = pair.ins_vel_ned_mps[np.isfinite(pair.ins_vel_ned_mps).all(axis=1)]
    v_n, v_e = (float(vel[:, 0].mean()), float(vel[:, 1].mean())) if vel.size else (0.0, 0.0)
    R_north, R_east = _radii_plus_height_m(lat, h)
    w_n = WGS84_OMEGA_IE_RADPS * math.cos(lat) + v_e / R_east
    w_e = -v_n / R_north
    for axis, c in (("n", w_e), ("e", -w_n)):
        rate = abs(c) * options.heading_sigma0_rad
        if rate < HEADING_CONFOUND_FRACTION * options.gyro_bias_sigma0_radps:
            continue
        confounds.append(Confound(f"gyro_drift_{axis}", "heading_error", -math.copysign(1.0, c), (
            f"structural: the channel model has no heading state, so its {axis.upper()}-axis "
            f"drift is the drift plus ψ·({c:+.3e} rad/s) from Earth and transport rates: "
            f"{rate * RAD_PER_S_TO_DEG_PER_H:.4f} °/h for the heading prior "
            f"{math.degrees(options.heading_sigma0_rad):.2f}°"
        )))  # fmt: skip

    cons = consistency(run, options.gate_sigma)
    # inconsistency and mismatch from the fit statistics (estimate.fit), not the χ² band
    fit = judge_fit(run, setup, t_s - t_s[0], COMPONENTS, options)
    warnings += fit_warnings(fit)
    if run.n_rejected:
        warnings.append(EstimateWarning(
            EstimateWarningKind.OUTLIERS,
            f"{run.n_rejected} measurement components rejected by the {options.gate_sigma:g}σ gate",
        ))  # fmt: skip
    if n_bad_sigma:
        warnings.append(EstimateWarning(
            EstimateWarningKind.OTHER,
            f"{n_bad_sigma} measurement components dropped: no positive stated accuracy",
        ))  # fmt: skip
    for name, src in sources.items():
        if src.observability > WEAK_OBSERVABILITY:
            warnings.append(EstimateWarning(
                EstimateWarningKind.WEAK_OBSERVABILITY,
                f"{name}: posterior σ is {src.observability:.0%} of the prior",
            ))  # fmt: skip

    return Estimate(
        model=Model.CHANNEL,
        t_gps_ns=pair.t_gps_ns.copy(),
        states=states,
        sources=sources,
        innovations=innovations_frame(t_gps_s, run, COMPONENTS),
        consistency=cons,
        separation=sep,
        observability=observability,
        correlations=correlations,
        confounds=tuple(confounds),
        residual_rms=residual,
        warnings=tuple(warnings),
        fit=fit,
    )


__all__ = ["CONFOUND_RHO", "WEAK_OBSERVABILITY", "estimate_channel"]
