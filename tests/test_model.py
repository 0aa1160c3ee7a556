"""estimate.model: every number by two independent routes (MODEL.md §1–4).

Routes: block matrix exponential (the implementation) vs closed forms vs scipy ``solve_ivp``
numerical integration vs ``np.poly`` of F's eigenvalues.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from estimate.errors import ModelError
from estimate.model import (
    FREE_INERTIAL,
    PAPER_OMEGA0_FRACTION,
    SOURCES,
    Gains,
    LoopParams,
    characteristic_polynomial,
    check_gains,
    design_gains,
    paper_conclusion,
    paper_design_gains,
    paper_dimensionless,
    schuler_rate,
    steady_state,
    step_response,
    system_matrices,
    unit_responses,
    variance_budget,
)
from navbase.units import DEG_PER_H_TO_RAD_PER_S, UG_TO_MPS2

P = LoopParams()
WS = schuler_rate(P)
W0 = PAPER_OMEGA0_FRACTION * WS
T_GRID = np.linspace(0.0, 4 * 3600.0, 97)


def _ivp(gains: Gains, source: str, t: np.ndarray, magnitude: float, alpha0: float = 0.0):
    """Route 2: integrate x' = F x + G u numerically for a constant source."""
    F, G = system_matrices(gains, P, alpha0)
    u = np.zeros(6)
    u[SOURCES.index(source)] = magnitude
    sol = solve_ivp(
        lambda _t, x: F @ x + G @ u, (0.0, float(t[-1])), np.zeros(3), t_eval=t,
        method="DOP853", rtol=1e-11, atol=1e-14,
    )  # fmt: skip
    assert sol.success
    return sol.y  # (3, n)


def test_schuler_rate_and_period() -> None:
    assert pytest.approx(1.24098e-3, rel=1e-5) == WS
    assert 2 * math.pi / WS / 60.0 == pytest.approx(84.4, abs=0.05)


