"""The acceptance report's observability table (issue 12, item 5): per estimate its
observability, main confounds and what pattern would have separated them — the same table
``navcert plan`` predicts before the flight (``estimate.observability``).

A simulated straight leg north and a racetrack, processed as ``navcert process`` does: the
straight's drifts are confounded with heading and its tilts with the accelerometer biases, the
table says so and names the patterns that separate them; the racetrack separates everything;
the processed table agrees with the plan's prediction; HTML, PDF and report.json carry it.
"""

from __future__ import annotations

from typing import Any

import pytest

from align import AlignOptions, align
from estimate.observability import observability_table
from estimate.options import SmootherOptions
from estimate.smoother import run
from plan.format import parse_plan
from plan.prediction import predict
from plan.trajectory import nominal_pair, sim_config
from report.build import Report, build_report
from report.criteria import load_criteria
from report.html import render_html
from report.jsonout import REQUIRED_KEYS, report_dict
from report.pdf import render_pdf
from sim import simulate

pytestmark = pytest.mark.slow

OPTIONS = SmootherOptions(vertical="loop")
START = {"latitude": "50 deg", "longitude": "30 deg", "heading": "0 deg", "speed": "230 m/s"}
LEGS = {
    "straight": [{"type": "straight", "duration": "10 min"}],
    "racetrack": [{"type": "racetrack", "laps": 2, "leg": "4 min"}],
}


def _flight(name: str) -> tuple[Report, Any]:
    fp = parse_plan({"start": START, "reference": {"rate_hz": 1}, "leg": LEGS[name]}, "<t>")
    crit = load_criteria(None)
    pred = predict(nominal_pair(fp), OPTIONS, crit, dict(crit.ins_sigmas_si), 0.9)
    flight = simulate(sim_config(fp, seed=7, imu_rate_hz=20.0, ins_rate_hz=10.0))
    pair = align(flight.combined_log, AlignOptions())
    est = run(pair, model="3d", options=OPTIONS)
    return build_report(pair, est.headline, est.by_model, crit), pred


@pytest.fixture(scope="module")
def flights() -> dict[str, tuple[Report, Any]]:
    return {name: _flight(name) for name in LEGS}


def test_straight_leg_table_names_confounds_and_patterns(flights: dict[str, Any]) -> None:
    rep, pred = flights["straight"]
    doc = report_dict(rep)
    assert set(REQUIRED_KEYS) <= doc.keys()
    rows = {o["estimate"]: o for o in doc["observability"]}
    assert list(rows) == list(doc["estimates"])  # one row per estimate, in its order
    for drift in ("gyro_drift_n", "gyro_drift_e"):
        top = rows[drift]["confounds"][0]
        assert top["with"] == "heading_error_final" and top["confounded"]
        assert "heading_change_90" in rows[drift]["patterns"]
    for tilt, bias in (("tilt_n_final", "accel_bias_e"), ("tilt_e_final", "accel_bias_n")):
        assert rows[tilt]["confounds"][0]["with"] == bias
        assert abs(rows[tilt]["confounds"][0]["correlation"]) > 0.95
        assert rows[bias]["weak"] and "add_180_turns" in rows[bias]["patterns"]
        assert "180° turns" in rows[bias]["remedy"]
    # the processed table is the predicted one (closing the loop)
    planned = {o.estimate: o for o in pred.observability}
    for name, row in rows.items():
        assert row["observability"] == pytest.approx(planned[name].observability, rel=0.1), name
        assert [c["with"] for c in row["confounds"]] == [p.name for p in planned[name].partners]
        assert row["patterns"] == list(planned[name].patterns)
    # the verdicts' rows: an inconclusive drift verdict is explained in the same row
    html = render_html(rep, [])
    assert 'id="observability-table"' in html and "heading change of 90°" in html
    table = html.split('id="observability-table"')[1].split("</table>")[0]
    result = {v["criterion"]: v["result"] for v in doc["verdicts"]}["gyro_drift_n"]
    assert f"<td>gyro_drift_n</td><td>{result}</td>" in table
    pdf = render_pdf(rep, [])
    assert pdf.startswith(b"%PDF") and len(pdf) > 5000


def test_racetrack_separates_everything(flights: dict[str, Any]) -> None:
    rep, _ = flights["racetrack"]
    rows = {o["estimate"]: o for o in report_dict(rep)["observability"]}
    for name in ("gyro_drift_n", "gyro_drift_e", "tilt_n_final", "tilt_e_final"):
        assert not any(c["confounded"] for c in rows[name]["confounds"]), rows[name]
        assert rows[name]["remedy"] == "" and rows[name]["observability"] < 0.5
    straight = {o.estimate: o for o in observability_table(flights["straight"][0].estimate)}
    assert rows["accel_bias_n"]["observability"] < 0.5 * straight["accel_bias_n"].observability
