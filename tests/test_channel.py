"""estimate.channel: the two-channel smoother on AlignedPairs synthesised from its own model.

The generator integrates the channel equations (as written in the channel_model docstring)
with a fine Euler-Maruyama scheme, independently of the Van Loan discretisation under test.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import scipy.linalg

from align.pair import AlignedPair, ClockRelation
from estimate.channel import estimate_channel
from estimate.channel_model import (
    IDX,
    N_STATES,
    STATE_NAMES,
    continuous_F,
    continuous_Q,
    discretise,
    van_loan,
)
from estimate.errors import EstimationError
from estimate.model import (
    FREE_INERTIAL,
    Gains,
    LoopParams,
    design_gains,
    schuler_rate,
    system_matrices,
)
from estimate.options import SmootherOptions
from estimate.result import EstimateWarningKind
from navbase.earth import gravity_linear_free_air_mps2, radii_plus_height_m
from navbase.units import DEG_TO_RAD, NS_PER_S

LAT = 50.0 * DEG_TO_RAD
H_M = 3000.0
T0_NS = 1_400_000_000 * NS_PER_S
OPT = SmootherOptions()


def _truth(
    rng: np.random.Generator, runs: int, duration_s: float, sub_hz: int, opt: SmootherOptions,
    gains: Gains = FREE_INERTIAL, corrector: tuple[float, float] = (0.5, 0.05),
):  # fmt: skip
    """Truth states at 1 Hz epochs (runs, n, 10): prior draw, then Euler-Maruyama at ``sub_hz``.

    With ``gains`` the INS is corrected every second from a receiver whose position and
    velocity errors (1σ ``corrector``, independent of the test reference) are held over the
    second, through the paper's K1, K2, K3.
    """
    K1, K2, K3 = gains.as_tuple()
    R_n, R_e = radii_plus_height_m(LAT, H_M)
    g = gravity_linear_free_air_mps2(LAT, H_M)
    sd = np.zeros(N_STATES)
    sd[[IDX["dpos_n_m"], IDX["dpos_e_m"]]] = 3.0
    sd[[IDX["dvel_n_mps"], IDX["dvel_e_mps"]]] = 0.05
    sd[[IDX["tilt_n_rad"], IDX["tilt_e_rad"]]] = opt.tilt_sigma0_rad
    sd[[IDX["gyro_drift_n_radps"], IDX["gyro_drift_e_radps"]]] = opt.gyro_bias_sigma0_radps
    sd[[IDX["accel_bias_n_mps2"], IDX["accel_bias_e_mps2"]]] = opt.accel_bias_sigma0_mps2
    x = rng.normal(0.0, 1.0, (runs, N_STATES)) * sd
    q = np.zeros(N_STATES)  # noise σ per √s on each state
    q[[1, 6]] = opt.velocity_random_walk_mps_per_sqrt_s
    q[[2, 7]] = opt.angle_random_walk_rad_per_sqrt_s
    q[[3, 8]] = opt.gyro_bias_rw_radps_per_sqrt_s
    q[[4, 9]] = opt.accel_bias_rw_mps2_per_sqrt_s
    h = 1.0 / sub_hz
    n = int(duration_s) + 1
    out = np.empty((runs, n, N_STATES))
    out[:, 0] = x
    for i in range(1, n):
        cs_n, cs_e = rng.normal(0.0, corrector[0], (2, runs))  # the corrector's errors
        cv_n, cv_e = rng.normal(0.0, corrector[1], (2, runs))
        for _ in range(sub_hz):
            sn, vn, fe, ee, bn, se, ve, fn, en, be = x.T
            zero = np.zeros_like(sn)
            dx = np.stack([
                vn - K3 * sn + K3 * cs_n,
                -K1 * vn + g * fe + bn + K1 * cv_n,
                -(1 / R_n - K2) * vn - ee - K2 * cv_n,
                zero, zero,
                ve - K3 * se + K3 * cs_e,
                -K1 * ve - g * fn + be + K1 * cv_e,
                (1 / R_e - K2) * ve - en + K2 * cv_e,
                zero, zero,
            ], axis=1)  # fmt: skip
            x = x + h * dx + rng.standard_normal((runs, N_STATES)) * (q * math.sqrt(h))
        out[:, i] = x
    return out


def _pair(truth: np.ndarray, rng: np.random.Generator, s_pos: float, s_vel: float) -> AlignedPair:
    n = truth.shape[0]
    t_ns = T0_NS + np.arange(n, dtype=np.int64) * NS_PER_S
    dpos = np.zeros((n, 3))
    dvel = np.zeros((n, 3))
    dpos[:, 0] = truth[:, IDX["dpos_n_m"]] + rng.normal(0, s_pos, n)
    dpos[:, 1] = truth[:, IDX["dpos_e_m"]] + rng.normal(0, s_pos, n)
    dvel[:, 0] = truth[:, IDX["dvel_n_mps"]] + rng.normal(0, s_vel, n)
    dvel[:, 1] = truth[:, IDX["dvel_e_mps"]] + rng.normal(0, s_vel, n)
    llh = np.tile([LAT, 0.1, H_M], (n, 1))
    vel = np.tile([200.0, 0.0, 0.0], (n, 1))
    clock = ClockRelation(0.0, 0.0, 0.0, 0.0, int(t_ns[n // 2]), "shared_clock")
    return AlignedPair(
        t_gps_ns=t_ns, valid=np.ones(n, bool), ins_llh=llh, ref_llh=llh.copy(),
        ins_vel_ned_mps=vel, ref_vel_ned_mps=vel.copy(), dpos_ned_m=dpos, dvel_ned_mps=dvel,
        sigma_pos_ned_m=np.full((n, 3), s_pos), sigma_vel_ned_mps=np.full((n, 3), s_vel),
        C_nb=None, fsp_b_mps2=None, rate_b_radps=None, clock=clock,
        lever_arm_b_m=np.zeros(3), ins_full=pd.DataFrame(),
    )  # fmt: skip


def test_channel_blocks_match_the_paper_loop() -> None:
    """North: α = −φ_E, ω_dr = ε_E; east: α = φ_N, ω_dr = −ε_N (the paper's F in each block)."""
    gains = design_gains(0.3 * schuler_rate())
    R, g = 6_370_000.0, 9.81
    F = continuous_F(R, R, g, gains)
    Fp, Gp = system_matrices(gains, LoopParams(R_m=R, g_mps2=g))
    for base, tilt_sign, drift_sign in ((0, -1.0, 1.0), (5, 1.0, -1.0)):
        # paper state [δV, α, δS, ω_dr, Δa] = T · channel block [δS, δV, φ, ε, b]
        T = np.zeros((5, 5))
        T[0, 1], T[1, 2], T[2, 0], T[3, 3], T[4, 4] = 1.0, tilt_sign, 1.0, drift_sign, 1.0
        Fpaper = np.zeros((5, 5))
        Fpaper[:3, :3] = Fp
        Fpaper[:3, 3] = Gp[:, 0]
        Fpaper[:3, 4] = Gp[:, 1]
        block = F[base : base + 5, base : base + 5]
        np.testing.assert_allclose(T @ block @ np.linalg.inv(T), Fpaper, rtol=1e-12, atol=1e-20)
    assert not F[0:5, 5:].any() and not F[5:, 0:5].any()  # no coupling between channels


def test_van_loan_matches_numerical_integral() -> None:
    F = continuous_F(
        *radii_plus_height_m(LAT, H_M), gravity_linear_free_air_mps2(LAT, H_M), design_gains(1e-3)
    )
    Qc = continuous_Q(1e-4, 1e-5, 1e-9, 1e-6)
    dt = 2.0
    Phi, Qd = van_loan(F, Qc, dt)
    np.testing.assert_allclose(Phi, scipy.linalg.expm(F * dt), rtol=1e-12, atol=1e-15)
    s = np.linspace(0.0, dt, 2001)
    E = np.array([scipy.linalg.expm(F * si) for si in s])
    integrand = E @ Qc @ np.swapaxes(E, 1, 2)
    Q_num = np.trapezoid(integrand, s, axis=0)
    np.testing.assert_allclose(Qd, Q_num, rtol=1e-5, atol=1e-12 * np.abs(Qd).max())


def test_discretise_rejects_non_increasing_times() -> None:
    F = continuous_F(6.37e6, 6.37e6, 9.81, design_gains(1e-3))
    with pytest.raises(EstimationError, match="not strictly increasing at epoch 2"):
        discretise(F, np.zeros((10, 10)), np.array([0.0, 1.0, 1.0, 2.0]))


@pytest.fixture(scope="module")
def runs() -> list[tuple[np.ndarray, object]]:
    rng = np.random.default_rng(1000)
    truths = _truth(rng, 10, 1200.0, 20, OPT)
    return [(truth, estimate_channel(_pair(truth, rng, 0.5, 0.05), OPT)) for truth in truths]


def _normed_errors(runs) -> np.ndarray:
    """|estimate − truth| / σ of the six sources of every run."""
    normed = []
    for truth, est in runs:
        for name, state in (
            ("gyro_drift_n", "gyro_drift_n_radps"), ("gyro_drift_e", "gyro_drift_e_radps"),
            ("accel_bias_n", "accel_bias_n_mps2"), ("accel_bias_e", "accel_bias_e_mps2"),
        ):  # fmt: skip
            src = est.sources[name]
            normed.append((src.value - truth[:, IDX[state]].mean()) / src.sigma)
        for name, state in (("tilt_n_final", "tilt_n_rad"), ("tilt_e_final", "tilt_e_rad")):
            src = est.sources[name]
            normed.append((src.value - truth[-1, IDX[state]]) / src.sigma)
    return np.abs(np.array(normed))


def test_sources_within_3_sigma_of_truth(runs) -> None:
    """Each estimate within 4σ, at most 2 of the 60 beyond 3σ (0.27 % each), RMS of err/σ ≈ 1."""
    e = _normed_errors(runs)
    assert e.max() < 4.0, e.max()
    assert (e > 3.0).sum() <= 2, np.sort(e)[-3:]
    assert 0.7 < math.sqrt(np.mean(e**2)) < 1.3, math.sqrt(np.mean(e**2))


def test_nees_consistent_over_seeds(runs) -> None:
    """Smoothed NEES of the full 10-state at three epochs, over 10 seeds: χ²(300)/30 band."""
    from scipy.stats import chi2

    nees = []
    for truth, est in runs:
        for i in (0, 600, truth.shape[0] - 1):
            x = est.states.loc[i, list(STATE_NAMES)].to_numpy(float)
            sig = est.states.loc[i, [f"sigma_{s}" for s in STATE_NAMES]].to_numpy(float)
            nees.append(float(np.sum(((x - truth[i]) / sig) ** 2)))  # diagonal: conservative
    mean = float(np.mean(nees))
    lo, hi = chi2.ppf([0.005, 0.995], len(nees) * N_STATES) / len(nees)
    # the diagonal NEES ignores correlations, so it is not exactly χ²; its mean still is k
    assert lo * 0.8 < mean < hi * 1.2, mean


def test_estimate_fields_filled(runs) -> None:
    _, est = runs[0]
    assert est.model == "channel"
    assert {"t_gps_s", "tilt_n_rad", "sigma_tilt_n_rad", "gyro_drift_e_radps"} <= set(est.states)
    assert {"innov_dpos_n_m", "nu_dvel_e_mps"} <= set(est.innovations)
    assert est.consistency.verdict == "consistent", est.consistency
    assert est.consistency.n_updates == len(est.t_gps_ns) - 1
    # tilt and accelerometer bias: the paper's inseparable pair on one straight leg
    assert abs(est.correlations["tilt_e~accel_bias_n"]) > 0.9
    assert any(c.a == "tilt_e" and c.b == "accel_bias_n" for c in est.confounds)
    # northbound at 50° N: a heading error looks like an E-axis (Earth rate) and an N-axis
    # (transport rate, 200 m/s) drift; both structural, with the 3-D model's signs
    heading = {c.a: c for c in est.confounds if c.b == "heading_error"}
    assert heading["gyro_drift_e"].correlation == 1.0
    assert heading["gyro_drift_n"].correlation == 1.0
    assert "0.0169 °/h" in heading["gyro_drift_e"].explanation  # Ω cos 50° · 0.1°
    assert any(w.kind == EstimateWarningKind.MODEL_MISMATCH for w in est.warnings)
    assert est.observability["gyro_drift_e"] < 0.5  # drift is observable over 20 min
    res = est.residual_rms
    assert res["pos_noise_m"] == pytest.approx(0.5 * math.sqrt(2))
    assert res["pos_smoothed_m"] < 1.05 * res["pos_noise_m"]  # only measurement noise left
    # the constant-parameter fit cannot follow the random walks: a little above the noise
    assert res["pos_noise_m"] < res["pos_m"] < 2.0 * res["pos_noise_m"]
    assert set(est.separation) == set(STATE_NAMES)


def test_corrected_loop_with_gains() -> None:
    """An INS corrected with designed gains (ω0 = ω_s): the smoother with the same gains is
    consistent and finds the sources; the free-inertial model on the same data is not."""
    gains = design_gains(schuler_rate(LoopParams(R_m=radii_plus_height_m(LAT, H_M)[0])))
    rng = np.random.default_rng(77)
    truths = _truth(rng, 4, 1200.0, 10, OPT, gains=gains)
    pairs = [_pair(truth, rng, 0.5, 0.05) for truth in truths]
    runs = [
        (truth, estimate_channel(p, OPT, gains)) for truth, p in zip(truths, pairs, strict=True)
    ]
    e = _normed_errors(runs)
    assert e.max() < 4.0 and (e > 3.0).sum() <= 1, np.sort(e)[-3:]
    # pooled NIS per component within 5 %: the held (not white) corrector errors are modelled
    # as white noise of the same low-frequency PSD, which is what a 95 % band would resolve
    nis = [est.consistency.nis_mean / est.consistency.dof for _, est in runs]
    assert float(np.mean(nis)) == pytest.approx(1.0, abs=0.05), nis
    wrong = estimate_channel(pairs[0], OPT)  # the free-inertial model misses the corrections
    assert wrong.consistency.verdict == "optimistic"
    assert wrong.consistency.outliers_rejected > 100


def test_missing_and_invalid_epochs_are_skipped() -> None:
    rng = np.random.default_rng(5)
    truth = _truth(rng, 1, 300.0, 10, OPT)[0]
    pair = _pair(truth, rng, 0.5, 0.05)
    pair.valid[100:150] = False
    pair.dvel_ned_mps[:, :] = np.nan  # a reference without velocity
    est = estimate_channel(pair, OPT)
    assert est.innovations["innov_dpos_n_m"].iloc[100:150].isna().all()
    assert est.innovations["innov_dvel_n_mps"].isna().all()
    assert len(est.states) == len(pair)


def test_too_few_epochs_is_an_estimation_error() -> None:
    rng = np.random.default_rng(6)
    pair = _pair(_truth(rng, 1, 5.0, 2, OPT)[0], rng, 0.5, 0.05)
    pair.valid[1:] = False
    with pytest.raises(EstimationError, match="≥ 2 usable position epochs"):
        estimate_channel(pair, OPT)
