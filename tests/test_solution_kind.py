"""The kind of INS solution, judged before any verdict: user statement, provenance, data test.

The pairs are built by hand (tests/test_report_factory.py): a free-inertial channel whose
differences grow (drift and bias), or the reference noise alone (an INS that follows the
reference: bounded), with the provenance the readers would record.
"""

from __future__ import annotations

from dataclasses import replace

import pytest
from test_report_factory import make_pair

from align.pair import AlignedPair
from estimate.errors import EstimationError
from estimate.result import EstimateWarningKind, SolutionKind
from estimate.solution import (
    BOUNDED,
    GROWING,
    INCONCLUSIVE,
    SolutionOptions,
    data_test,
    judge_solution,
    provenance_of,
)
from ingest import provenance
from ingest.flightlog import SourceInfo


def _with_provenance(pair: AlignedPair, kind: str | None) -> AlignedPair:
    details = provenance.statement(kind, f"test: {kind}") if kind else {}
    src = SourceInfo("/x/flight.bin", "dataflash", 1, 1.0, {}, {"ins": "XKF1"}, details=details)
    return replace(pair, sources=(src,))


@pytest.fixture(scope="module")
def growing() -> AlignedPair:
    return make_pair(duration_s=1800.0, drift_degph=0.01, bias_ug=50.0)


@pytest.fixture(scope="module")
def bounded() -> AlignedPair:
    return make_pair(duration_s=1800.0, drift_degph=0.0, bias_ug=0.0)


def test_data_test_tells_bounded_from_growing(growing: AlignedPair, bounded: AlignedPair) -> None:
    g = data_test(growing, SolutionOptions())
    assert g.outcome == GROWING
    assert g.evidence["rms_ratio"] > 10 and g.evidence["growth_ratio"] > 2
    b = data_test(bounded, SolutionOptions())
    assert b.outcome == BOUNDED
    assert b.evidence["rms_ratio"] == pytest.approx(1.0, abs=0.1)  # σ 0.5 m noise only
    assert b.evidence["sigma_ref_h_m"] == pytest.approx(0.5)
    assert b.evidence["limit_min_duration_s"] == 900.0
    # the same noise-level flight, 10 min long: a good free INS would not have grown yet
    short = make_pair(duration_s=600.0, drift_degph=0.0, bias_ug=0.0)
    s = data_test(short, SolutionOptions())
    assert s.outcome == INCONCLUSIVE and "shorter than 900 s" in s.reason
    # the thresholds are the configuration's
    assert data_test(short, SolutionOptions(min_duration_s=300.0)).outcome == BOUNDED


def test_without_statement_or_provenance_the_data_decide(
    growing: AlignedPair, bounded: AlignedPair
) -> None:
    j, w = judge_solution(growing)
    assert (j.kind, j.decided_by, w) == (SolutionKind.FREE, "data", ())
    j, w = judge_solution(bounded)
    assert (j.kind, j.decided_by) == (SolutionKind.FUSED, "data")
    assert j.reasons[0].startswith("the data: ") and "bounded" in j.reasons[0]
    short = make_pair(duration_s=600.0, drift_degph=0.0, bias_ug=0.0)
    j, _ = judge_solution(short)
    assert (j.kind, j.decided_by) == (SolutionKind.FREE, "default")
    assert "--ins-kind" in j.reasons[0]


def test_fused_provenance_stands_whatever_the_data(growing: AlignedPair) -> None:
    j, w = judge_solution(_with_provenance(growing, "fused"))
    assert (j.kind, j.decided_by, w) == (SolutionKind.FUSED, "provenance", ())
    assert j.reasons[0] == "provenance: test: fused"
    assert any("by definition" in r for r in j.reasons)


def test_bounded_data_override_a_free_marker_not_a_corrected_one(bounded: AlignedPair) -> None:
    j, w = judge_solution(_with_provenance(bounded, "free"))
    assert (j.kind, j.decided_by) == (SolutionKind.FUSED, "data")
    assert len(w) == 1 and w[0].kind == EstimateWarningKind.SOLUTION_KIND
    assert "free-inertial" in w[0].message
    j, w = judge_solution(_with_provenance(bounded, "corrected"))
    assert (j.kind, j.decided_by, w) == (SolutionKind.CORRECTED, "provenance", ())


