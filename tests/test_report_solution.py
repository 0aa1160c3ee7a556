"""Verdicts with the INS solution kind and the model fit: not_applicable for fused solutions,
σ × max(1, √factor), no PASS/FAIL when the model does not fit; and how the report (JSON,
HTML, PDF, summary) shows it — on objects built in the test (no upstream stage runs)."""

from __future__ import annotations

import io
import json
import math
from dataclasses import replace

import pypdf
import pytest
from test_report_factory import make_estimate, make_pair, make_sources

from estimate.result import ModelFit, SolutionJudgement, SolutionKind, VerticalModel
from navbase.units import DEG_PER_H_TO_RAD_PER_S
from navcert.pipeline import summary_text
from report.build import Report, build_report, inputs_from_sources
from report.criteria import load_criteria, parse_criteria
from report.errors import ConfigError
from report.jsonout import REQUIRED_KEYS, report_dict
from report.outputs import render_outputs
from report.verdicts import (
    EXIT_CODES,
    FAIL,
    INCONCLUSIVE,
    NOT_APPLICABLE,
    PASS,
    Measured,
    Verdict,
    evaluate,
    overall,
    overall_reason,
)

U = DEG_PER_H_TO_RAD_PER_S
CRIT = parse_criteria(
    {
        "ins_class": {"gyro_drift": "0.01 deg/h"},
        "criteria": {
            "gyro_drift": "0.01 deg/h",
            "radial_error_rate": {"limit": "2 nmi/h", "min_time": "1 min"},
        },
    }
)
GOOD = {
    "gyro_drift_n": Measured(0.001 * U, 0.001 * U),
    "gyro_drift_e": Measured(0.0, 0.001 * U),
    "radial_error_rate": Measured(0.01, 0.001, from_model=False),
}
FUSED = SolutionJudgement(
    SolutionKind.FUSED, "provenance", ("provenance: ArduPilot DataFlash INS from XKF1",)
)
FREE = SolutionJudgement(SolutionKind.FREE, "data", ("the data: growing",))


def _fit(**kw: object) -> ModelFit:
    base: dict[str, object] = {"variance_factor": 1.0, "tolerance": 1.5, "sigma_scale": 1.0}
    return ModelFit(**{**base, **kw})  # type: ignore[arg-type]


def test_fused_solution_makes_unaided_criteria_not_applicable() -> None:
    assert [v.result for v in evaluate(CRIT, GOOD, solution=FREE)] == [PASS] * 3
    v = evaluate(CRIT, GOOD, solution=FUSED)
    assert [x.result for x in v] == [NOT_APPLICABLE] * 3
    assert "GNSS-fused (decided by provenance: see the INS solution)" in v[0].reason
    assert "GNSS-fused (by provenance: ArduPilot DataFlash INS from XKF1)" in overall_reason(
        v, FUSED
    )
    assert "assumes an unaided INS" in v[0].reason and "by the numbers alone: pass" in v[0].reason
    assert v[0].value == pytest.approx(0.001)  # the numbers are still shown
    assert overall(v) == NOT_APPLICABLE and EXIT_CODES[NOT_APPLICABLE] == 2
    assert "not applicable (3 not_applicable)" in overall_reason(v, FUSED)
    # a criterion that does not assume an unaided INS is judged as usual
    spec = replace(CRIT.criteria[0].spec, assumes_unaided=False)
    crit = replace(CRIT, criteria=(replace(CRIT.criteria[0], spec=spec), CRIT.criteria[1]))
    assert [x.result for x in evaluate(crit, GOOD, solution=FUSED)] == [
        PASS,
        PASS,
        NOT_APPLICABLE,
    ]


def test_overall_precedence() -> None:
    def v(result: str) -> Verdict:
        return Verdict("x", "x", 0.0, 0.0, 1.0, "u", result, "")

    assert overall([v(PASS), v(NOT_APPLICABLE), v(FAIL)]) == FAIL
    assert overall([v(INCONCLUSIVE), v(NOT_APPLICABLE)]) == NOT_APPLICABLE
    assert overall([v(PASS), v(INCONCLUSIVE)]) == INCONCLUSIVE
    assert overall([v(PASS)]) == PASS
    assert overall([]) == INCONCLUSIVE


