"""An EKF-fused INS (the simulator's ``mode="fused"``, an output bounded at the reference's noise)
written in the usual formats never PASSes: by provenance (navcert's marker), and, with the
marker absent or claiming a free INS, by the data test. The user's statement still wins, with
warnings saying what it contradicts.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from ingest import provenance, read_log
from navcert.cli.process_cmd import process
from navcert.pipeline import ProcessOptions, process_flight
from sim import SimConfig, SimFlight, simulate, write_flight

pytestmark = pytest.mark.slow

FORMATS = ("dataflash", "tlog", "mcap", "ros1")
FILES = ("flight.bin", "flight.tlog", "flight.mcap", "flight.bag")


def _with_ins_details(f: SimFlight, details: dict[str, str]) -> SimFlight:
    src = f.combined_log.sources[0]
    others = {
        k: v for k, v in src.details.items() if k not in (provenance.KEY, provenance.REASON_KEY)
    }
    log = replace(f.combined_log, sources=(replace(src, details=others | details),))
    return replace(f, combined_log=log)


@pytest.fixture(scope="module")
def flights(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # long enough (≥ 900 s) for the data test to tell a fused solution from a good free INS
    f = simulate(
        SimConfig(
            profile="racetrack",
            duration_s=1000,
            seed=5,
            imu_rate_hz=50,
            ins_rate_hz=10,
            gnss_rate_hz=2,
            mode="fused",
        )
    )
    d = tmp_path_factory.mktemp("fused")
    write_flight(f, d / "marked", formats=FORMATS, imu=False, truth=False)
    write_flight(_with_ins_details(f, {}), d / "unmarked", formats=("dataflash",), imu=False)
    lie = provenance.statement("free", "a writer that claims a free INS")
    write_flight(_with_ins_details(f, lie), d / "lying", formats=("tlog",), imu=False)
    return d


def _run(path: Path, out: Path, **kw: Any) -> dict[str, Any]:
    outcome = process_flight(path, None, out, options=ProcessOptions(pdf=False, model="3d", **kw))
    assert outcome.exit_code == 2 or kw.get("ins_kind") == "free"
    return outcome.report


def _never_pass(rep: dict[str, Any]) -> None:
    results = [v["result"] for v in rep["verdicts"]]
    assert results and "pass" not in results, results
    assert rep["overall"] == "not_applicable"
    for v in rep["verdicts"]:
        assert v["result"] == "not_applicable" and "assumes an unaided INS" in v["reason"]


def test_the_marker_round_trips_in_every_format(flights: Path) -> None:
    for name in FILES:
        details = read_log(flights / "marked" / name).sources[0].details
        assert details[provenance.KEY] == "fused", name
        assert "written by navcert" in details[provenance.REASON_KEY]
    # a navcert log without the marker: its XKF1/POS are a container, not an ArduPilot EKF
    assert provenance.KEY not in read_log(flights / "unmarked" / "flight.bin").sources[0].details
    lying = read_log(flights / "lying" / "flight.tlog").sources[0].details
    assert lying[provenance.KEY] == "free"


def test_fused_by_provenance_is_not_applicable_exit_2(flights: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    res = CliRunner().invoke(
        process,
        ["--ins", str(flights / "marked" / "flight.bin"), "--out", str(out), "--no-pdf", "-q"],
    )
    assert res.exit_code == 2, res.output
    assert "overall: NOT_APPLICABLE" in res.stdout
    assert "INS solution: fused (decided by provenance)" in res.stdout
    rep = json.loads((out / "report.json").read_text())
    _never_pass(rep)
    assert rep["solution"]["decided_by"] == "provenance"
    assert rep["solution"]["evidence"]["data_bounded"] == 1.0  # the data agree
    html = (out / "report.html").read_text()
    assert "not_applicable" in html and "written by navcert" in html


def test_without_the_marker_the_data_test_decides(flights: Path, tmp_path: Path) -> None:
    rep = _run(flights / "unmarked" / "flight.bin", tmp_path / "out")
    _never_pass(rep)
    sol = rep["solution"]
    assert (sol["kind"], sol["decided_by"]) == ("fused", "data")
    assert sol["evidence"]["rms_ratio"] < 3.0 and sol["evidence"]["duration_s"] >= 900


def test_a_false_free_marker_is_overruled_by_the_data(flights: Path, tmp_path: Path) -> None:
    rep = _run(flights / "lying" / "flight.tlog", tmp_path / "out")
    _never_pass(rep)
    assert rep["solution"]["decided_by"] == "data"
    warned = [w for w in rep["warnings"] if w["kind"] == "solution_kind"]
    assert warned and "STATUSTEXT marker states the INS solution is free" in warned[0]["message"]


def test_the_users_statement_wins_and_is_flagged(flights: Path, tmp_path: Path) -> None:
    rep = _run(flights / "marked" / "flight.tlog", tmp_path / "out", ins_kind="free")
    assert (rep["solution"]["kind"], rep["solution"]["decided_by"]) == ("free", "user")
    warned = " | ".join(w["message"] for w in rep["warnings"] if w["kind"] == "solution_kind")
    assert "provenance says fused" in warned and "data look bounded" in warned
    assert "because the user stated it, against 2 piece(s) of evidence" in rep["overall_reason"]
    # the statement is used, but no unaided-INS criterion may PASS against bounded data
    results = [v["result"] for v in rep["verdicts"]]
    assert "pass" not in results, results
    assert any(
        "stays bounded" in v["reason"] or "stay bounded" in v["reason"] for v in rep["verdicts"]
    )
