"""The paper's printed gains and sensitivities: reproduced from its own formulas, and labelled."""

from __future__ import annotations

import numpy as np
import pytest

from estimate.model import (
    PAPER_OMEGA0_FRACTION,
    LoopParams,
    check_gains,
    design_gains,
    paper_design_gains,
    paper_dimensionless,
    paper_polynomial,
    paper_printed_gains,
    paper_printed_sensitivities,
    schuler_rate,
    steady_state,
)

P = LoopParams()
W0 = PAPER_OMEGA0_FRACTION * schuler_rate(P)


def _last_digit(x: float) -> float:
    """One unit of the last printed digit of x (as it appears in the paper)."""
    mantissa = f"{x:.6e}".split("e")
    digits = mantissa[0].rstrip("0").split(".")
    decimals = len(digits[1]) if len(digits) > 1 else 0
    return 10.0 ** (int(mantissa[1]) - decimals)


def test_paper_design_gains_from_misprinted_polynomial() -> None:
    g = paper_design_gains(W0, P)
    assert g.K1_per_s == pytest.approx(3.7230e-5, rel=1e-4)
    assert g.K2_per_m == pytest.approx(-1.57033e-7, rel=1e-5)
    assert g.K3_per_s == pytest.approx(-6.2040e-10, rel=1e-4)
    # route 2: they satisfy the paper's (2) with a1 = a2 = 3 and constant ω0³
    np.testing.assert_allclose(paper_dimensionless(g, W0, P), (3.0, 3.0, 1.0), rtol=1e-9)
    # and the paper's (2) is not the determinant of F: it differs in two coefficients
    good = design_gains(W0, P)
    c = paper_polynomial(good, P)
    assert c[2] != pytest.approx(3 * W0**2, rel=1e-3)


def test_printed_gains_round_the_design_away_and_are_unstable() -> None:
    pg = paper_printed_gains()
    assert (pg.K1_per_s, pg.K2_per_m, pg.K3_per_s) == (3.72e-5, -1.6e-7, -6.2e-10)
    a1, a2, _ = paper_dimensionless(pg, W0, P)
    assert a1 == pytest.approx(3.0, abs=0.01)
    assert a2 == pytest.approx(192.0, abs=0.5)
    c = check_gains(pg, P)
    assert not c.stable
    assert c.poles[2].real == pytest.approx(6.2e-10, rel=1e-9)
    assert c.damping == pytest.approx(0.0105, abs=0.0001)
    assert c.period_s / 60.0 == pytest.approx(59.4, abs=0.05)
    assert any("unstable position channel" in w for w in c.warnings)
    assert any("barely damped" in w for w in c.warnings)


def test_nine_printed_values_reproduced_within_printing_precision() -> None:
    values = paper_printed_sensitivities(P)
    assert len(values) == 9
    for v in values:
        assert abs(abs(v.reproduced) - v.printed) <= _last_digit(v.printed), v.symbol


def test_what_the_printed_values_actually_are() -> None:
    by = {(v.output, v.source): v for v in paper_printed_sensitivities(P)}
    pg = paper_printed_gains()
    D = pg.K2_per_m - 1 / P.R_m
    # "position" values for ΔR, ω_dr, ΔVc are steady-state velocity sensitivities (K3 cancelled)
    vel = {
        "radius_error": -P.V_mps / P.R_m**2 / D,
        "gyro_drift": 1 / D,
        "gnss_vel_error": pg.K2_per_m / D,
    }
    for src, v_ss in vel.items():
        assert abs(by["pos", src].reproduced) == pytest.approx(abs(v_ss), rel=1e-12)
        assert "VELOCITY" in by["pos", src].what_it_actually_is
    # ∂ΔS/∂ΔSc is exactly 1
    assert by["pos", "gnss_pos_error"].correct == pytest.approx(1.0, rel=1e-12)
    # attitude values lack 1/g (and the sign): correct (paper gains) = −reproduced / g
    for src in ("gnss_vel_error", "gyro_drift", "radius_error"):
        v = by["tilt", src]
        assert v.correct_paper_gains == pytest.approx(-v.reproduced / P.g_mps2, rel=1e-9)
    # ∂α/∂Δa is a rounding artefact; the true value is 1/g for any stable gains
    assert by["tilt", "accel_bias"].correct == pytest.approx(1 / P.g_mps2, rel=1e-12)
    assert by["tilt", "accel_bias"].correct_paper_gains == pytest.approx(1 / P.g_mps2, rel=1e-9)
    # the correct values are the correct model's steady state at the correctly designed gains
    ss = steady_state(design_gains(W0, P), P)
    assert by["pos", "gyro_drift"].correct == pytest.approx(ss["pos"]["gyro_drift"], rel=1e-12)
    assert np.isnan(by["pos", "gyro_drift"].correct_paper_gains)  # K3 < 0: no steady state