def test_sigma_is_inflated_by_the_fit_never_shrunk() -> None:
    near = dict(GOOD, gyro_drift_n=Measured(0.006 * U, 0.002 * U))  # 0.006 + 1.645·0.002 < 0.01
    assert evaluate(CRIT, near, fit=_fit())[0].result == PASS
    v = evaluate(CRIT, near, fit=_fit(variance_factor=4.0, sigma_scale=2.0))[0]
    assert v.result == INCONCLUSIVE  # 0.006 + 1.645·0.004 > 0.01
    assert (v.sigma, v.sigma_stated, v.sigma_scale) == pytest.approx((0.004, 0.002, 2.0))
    assert "stated 0.002 × 2" in v.reason
    shrink = evaluate(CRIT, near, fit=_fit(variance_factor=0.25, sigma_scale=0.5))[0]
    assert shrink.sigma == pytest.approx(0.002)
    assert (shrink.sigma_scale, shrink.result) == (1.0, PASS)


def test_a_model_that_does_not_fit_decides_nothing_it_estimated() -> None:
    bad_fit = _fit(variance_factor=40.0, sigma_scale=math.sqrt(40.0), fits=False, reasons=("gate",))
    far = dict(GOOD, gyro_drift_e=Measured(0.5 * U, 0.001 * U))  # a clear fail otherwise
    v = evaluate(CRIT, far, fit=bad_fit)
    assert [x.result for x in v[:2]] == [INCONCLUSIVE, INCONCLUSIVE]
    assert "the error model does not fit this flight (gate); would be fail" in v[1].reason
    assert v[2].result == PASS  # radial_error_rate is measured, not estimated by the model
    # the fused rule comes first
    assert {x.result for x in evaluate(CRIT, far, fit=bad_fit, solution=FUSED)} == {NOT_APPLICABLE}


def _report(
    solution: SolutionJudgement | None, fit: ModelFit | None, require: bool = False
) -> Report:
    pair = make_pair(duration_s=1200.0)
    vertical = VerticalModel(
        "loop", 0.03, 3e-4, 1e-6, "identified", 1e-3, 1e-5, math.nan, True, "3rd-order loop"
    )
    est = replace(make_estimate(pair), solution=solution, fit=fit, vertical=vertical)
    crit = load_criteria()
    if require:
        crit = replace(crit, require_consistent=True)
    return build_report(
        pair,
        est,
        {"3d": est},
        crit,
        inputs=inputs_from_sources(make_sources()),
        navcert_version="9.9.9",
    )


def test_report_shows_solution_fit_and_both_sigmas() -> None:
    fit = _fit(
        variance_factor=2.25,
        sigma_scale=1.5,
        gated_fraction=0.031,
        excursions={"accel_bias_z": 46.0},
        by_component={"dpos_n_m": 2.0},
        window_s=600.0,
        window_factors=(1.1, 3.4),
        fits=False,
        reasons=("the 5σ gate rejected 3.1 % of the components",),
    )
    r = _report(FUSED, fit)
    assert r.overall == NOT_APPLICABLE
    d = json.loads(json.dumps(report_dict(r)))
    assert set(REQUIRED_KEYS) <= d.keys()
    assert d["overall"] == "not_applicable" and "GNSS-fused" in d["overall_reason"]
    assert {v["result"] for v in d["verdicts"]} == {"not_applicable"}
    assert all("assumes an unaided INS" in v["reason"] for v in d["verdicts"])
    v0 = d["verdicts"][0]
    assert v0["sigma"] == pytest.approx(1.5 * v0["sigma_stated"]) and v0["sigma_scale"] == 1.5
    assert d["solution"] == {
        "kind": "fused",
        "decided_by": "provenance",
        "reasons": list(FUSED.reasons),
        "evidence": {},
    }
    mf = d["model_fit"]
    assert (mf["variance_factor"], mf["tolerance"], mf["fits"]) == (2.25, 1.5, False)
    assert mf["gated_fraction"] == 0.031 and mf["excursions"] == {"accel_bias_z": 46.0}
    assert mf["source"] == "model"
    assert d["vertical_model"]["kind"] == "loop" and d["vertical_model"]["sigma_k3_per_s3"] is None
    kinds = [w["kind"] for w in d["warnings"] if w["stage"] == "report"]
    assert "inconsistent" in kinds  # 2.25 > 1.5
    out = render_outputs(r)
    html = out["report.html"].decode()
    assert 'class="badge not_applicable"' in html and 'id="solution-table"' in html
    assert "46" in html and "3.1 %" in html and "tolerance 1.5" in html
    assert 'id="vertical-table"' in html and "identified" in html
    text = "".join(p.extract_text() for p in pypdf.PdfReader(io.BytesIO(out["report.pdf"])).pages)
    assert "NOT_APPLICABLE" in text and "INS solution" in text
    assert "Does the error model fit the flight?" in text
    summary = summary_text(r)
    assert "INS solution: fused (decided by provenance)" in summary
    assert "overall: NOT_APPLICABLE" in summary and "DOES NOT FIT" in summary