def test_free_inertial_gyro_drift_closed_form_and_paper_numbers() -> None:
    w = 0.01 * DEG_PER_H_TO_RAD_PER_S
    r = step_response(T_GRID, "gyro_drift", FREE_INERTIAL, P)
    pos_closed = -P.R_m * w * (T_GRID - np.sin(WS * T_GRID) / WS)
    tilt_closed = w * np.sin(WS * T_GRID) / WS
    np.testing.assert_allclose(w * r.pos_m, pos_closed, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(w * r.tilt_rad, tilt_closed, rtol=1e-9, atol=1e-15)
    y = _ivp(FREE_INERTIAL, "gyro_drift", T_GRID, w)
    np.testing.assert_allclose(w * r.pos_m, y[2], rtol=1e-7, atol=1e-4)
    at = step_response(np.array([3600.0, 4 * 3600.0]), "gyro_drift", FREE_INERTIAL, P)
    assert abs(w * at.pos_m[0]) == pytest.approx(1350.0, rel=0.005)  # ≈ 1.35 km at 1 h
    assert abs(w * at.pos_m[1]) == pytest.approx(4650.0, rel=0.002)  # ≈ 4.65 km at 4 h


def test_free_inertial_accel_bias_closed_form() -> None:
    da = 25.0 * UG_TO_MPS2
    r = step_response(T_GRID, "accel_bias", FREE_INERTIAL, P)
    np.testing.assert_allclose(
        da * r.pos_m, da * (1 - np.cos(WS * T_GRID)) / WS**2, rtol=1e-9, atol=1e-9
    )
    np.testing.assert_allclose(
        da * r.tilt_rad, da * (1 - np.cos(WS * T_GRID)) / P.g_mps2, rtol=1e-9, atol=1e-15
    )
    y = _ivp(FREE_INERTIAL, "accel_bias", T_GRID, da)
    np.testing.assert_allclose(da * r.tilt_rad, y[1], rtol=1e-6, atol=1e-12)


def test_radius_error_is_equivalent_drift() -> None:
    for gains in (FREE_INERTIAL, design_gains(0.2 * WS, P)):
        dr = step_response(T_GRID, "radius_error", gains, P)
        gy = step_response(T_GRID, "gyro_drift", gains, P)
        k = -P.V_mps / P.R_m**2
        np.testing.assert_allclose(dr.pos_m, k * gy.pos_m, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(dr.tilt_rad, k * gy.tilt_rad, rtol=1e-9, atol=1e-20)


@pytest.mark.parametrize("fraction", [PAPER_OMEGA0_FRACTION, 0.3])
@pytest.mark.parametrize("source", SOURCES)
def test_corrected_loop_step_response_matches_integration(fraction: float, source: str) -> None:
    gains = design_gains(fraction * WS, P)
    alpha0 = 1e-3
    U = unit_responses(T_GRID, gains, P, alpha0)[:, :, SOURCES.index(source)]
    y = _ivp(gains, source, T_GRID, 1.0, alpha0)
    for i in range(3):
        # a state the source does not reach is zero to within the integrator's rounding
        scale = max(np.abs(y[i]).max(), 1e-12 * np.abs(y).max())
        np.testing.assert_allclose(U[:, i], y[i], rtol=1e-6, atol=1e-7 * scale)


def test_characteristic_polynomial_matches_eigenvalues() -> None:
    rng = np.random.default_rng(7)
    for _ in range(5):
        k1, k2, k3 = rng.uniform([0, -3e-7, -1e-4], [1e-3, 3e-7, 1e-4])
        gains = Gains(float(k1), float(k2), float(k3))
        F, _ = system_matrices(gains, P)
        np.testing.assert_allclose(
            characteristic_polynomial(gains, P), np.real(np.poly(F)), rtol=1e-9, atol=1e-22
        )


def test_design_gains_triple_pole_and_table_values() -> None:
    g = design_gains(W0, P)
    assert g.K1_per_s == pytest.approx(2.4820e-5, rel=1e-4)
    assert g.K2_per_m == pytest.approx(1.56970e-7, rel=1e-5)
    assert g.K3_per_s == pytest.approx(1.24098e-5, rel=1e-5)
    F, _ = system_matrices(g, P)
    np.testing.assert_allclose(np.real(np.poly(F)), [1, 3 * W0, 3 * W0**2, W0**3], rtol=1e-8)
    check = check_gains(g, P)
    assert check.stable
    np.testing.assert_allclose(check.poles.real, -W0, rtol=1e-6)
    assert check.radius_limit_m == pytest.approx(P.R_m**2 * W0**2 / P.g_mps2, rel=1e-3)
    assert check.radius_limit_m == pytest.approx(637.0, abs=0.5)
    assert check.time_constant_s / 3600 == pytest.approx(22.4, abs=0.05)
    assert any("fragile" in w and "637 m" in w for w in check.warnings)
    assert any(w.startswith("slow") for w in check.warnings)


def test_radius_limit_by_perturbed_loop() -> None:
    """Route 2 for the 637 m: the loop with R + ΔR in the INS but K2 designed for R."""
    g = design_gains(W0, P)
    limit = check_gains(g, P).radius_limit_m
    for dR, expect_stable in ((0.9 * limit, True), (1.1 * limit, False)):
        F, _ = system_matrices(g, P)
        F[1, 0] = 1.0 / (P.R_m + dR) - g.K2_per_m
        assert bool(np.all(np.linalg.eigvals(F).real < 0)) is expect_stable


def test_free_inertial_check() -> None:
    c = check_gains(FREE_INERTIAL, P)
    assert not c.stable
    assert c.period_s / 60 == pytest.approx(84.4, abs=0.05)
    assert any("free inertial" in w for w in c.warnings)
    with pytest.raises(ModelError, match="no steady state"):
        steady_state(FREE_INERTIAL, P)


def test_steady_state_three_routes() -> None:
    gains = design_gains(0.5 * WS, P)
    K1, K2, K3 = gains.as_tuple()
    R, V, g = P.R_m, P.V_mps, P.g_mps2
    a0 = 2e-3
    D = K2 - 1 / R
    ss = steady_state(gains, P, alpha0_rad=a0)
    closed = {
        "vel": {"gyro_drift": 1 / D, "gnss_vel_error": K2 / D, "radius_error": -V / R**2 / D},
        "pos": {
            "gyro_drift": 1 / (K3 * D), "gnss_pos_error": 1.0,
            "radius_error": -V / R**2 / (K3 * D),
        },
        "tilt": {
            "accel_bias": 1 / g, "gravity_error": -a0 / g, "gyro_drift": -K1 / (g * D),
            "gnss_vel_error": -K1 / (R * g * D), "radius_error": K1 * V / R**2 / (g * D),
        },
    }  # fmt: skip
    for out, row in closed.items():
        for src, value in row.items():
            assert ss[out][src] == pytest.approx(value, rel=1e-8), (out, src)
    # route 3: the time-domain response long after the transient (ω0 = 0.5 ω_s → 1/ω0 ≈ 27 min)
    U = unit_responses(np.array([40 * 3600.0]), gains, P, a0)[0]
    for i, out in enumerate(("vel", "tilt", "pos")):
        row_scale = max(abs(v) for v in ss[out].values())  # zeros hold to rounding of the row
        for j, src in enumerate(SOURCES):
            expect = ss[out][src]
            assert U[i, j] == pytest.approx(expect, rel=1e-6, abs=1e-14 * row_scale), (out, src)


def test_variance_budget_sums_and_ranking() -> None:
    sig = {
        "gyro_drift": 0.01 * DEG_PER_H_TO_RAD_PER_S,
        "accel_bias": 25 * UG_TO_MPS2,
        "radius_error": 1000.0,
    }
    b = variance_budget(T_GRID, FREE_INERTIAL, P, sig)
    for out in ("pos", "tilt"):
        s2 = sum(b.contribution(s, out).value ** 2 for s in sig)
        np.testing.assert_allclose(b.total[out], np.sqrt(s2), rtol=1e-12)
    gy = step_response(T_GRID, "gyro_drift", FREE_INERTIAL, P)
    np.testing.assert_allclose(
        b.contribution("gyro_drift", "pos").value, np.abs(gy.pos_m) * sig["gyro_drift"]
    )
    rank = b.ranking("pos", 3600.0)
    assert rank[0][0] == "gyro_drift"
    assert rank[0][1] == pytest.approx(1353.2, rel=1e-3)
    assert all(rank[i][1] >= rank[i + 1][1] for i in range(len(rank) - 1))


def test_paper_conclusion_depends_on_gyro_grade() -> None:
    """MODEL.md §4: nav-grade gyro, free inertial: position ← gyro, tilt ← accelerometer bias."""
    t = np.linspace(0.0, 4 * 3600.0, 481)
    nav = {"gyro_drift": 0.01 * DEG_PER_H_TO_RAD_PER_S, "accel_bias": 25 * UG_TO_MPS2}
    v = paper_conclusion(variance_budget(t, FREE_INERTIAL, P, nav))
    assert v.dominant_pos == "gyro_drift" and v.dominant_tilt == "accel_bias"
    assert not v.holds and "does NOT hold" in v.text()
    poor = {**nav, "gyro_drift": 0.1 * DEG_PER_H_TO_RAD_PER_S}
    v2 = paper_conclusion(variance_budget(t, FREE_INERTIAL, P, poor))
    assert v2.holds and v2.share_tilt > 0.9


def test_bad_inputs_raise_model_error() -> None:
    with pytest.raises(ModelError, match="unknown error source 'gyro'"):
        step_response(T_GRID, "gyro", FREE_INERTIAL, P)
    with pytest.raises(ModelError, match="≥ 0"):
        step_response(np.array([-1.0]), "gyro_drift", FREE_INERTIAL, P)
    with pytest.raises(ModelError, match="omega0"):
        design_gains(0.0, P)
    with pytest.raises(ModelError, match="sigma"):
        variance_budget(T_GRID, FREE_INERTIAL, P, {"accel_bias": -1.0})
    with pytest.raises(ModelError, match="R_m"):
        LoopParams(R_m=0.0)
    with pytest.raises(ModelError, match="K1_per_s"):
        Gains(math.nan, 0.0, 0.0)


@settings(max_examples=40, deadline=None)
@given(fraction=st.floats(min_value=1e-3, max_value=3.0))
def test_designs_hold_for_any_omega0(fraction: float) -> None:
    """Any ω0: the correct design has its triple pole at −ω0 (np.poly of F), and the paper's
    design satisfies the paper's own (misprinted) polynomial with a1 = a2 = 3, a3 = 1."""
    w0 = fraction * WS
    F, _ = system_matrices(design_gains(w0, P), P)
    np.testing.assert_allclose(
        np.real(np.poly(F)), [1, 3 * w0, 3 * w0**2, w0**3], rtol=1e-6, atol=1e-9 * w0**3
    )
    np.testing.assert_allclose(
        paper_dimensionless(paper_design_gains(w0, P), w0, P), (3.0, 3.0, 1.0), rtol=1e-6
    )
