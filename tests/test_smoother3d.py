"""The ``3d`` smoother on SYNTHETIC LINEAR flights (``estimate.ins3d_synth.linear_pair``).

The truth here is made by propagating the same linear 16-state error model the smoother uses
(seeded initial errors drawn from the priors, seeded process and reference noise), so these
tests check the estimator's statistics and bookkeeping: errors within 3σ, NEES in its band,
confounds on a straight flight and their absence on a racetrack, gaps, outliers, covariance
definiteness over 4 hours. The physics is checked against the simulator in
``tests/test_smoother3d_sim.py``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest
from scipy.stats import chi2

from align.pair import AlignedPair
from estimate import EstimationError, SmootherOptions, estimate_3d, run
from estimate.ins3d import prepare_inputs, run_3d
from estimate.ins3d_model import earth_rates
from estimate.ins3d_synth import LinearFlight, linear_pair
from estimate.result import Estimate, EstimateWarningKind
from navbase.units import RAD_PER_S_TO_DEG_PER_H

TRUTH_COL = {
    "tilt_n_final": "tilt_n_rad",
    "tilt_e_final": "tilt_e_rad",
    "heading_error_final": "tilt_d_rad",
}


def truth_of(name: str, truth: pd.DataFrame, pair: AlignedPair) -> float:
    """Truth of a source or derived quantity (flight mean over the epochs, or final value)."""
    if name in TRUTH_COL:
        return float(truth[TRUTH_COL[name]].iloc[-1])
    if name.endswith("_minus_heading_rate"):
        w_ie, w_en = earth_rates(pair.ins_llh[:, 0], pair.ins_llh[:, 2], pair.ins_vel_ned_mps)
        w = w_ie + w_en
        psi = truth["tilt_d_rad"].to_numpy()
        if name.startswith("gyro_drift_n"):
            return float(np.mean(truth["gyro_drift_n_radps"].to_numpy() + w[:, 1] * psi))
        return float(np.mean(truth["gyro_drift_e_radps"].to_numpy() - w[:, 0] * psi))
    col = next(c for c in truth.columns if c.startswith(name + "_"))
    return float(truth[col].mean())


def z_scores(est: Estimate, fl: LinearFlight) -> dict[str, float]:
    out = {}
    for name, s in {**est.sources, **est.derived}.items():
        out[name] = (s.value - truth_of(name, fl.truth, fl.pair)) / s.sigma
    return out


@pytest.fixture(scope="module")
def straight() -> tuple[LinearFlight, Estimate]:
    fl = linear_pair("straight", duration_s=3600.0, rate_hz=5.0, seed=11)
    return fl, estimate_3d(fl.pair)


@pytest.fixture(scope="module")
def racetrack() -> tuple[LinearFlight, Estimate]:
    fl = linear_pair("racetrack", duration_s=2400.0, rate_hz=5.0, seed=12, leg_s=300.0)
    return fl, estimate_3d(fl.pair)


def test_straight_every_error_within_3_sigma(straight: tuple[LinearFlight, Estimate]) -> None:
    fl, est = straight
    z = z_scores(est, fl)
    assert set(z) >= {"gyro_bias_x", "accel_bias_e", "tilt_n_final", "heading_error_final"}
    bad = {k: round(v, 2) for k, v in z.items() if abs(v) > 3.0}
    assert not bad, bad
    assert est.consistency.verdict == "consistent", est.consistency


def test_straight_states_confounds_and_the_determined_combination(
    straight: tuple[LinearFlight, Estimate],
) -> None:
    _, est = straight
    pairs = {(c.a, c.b): c for c in est.confounds}
    for key in [
        ("tilt_n", "accel_bias_e"),
        ("tilt_e", "accel_bias_n"),
        ("gyro_drift_e", "heading"),
    ]:
        assert key in pairs, (key, est.correlations)
        assert abs(pairs[key].correlation) > 0.9
        assert pairs[key].explanation
    assert est.correlations["tilt_n~accel_bias_e"] > 0.99  # −g φ_N + b_E: same sign
    assert est.correlations["tilt_e~accel_bias_n"] < -0.99  # +g φ_E + b_N: opposite sign
    # the drift itself is pinned down only by the heading prior, the combination by the data
    drift = est.sources["gyro_drift_e"].sigma * RAD_PER_S_TO_DEG_PER_H
    comb = est.derived["gyro_drift_e_minus_heading_rate"].sigma * RAD_PER_S_TO_DEG_PER_H
    assert 0.006 < drift < 0.02, drift
    assert comb < 0.004 and comb < drift / 3, (comb, drift)
    kinds = {w.kind for w in est.warnings}
    assert EstimateWarningKind.CONFOUNDED in kinds


def test_racetrack_separates_tilt_bias_and_heading(
    racetrack: tuple[LinearFlight, Estimate],
) -> None:
    fl, est = racetrack
    z = z_scores(est, fl)
    bad = {k: round(v, 2) for k, v in z.items() if abs(v) > 3.0}
    assert not bad, bad
    assert not any(c.a == "gyro_drift_e" for c in est.confounds)
    assert abs(est.correlations["tilt_n~accel_bias_e"]) < 0.8
    assert est.sources["accel_bias_x"].observability < 0.1
    assert est.sources["heading_error_final"].observability < 0.1


def test_states_frame_and_innovations_are_complete(
    straight: tuple[LinearFlight, Estimate],
) -> None:
    fl, est = straight
    st = est.states
    n = len(fl.pair)
    assert len(st) == n and est.t_gps_ns.shape == (n,)
    for name in ("dpos_n_m", "dvel_d_mps", "tilt_d_rad", "gyro_bias_z_radps", "accel_bias_y_mps2"):
        assert name in st and f"sigma_{name}" in st
    for name in ("gyro_drift_n_radps", "gyro_drift_e_radps", "accel_bias_n_mps2"):
        assert f"sigma_{name}" in st
    assert np.all(np.isfinite(st.to_numpy()))
    np.testing.assert_allclose(st["t_gps_s"].to_numpy(), fl.pair.t_gps_ns / 1e9)
    inn = est.innovations
    assert {"innov_dpos_n_m", "nu_dvel_e_mps"} <= set(inn.columns)
    nu = inn["nu_dpos_e_m"].to_numpy()[1:]
    assert abs(np.std(nu) - 1.0) < 0.05
    assert 0.5 < est.residual_rms["pos_m"] < 1.5  # 0.5 m per axis reference noise
    assert set(est.separation) >= {"tilt_n_rad", "gyro_bias_x_radps"}
    assert est.observability["gyro_drift_e"] == est.sources["gyro_drift_e"].observability


def test_nees_over_20_seeds_is_in_its_band() -> None:
    """20 short racetracks (seeded); mean NEES of the final smoothed error-source states.

    The pair is generated by the third-order τ = 100 s loop and estimated with that loop given
    (``vertical="loop"``): an identified loop's gain uncertainty is carried into the reported
    sources' σ, not into the state covariance, so the loop integrator's NEES would exceed the
    band (12.0 against 8.7-11.4 with the gains identified to a few %)."""
    opts = SmootherOptions(vertical="loop")
    nees, count = 0.0, 0
    for seed in range(20):
        fl = linear_pair("racetrack", duration_s=900.0, rate_hz=2.0, seed=100 + seed, leg_s=150.0)
        _, _, kr = run_3d(fl.pair, opts)
        truth = fl.truth.to_numpy()[:, 1:17]
        for i in (len(truth) // 3, len(truth) - 1):  # two well separated epochs per flight
            e = kr.x_smooth[i, 6:16] - truth[i, 6:16]  # attitude, biases, baro loop
            nees += float(e @ np.linalg.solve(kr.P_smooth[i, 6:16, 6:16], e))
            count += 1
    lo, hi = chi2.ppf([0.025, 0.975], 10 * count) / count
    assert lo <= nees / count <= hi, (nees / count, lo, hi)


def test_covariance_stays_positive_definite_over_4_hours() -> None:
    fl = linear_pair("racetrack", duration_s=4 * 3600.0, rate_hz=1.0, seed=5)
    _, _, kr = run_3d(fl.pair, SmootherOptions())
    for P in (kr.P_filt[::600], kr.P_smooth[::600]):
        assert np.all(np.linalg.eigvalsh(P) > 0.0)
    assert np.all(np.isfinite(kr.x_smooth))
    e = kr.x_smooth[-1, 6:9] - fl.truth.to_numpy()[-1, 7:10]
    assert np.all(np.abs(e) < 3.0 * np.sqrt(np.diag(kr.P_smooth[-1])[6:9]))


def test_gap_is_predicted_through_and_outliers_are_gated() -> None:
    fl = linear_pair("straight", duration_s=900.0, rate_hz=2.0, seed=21)
    valid = fl.pair.valid.copy()
    valid[600:720] = False  # a 60 s outage
    ref_llh = fl.pair.ref_llh.copy()
    ref_llh[[100, 300, 1500], 0] += 40.0 / 6.37e6  # 40 m (80σ) jumps of the reference north
    pair = dataclasses.replace(fl.pair, valid=valid, ref_llh=ref_llh)
    est = estimate_3d(pair)
    sig = est.states["sigma_dpos_n_m"].to_numpy()
    assert sig[660] > sig[610] > sig[590]  # uncertainty grows towards the middle of the gap
    assert np.all(np.isnan(est.innovations["innov_dpos_n_m"].to_numpy()[600:720]))
    assert est.consistency.outliers_rejected == 3
    assert any(w.kind is EstimateWarningKind.OUTLIERS for w in est.warnings)
    clean = estimate_3d(dataclasses.replace(fl.pair, valid=valid))
    for name in ("tilt_n_final", "gyro_drift_e", "accel_bias_z"):
        d = abs(est.sources[name].value - clean.sources[name].value)
        assert d < 0.05 * est.sources[name].sigma, name


def test_derived_specific_force_and_position_only() -> None:
    fl = linear_pair("racetrack", duration_s=1200.0, rate_hz=2.0, seed=31, leg_s=200.0)
    derived = estimate_3d(dataclasses.replace(fl.pair, fsp_b_mps2=None))
    assert any(w.kind is EstimateWarningKind.DERIVED_INPUT for w in derived.warnings)
    z = z_scores(derived, fl)
    assert max(abs(v) for v in z.values()) < 3.5, z
    pos_only = estimate_3d(fl.pair, SmootherOptions(use_velocity=False))
    assert pos_only.consistency.dof == 3
    assert np.all(np.isnan(pos_only.innovations["innov_dvel_n_mps"]))
    z = z_scores(pos_only, fl)
    assert max(abs(v) for v in z.values()) < 3.5, z
    full = estimate_3d(fl.pair)
    assert pos_only.sources["tilt_n_final"].sigma >= full.sources["tilt_n_final"].sigma


def test_bad_pairs_raise_estimation_errors() -> None:
    fl = linear_pair("straight", duration_s=60.0, rate_hz=1.0, seed=1)
    with pytest.raises(EstimationError, match="attitude"):
        estimate_3d(dataclasses.replace(fl.pair, C_nb=None))
    t = fl.pair.t_gps_ns.copy()
    t[30] = t[29]
    with pytest.raises(EstimationError, match="epoch 30"):
        prepare_inputs(dataclasses.replace(fl.pair, t_gps_ns=t), SmootherOptions())
    with pytest.raises(EstimationError, match="valid position epochs"):
        estimate_3d(dataclasses.replace(fl.pair, valid=np.zeros(len(fl.pair), dtype=bool)))
    with pytest.raises(EstimationError, match="unknown smoother model"):
        run(fl.pair, model="kalman")
    with pytest.raises(EstimationError, match="attitude"):
        run(dataclasses.replace(fl.pair, C_nb=None), model="3d")


def test_facade_headline_is_3d_when_attitude() -> None:
    fl = linear_pair("straight", duration_s=300.0, rate_hz=1.0, seed=2)
    res = run(fl.pair, model="3d")
    assert res.headline.model == "3d" and set(res.by_model) == {"3d"}
    assert "3d" in res.reason and "attitude" in res.reason


def test_facade_falls_back_to_channel_and_runs_both() -> None:
    fl = linear_pair("straight", duration_s=300.0, rate_hz=1.0, seed=3)
    res = run(fl.pair, model="both")
    assert set(res.by_model) == {"3d", "channel"}
    assert res.headline is res.by_model["3d"]
    assert "channel model" in res.reason
    no_att = run(dataclasses.replace(fl.pair, C_nb=None))
    assert no_att.headline.model == "channel" and set(no_att.by_model) == {"channel"}
    assert "no INS attitude" in no_att.reason
    asked = run(fl.pair, model="channel")
    assert asked.headline.model == "channel" and "asked for" in asked.reason


def test_far_too_small_reference_sigma_is_reported_as_model_mismatch() -> None:
    fl = linear_pair("straight", duration_s=300.0, rate_hz=1.0, seed=4)
    good = estimate_3d(fl.pair)
    assert not any(w.kind is EstimateWarningKind.MODEL_MISMATCH for w in good.warnings)
    pair = dataclasses.replace(
        fl.pair,
        sigma_pos_ned_m=fl.pair.sigma_pos_ned_m * 0.1,
        sigma_vel_ned_mps=fl.pair.sigma_vel_ned_mps * 0.1,
    )
    est = estimate_3d(pair)
    assert est.consistency.verdict == "optimistic"
    kinds = [w.kind for w in est.warnings]
    assert EstimateWarningKind.MODEL_MISMATCH in kinds
    assert EstimateWarningKind.INCONSISTENT in kinds


def test_epochs_without_ins_state_are_predicted_through() -> None:
    fl = linear_pair("straight", duration_s=300.0, rate_hz=1.0, seed=6)
    assert fl.pair.C_nb is not None
    C, llh = fl.pair.C_nb.copy(), fl.pair.ins_llh.copy()
    C[100:120] = np.nan
    llh[200, 2] = np.nan
    est = estimate_3d(dataclasses.replace(fl.pair, C_nb=C, ins_llh=llh))
    assert np.all(np.isfinite(est.states.to_numpy()))
    assert np.all(np.isnan(est.innovations["innov_dpos_n_m"].to_numpy()[[*range(100, 120), 200]]))
    assert any("no INS position, velocity or attitude" in w.message for w in est.warnings)
    z = z_scores(est, fl)
    assert max(abs(v) for v in z.values()) < 3.5, z
