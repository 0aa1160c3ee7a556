"""Verdict logic at its boundaries, the overall result, and the observed radial error rate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navbase.units import DEG_PER_H_TO_RAD_PER_S, NMI_TO_M
from report.criteria import parse_criteria
from report.verdicts import (
    EXIT_CODES,
    FAIL,
    INCONCLUSIVE,
    PASS,
    Measured,
    evaluate,
    judge,
    overall,
    radial_error_rate,
)

K = 1.645


@pytest.mark.parametrize(
    ("value", "sigma", "expected"),
    [
        (0.5, 0.1, PASS),
        (-0.5, 0.1, PASS),  # the sign does not matter: a limit on |x|
        (1.0 - K * 0.1, 0.1, PASS),  # exactly on the boundary: passes
        (1.0 - K * 0.1 + 1e-9, 0.1, INCONCLUSIVE),  # just above it
        (1.0, 0.1, INCONCLUSIVE),
        (1.0 + K * 0.1, 0.1, INCONCLUSIVE),  # |x| - kσ == limit: not (yet) a fail
        (1.0 + K * 0.1 + 1e-9, 0.1, FAIL),
        (-3.0, 0.1, FAIL),
        (1.0, 0.0, PASS),  # zero σ, value on the limit
        (1.0 + 1e-12, 0.0, FAIL),
        (math.nan, 0.1, INCONCLUSIVE),
        (0.1, math.inf, INCONCLUSIVE),
        (0.1, -1.0, INCONCLUSIVE),
    ],
)
def test_judge_boundaries(value: float, sigma: float, expected: str) -> None:
    result, reason = judge(value, sigma, 1.0, K)
    assert result == expected
    assert reason


def test_overall_and_exit_codes() -> None:
    crit = parse_criteria(
        {"ins_class": {"gyro_drift": "0.01 deg/h"}, "criteria": {"gyro_drift": "0.01 deg/h"}}
    )
    u = DEG_PER_H_TO_RAD_PER_S
    good = {
        "gyro_drift_n": Measured(0.001 * u, 0.001 * u),
        "gyro_drift_e": Measured(0.0, 0.001 * u),
    }
    v = evaluate(crit, good, model="3d")
    assert [x.result for x in v] == [PASS, PASS]
    assert overall(v) == PASS and EXIT_CODES[overall(v)] == 0
    assert (
        v[0].unit == "deg/h"
        and v[0].value == pytest.approx(0.001)
        and v[0].limit == pytest.approx(0.01)
    )

    bad = dict(good, gyro_drift_e=Measured(0.02 * u, 0.001 * u))
    assert overall(evaluate(crit, bad)) == FAIL and EXIT_CODES[FAIL] == 1

    unsure = dict(good, gyro_drift_e=Measured(0.009 * u, 0.002 * u))
    assert overall(evaluate(crit, unsure)) == INCONCLUSIVE and EXIT_CODES[INCONCLUSIVE] == 2

    both = dict(unsure, gyro_drift_n=Measured(0.05 * u, 0.001 * u))  # a fail beats inconclusive
    assert overall(evaluate(crit, both)) == FAIL

    missing = evaluate(crit, {"gyro_drift_n": good["gyro_drift_n"]}, model="channel")
    assert missing[1].result == INCONCLUSIVE
    assert "not estimated by the channel model" in missing[1].reason
    assert overall([]) == INCONCLUSIVE


def test_require_consistent_makes_verdicts_inconclusive() -> None:
    doc = {
        "decision": {"require_consistent": True},
        "ins_class": {"gyro_drift": "0.01 deg/h"},
        "criteria": {"gyro_drift": "0.01 deg/h"},
    }
    crit = parse_criteria(doc)
    u = DEG_PER_H_TO_RAD_PER_S
    m = {"gyro_drift_n": Measured(0.05 * u, 0.001 * u), "gyro_drift_e": Measured(0.0, 0.001 * u)}
    assert overall(evaluate(crit, m, consistent=True)) == FAIL
    v = evaluate(crit, m, consistent=False)
    assert {x.result for x in v} == {INCONCLUSIVE}
    assert "would be fail" in v[0].reason


def test_radial_error_rate_known_growth() -> None:
    t = np.arange(0.0, 3601.0, 1.0)
    rate = 1.5 * NMI_TO_M / 3600.0  # 1.5 nmi/h, radial, growing linearly
    d = np.column_stack([0.6 * rate * t, 0.8 * rate * t])
    s = np.full((t.size, 2), 0.5)
    valid = np.ones(t.size, dtype=bool)
    m = radial_error_rate(t, d, s, valid, percentile=95, min_time_s=900)
    assert m is not None
    assert m.value == pytest.approx(rate, rel=1e-9)
    assert m.sigma == pytest.approx(np.hypot(0.5, 0.5) / 900 * 1.0, rel=0.5)
    # an error spike in invalid epochs is ignored; a short flight gives no value
    d2 = d.copy()
    d2[2000:2100] = 1e6
    valid2 = valid.copy()
    valid2[2000:2100] = False
    m2 = radial_error_rate(t, d2, s, valid2, percentile=95, min_time_s=900)
    assert m2 is not None and m2.value == pytest.approx(rate, rel=1e-9)
    assert (
        radial_error_rate(t[:600], d[:600], s[:600], valid[:600], percentile=95, min_time_s=900)
        is None
    )
