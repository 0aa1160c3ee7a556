"""Predicted vs observed contributions against the free-inertial closed forms (MODEL.md §3–4)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from estimate.result import SourceEstimate
from navbase.units import DEG_PER_H_TO_RAD_PER_S, UG_TO_MPS2
from report.criteria import LoopSpec
from report.ranking import rank_contributions

R, G = 6_370_000.0, 9.81
WS = math.sqrt(G / R)


def _est(drift_n: float, drift_e: float, bias_n: float, bias_e: float) -> dict[str, SourceEstimate]:
    u, a = DEG_PER_H_TO_RAD_PER_S, UG_TO_MPS2
    return {
        "gyro_drift_n": SourceEstimate("gyro_drift_n", drift_n * u, 0.001 * u, "rad/s"),
        "gyro_drift_e": SourceEstimate("gyro_drift_e", drift_e * u, 0.001 * u, "rad/s"),
        "accel_bias_n": SourceEstimate("accel_bias_n", bias_n * a, 2 * a, "m/s2"),
        "accel_bias_e": SourceEstimate("accel_bias_e", bias_e * a, 2 * a, "m/s2"),
    }


def _closed_forms(T: float, w: float, a: float) -> dict[str, float]:
    t = np.linspace(0.0, T, 20001)
    return {
        "pos_gyro": float(np.max(np.abs(R * w * (t - np.sin(WS * t) / WS)))),
        "tilt_gyro": float(np.max(np.abs(w * np.sin(WS * t) / WS))),
        "pos_accel": float(np.max(np.abs(a * (1 - np.cos(WS * t)) / WS**2))),
        "tilt_accel": float(np.max(np.abs(a * (1 - np.cos(WS * t)) / G))),
    }


def test_navigation_grade_one_hour_free_inertial() -> None:
    """0.01 °/h gyro, 50 µg accelerometer, 1 h: gyro drift dominates position (≈1.35 km), the
    accelerometer dominates tilt (≈2Δa/g): the paper's conclusion does not hold (MODEL.md §4)."""
    w, a = 0.01 * DEG_PER_H_TO_RAD_PER_S, 50 * UG_TO_MPS2
    sig = {"gyro_drift": w, "accel_bias": a, "gnss_pos_error": 0.5}
    r = rank_contributions(
        _est(0.002, -0.012, 10.0, -60.0), sig, LoopSpec(), speed_mps=200, duration_s=3600
    )
    cf = _closed_forms(3600, w, a)
    pos = {c.source: c for c in r.position}
    tilt = {c.source: c for c in r.tilt}
    assert pos["gyro_drift"].predicted == pytest.approx(cf["pos_gyro"], rel=2e-3)
    assert pos["gyro_drift"].predicted == pytest.approx(1350, rel=0.01)
    assert pos["accel_bias"].predicted == pytest.approx(cf["pos_accel"], rel=2e-3)
    assert tilt["gyro_drift"].predicted == pytest.approx(cf["tilt_gyro"], rel=2e-3)
    assert tilt["accel_bias"].predicted == pytest.approx(cf["tilt_accel"], rel=2e-3)
    assert pos["gnss_pos_error"].predicted == pytest.approx(0.0, abs=1e-9)  # free inertial: no GNSS
    assert pos["gyro_drift"].rank_predicted == 1 and tilt["accel_bias"].rank_predicted == 1
    # observed: the worse channel (east drift 0.012 °/h, east bias 60 µg) with its σ
    assert pos["gyro_drift"].observed_from == "gyro_drift_e"
    assert pos["gyro_drift"].observed == pytest.approx(cf["pos_gyro"] * 1.2, rel=2e-3)
    assert pos["gyro_drift"].observed_sigma == pytest.approx(cf["pos_gyro"] * 0.1, rel=2e-3)
    assert tilt["accel_bias"].observed == pytest.approx(cf["tilt_accel"] * 1.2, rel=2e-3)
    assert pos["gnss_pos_error"].observed is None and pos["gnss_pos_error"].rank_observed is None
    assert r.agrees == {"position": True, "tilt": True}
    assert r.paper_holds_predicted is False and r.paper_holds_observed is False
    assert "does not hold in prediction" in r.statement
    assert "(position: gyro_drift, tilt: accel_bias)" in r.statement


def test_poor_gyro_makes_the_paper_right_and_disagreement_is_reported() -> None:
    w, a = 0.1 * DEG_PER_H_TO_RAD_PER_S, 25 * UG_TO_MPS2
    sig = {"gyro_drift": w, "accel_bias": a}
    # observed: a tiny drift and a large bias: the observed order disagrees with the prediction
    r = rank_contributions(
        _est(0.001, 0.0, 500.0, 0.0), sig, LoopSpec(), speed_mps=230, duration_s=5400
    )
    assert r.paper_holds_predicted is True
    assert r.paper_holds_observed is False
    assert r.agrees["position"] is False and r.agrees["tilt"] is False
    assert "holds in prediction" in r.statement and "does not agree" in r.statement


def test_designed_loop_and_missing_estimates() -> None:
    sig = {
        "gyro_drift": 0.01 * DEG_PER_H_TO_RAD_PER_S,
        "accel_bias": 50 * UG_TO_MPS2,
        "gnss_pos_error": 0.5,
    }
    r = rank_contributions(
        {}, sig, LoopSpec(kind="designed", omega0_fraction=1.0), speed_mps=200, duration_s=7200
    )
    assert r.loop.startswith("designed")
    assert r.gains.K1_per_s == pytest.approx(2 * WS)
    pos = {c.source: c for c in r.position}
    assert pos["gnss_pos_error"].predicted > 0.1  # a corrected loop follows the reference
    assert all(c.observed is None for c in r.position)
    assert r.agrees == {"position": None, "tilt": None}
    assert r.paper_holds_observed is None
    assert "cannot be checked in observation" in r.statement


def test_statement_says_when_the_data_do_not_separate_the_sources() -> None:
    w, a = 0.01 * DEG_PER_H_TO_RAD_PER_S, 50 * UG_TO_MPS2
    sig = {"gyro_drift": w, "accel_bias": a}
    clear = rank_contributions(
        _est(0.0, 0.02, 1.0, 0.0), sig, LoopSpec(), speed_mps=200, duration_s=3600
    )
    assert clear.resolved_sigma["position"] is not None and clear.resolved_sigma["position"] > 2
    assert "σ apart)" in clear.statement and "do not separate" not in clear.statement
    # 1 mdeg/h ± 1 mdeg/h against 1 µg ± 2 µg: both observed contributions are within noise
    vague = rank_contributions(
        _est(0.001, 0.0, 1.0, 0.0), sig, LoopSpec(), speed_mps=200, duration_s=3600
    )
    sep = vague.resolved_sigma["position"]
    assert sep is not None and sep < 2
    assert "the data do not separate the first two" in vague.statement