def test_the_statement_wins_and_a_contradiction_is_a_warning(
    growing: AlignedPair, bounded: AlignedPair
) -> None:
    opts = SolutionOptions(stated="free", stated_by="--ins-kind")
    j, w = judge_solution(_with_provenance(bounded, "fused"), opts)
    assert (j.kind, j.decided_by) == (SolutionKind.FREE, "user")
    assert "--ins-kind" in j.reasons[0]
    msgs = " | ".join(x.message for x in w)
    assert "provenance says fused" in msgs and "data look bounded" in msgs
    j, w = judge_solution(growing, SolutionOptions(stated="fused"))
    assert j.kind == SolutionKind.FUSED and "data look growing" in w[0].message
    j, w = judge_solution(growing, SolutionOptions(stated="free"))
    assert (j.kind, w) == (SolutionKind.FREE, ())


def test_options_are_checked() -> None:
    with pytest.raises(EstimationError, match="unknown INS kind 'ekf'"):
        SolutionOptions(stated="ekf")
    with pytest.raises(EstimationError, match="min_duration_s must be positive"):
        SolutionOptions(min_duration_s=0.0)


def test_provenance_of_prefers_the_ins_file() -> None:
    gnss = SourceInfo("g", "tlog", 1, 1.0, {}, {"gnss": "GPS_RAW_INT"}, details={})
    ins = SourceInfo("i", "dataflash", 1, 1.0, {}, {"ins": "XKF1"}, details={})
    assert provenance_of((gnss, ins)) is None
    ins = replace(ins, details=provenance.statement("fused", "XKF1"))
    assert provenance_of((gnss, ins)) == (SolutionKind.FUSED, "XKF1")


def test_provenance_rules_per_format() -> None:
    fused = provenance.FUSED
    assert provenance.dataflash("XKF1+POS+XKQ", [], False)[provenance.KEY] == fused
    assert provenance.dataflash("NKF1/NKF6+POS", [], False)[provenance.KEY] == fused
    assert "EKF2 output" in provenance.dataflash("NKF1", [], False)[provenance.REASON_KEY]
    # navcert's own log: the message type is its container; only its marker speaks
    assert provenance.dataflash("XKF1+POS", ["navcert: clock=utc"], True) == {}
    marked = provenance.dataflash("XKF1+POS", ["navcert: ins_solution=free"], True)
    assert (
        marked[provenance.KEY] == "free" and "written by navcert" in marked[provenance.REASON_KEY]
    )
    gpi = "GLOBAL_POSITION_INT+ATTITUDE"
    assert provenance.tlog(gpi, "MAV_AUTOPILOT_PX4", [])[provenance.KEY] == fused
    assert provenance.tlog(gpi, "MAV_AUTOPILOT_ARDUPILOTMEGA", [])[provenance.KEY] == fused
    assert provenance.tlog(gpi, "MAV_AUTOPILOT_GENERIC", []) == {}
    assert provenance.tlog(gpi, "MAV_AUTOPILOT_PX4", ["navcert: ins_solution=corrected"]) == {
        provenance.KEY: "corrected",
        provenance.REASON_KEY: provenance.tlog(gpi, "", ["navcert: ins_solution=corrected"])[
            provenance.REASON_KEY
        ],
    }
    ros = provenance.ros
    assert ros(["/odometry/filtered"], {}, {}, None)[provenance.KEY] == fused
    r = ros(["/pose"], {"/pose": "/ekf_se_map"}, {"/pose": "map"}, None)
    assert r[provenance.KEY] == fused and "'/ekf_se_map'" in r[provenance.REASON_KEY]
    assert "frame 'map'" in r[provenance.REASON_KEY]
    assert ros(["/mavros/global_position/global"], {}, {}, None)[provenance.KEY] == fused
    assert ros(["/ins/fix", "/ins/velocity"], {"/ins/fix": "/novatel"}, {}, None) == {}
    assert ros(["/odometry/filtered"], {}, {}, {"streams": {}}) == {}  # navcert wrote it
    assert ros(["/ins/fix"], {}, {}, {"streams": {}, "ins_solution": "fused"})[provenance.KEY] == (
        fused
    )
    with pytest.raises(ValueError, match="unknown INS solution kind"):
        provenance.statement("ekf", "x")