def test_inconsistent_warning_follows_the_factor_not_the_nis_band() -> None:
    # the factory's consistency is "consistent"; NIS band verdicts no longer warn by themselves
    r = _report(FREE, _fit(variance_factor=1.2, sigma_scale=math.sqrt(1.2)))
    assert "inconsistent" not in [w.kind for w in r.warnings if w.stage == "report"]
    assert r.verdicts[0].sigma_scale == pytest.approx(math.sqrt(1.2))
    r = _report(FREE, _fit(variance_factor=1.6, sigma_scale=math.sqrt(1.6)))
    w = [x for x in r.warnings if x.stage == "report" and x.kind == "inconsistent"]
    assert len(w) == 1 and "exceeds the tolerance 1.5" in w[0].message
    # require_consistent keeps working, on the factor
    r = _report(FREE, _fit(variance_factor=1.6, sigma_scale=math.sqrt(1.6)), require=True)
    assert {v.result for v in r.verdicts} == {INCONCLUSIVE}
    r = _report(FREE, _fit(variance_factor=1.2, sigma_scale=math.sqrt(1.2)), require=True)
    assert PASS in {v.result for v in r.verdicts}


def test_without_a_model_fit_the_mean_nis_gives_the_factor() -> None:
    r = _report(None, None)  # the factory: mean NIS 1.02 over 6 dof
    assert r.fit is not None and r.fit_source == "mean NIS"
    assert r.fit.variance_factor == pytest.approx(1.02 / 6)
    assert r.fit.sigma_scale == 1.0 and r.solution is None
    d = report_dict(r)
    assert d["model_fit"]["source"] == "mean NIS" and d["solution"] is None
    assert d["overall"] in ("pass", "fail", "inconclusive")


def test_criteria_file_states_the_kind_and_the_data_test_thresholds() -> None:
    base = {"ins_class": {"gyro_drift": "0.01 deg/h"}}
    c = parse_criteria({**base, "solution": {"kind": "fused", "min_duration": "5 min"}}, "c.toml")
    assert c.solution.stated == "fused" and "c.toml" in c.solution.stated_by
    assert c.solution.min_duration_s == 300.0 and c.solution.bounded_rms_ratio == 3.0
    assert load_criteria().solution.stated is None  # the default file judges it
    assert load_criteria().solution.min_duration_s == 900.0
    for bad, match in (
        ({"kind": "ekf"}, r"key 'solution.kind': 'ekf' is not one of free, corrected, fused"),
        ({"bounded_rms_ratio": -1.0}, r"solution.bounded_rms_ratio': must be positive"),
        ({"min_duration": 900}, r"solution.min_duration': expected a string"),
        ({"window": "5 m"}, r"solution.window'.*dimension length"),
        ({"speed": 1}, r"solution.speed': unknown key"),
    ):
        with pytest.raises(ConfigError, match=match):
            parse_criteria({**base, "solution": bad}, "c.toml")


def test_a_corrected_solution_is_judged_and_the_loop_mismatch_warned() -> None:
    corrected = SolutionJudgement(SolutionKind.CORRECTED, "user", ("the user's statement",))
    r = _report(corrected, _fit())
    assert NOT_APPLICABLE not in {v.result for v in r.verdicts}
    w = [x for x in r.warnings if x.kind == "solution_kind"]
    assert len(w) == 1 and "[loop] is free inertial" in w[0].message
    assert not [x for x in _report(FREE, _fit()).warnings if x.kind == "solution_kind"]
