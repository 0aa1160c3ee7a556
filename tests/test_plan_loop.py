"""Closing the loop: a planned flight, simulated and processed, reports the σ the plan predicted.

Each plan is flown by ``sim`` (noise, biases and the INS's own third-order baro loop, the
estimator told the same loop: ``vertical = "loop"``), aligned and estimated as ``navcert
process`` does, and report.json's estimates' σ are compared with ``navcert plan``'s.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from align import AlignOptions, align
from estimate.options import SmootherOptions
from estimate.smoother import run
from plan.format import parse_plan
from plan.prediction import predict
from plan.trajectory import nominal_pair, sim_config
from report.build import build_report
from report.criteria import load_criteria
from report.jsonout import report_dict
from sim import simulate

OPTIONS = SmootherOptions(vertical="loop")
START = {"latitude": "50 deg", "longitude": "30 deg", "heading": "0 deg", "speed": "230 m/s"}
PLANS = {
    "straight": [{"type": "straight", "duration": "8 min"}],
    "racetrack": [{"type": "racetrack", "laps": 1, "leg": "3 min"}],
    "mixed": [
        {"type": "straight", "duration": "2 min"},
        {"type": "turn", "angle": "90 deg", "bank": "20 deg"},
        {"type": "climb", "altitude_change": "600 m", "duration": "2 min"},
        {"type": "s_turns", "count": 2, "angle": "60 deg", "leg": "1 min"},
        {"type": "straight", "heading": "180 deg", "duration": "2 min"},
    ],
}


def _plan(legs: list[dict[str, object]]):  # type: ignore[no-untyped-def]
    doc = {"start": START, "reference": {"rate_hz": 1}, "leg": legs}
    return parse_plan(doc, "<test plan>")


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(PLANS))
def test_processed_sigma_within_10_percent_of_predicted(name: str) -> None:
    fp = _plan(PLANS[name])
    crit = load_criteria(None)
    pred = predict(nominal_pair(fp), OPTIONS, crit, dict(crit.ins_sigmas_si), 0.9)
    cfg = sim_config(fp, seed=3, imu_rate_hz=20.0, ins_rate_hz=10.0)
    flight = simulate(cfg)
    pair = align(flight.combined_log, AlignOptions())
    est = run(pair, model="3d", options=OPTIONS)
    rep = report_dict(build_report(pair, est.headline, est.by_model, crit))
    assert abs(rep["flight"]["duration_s"] - pred.duration_s) < 2.0
    ratios = {}
    for n, e in pred.estimates.items():
        got = rep["estimates"][n]
        assert got["unit"] == e.unit
        ratios[n] = got["sigma"] / e.sigma
    bad = {n: round(r, 3) for n, r in ratios.items() if not 0.9 <= r <= 1.1}
    assert not bad, f"processed σ / predicted σ outside [0.9, 1.1]: {bad}"
    # the verdicts are those the plan predicts, by name
    assert [v["criterion"] for v in rep["verdicts"]] == [c.criterion for c in pred.criteria]


def test_prediction_can_fail_a_wrong_reference() -> None:
    """A reference twice as noisy as flown gives σ the comparison above would reject."""
    fp = _plan(PLANS["racetrack"])
    crit = load_criteria(None)
    a = predict(nominal_pair(fp), OPTIONS, crit, dict(crit.ins_sigmas_si), 0.9)
    noisy = replace(fp, reference=replace(fp.reference, sigma_vel_mps=0.1, sigma_h_m=1.0))
    b = predict(nominal_pair(noisy), OPTIONS, crit, dict(crit.ins_sigmas_si), 0.9)
    assert b.estimates["tilt_n_final"].sigma > 1.1 * a.estimates["tilt_n_final"].sigma
