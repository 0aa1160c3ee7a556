"""Real ArduPilot logs (``../shared/real_logs``, NAVCERT_REAL_LOGS): their INS is the autopilot's
EKF, which fuses the GPS it is judged against. For every ArduPilot ``.bin`` / ``.tlog`` there
that can be processed: no PASS on the tilt, accelerometer-bias or drift criteria, the report
says why (the provenance), and the overall result is ``not_applicable`` (exit status 2)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ingest import read_log
from navbase.errors import NavcertError
from navcert.pipeline import ProcessOptions, process_flight

pytestmark = pytest.mark.slow

SUFFIXES = {".bin", ".tlog", ".log"}
UNAIDED_KEYS = {"tilt", "accel_bias", "gyro_drift", "accel_bias_body", "gyro_bias_body"}
#: the ArduPilot logs of PROVENANCE.md that give a report (the others are refused, as
#: tests/test_process_real.py checks); any ArduPilot log added there is judged too
EXPECTED_REPORTS = {
    "ardupilot_bin/spark404_dataflashlog_log.bin",
    "ardupilot_bin/dronekit_la_log171.bin",
    "mavlink_tlog/uavlogviewer_vtol_sitl.tlog",
}


def _ardupilot_logs(root: Path) -> list[Path]:
    out = []
    for p in sorted(root.rglob("*")):
        if not p.is_file() or p.suffix.lower() not in SUFFIXES:
            continue
        try:
            src = read_log(p).sources[0]
        except NavcertError:
            continue
        ardupilot = src.format == "dataflash" or "ARDUPILOT" in src.details.get("autopilot", "")
        if ardupilot:
            out.append(p)
    return out


def test_real_ardupilot_ekf_solutions_never_pass_unaided_criteria(
    real_logs: Path, tmp_path: Path
) -> None:
    logs = _ardupilot_logs(real_logs)
    assert logs, f"no ArduPilot log under {real_logs}"
    reported = set()
    for i, path in enumerate(logs):
        out = tmp_path / f"out{i}"
        try:
            outcome = process_flight(path, None, out, options=ProcessOptions(pdf=False))
        except NavcertError:
            continue  # refused with one clear line (tests/test_process_real.py)
        rel = path.relative_to(real_logs).as_posix()
        reported.add(rel)
        rep = json.loads((out / "report.json").read_text())
        assert rep["solution"]["kind"] == "fused", rel
        assert rep["solution"]["decided_by"] == "provenance", rel
        assert "ArduPilot" in rep["solution"]["reasons"][0], rel
        judged = [v for v in rep["verdicts"] if v["key"] in UNAIDED_KEYS]
        assert judged, rel
        for v in judged:
            assert v["result"] != "pass", (rel, v)
            assert v["result"] == "not_applicable", (rel, v)
            assert "GNSS-fused (decided by provenance" in v["reason"], (rel, v)
        assert rep["overall"] == "not_applicable" and outcome.exit_code == 2, rel
        assert "GNSS-fused" in rep["overall_reason"] and "ArduPilot" in rep["overall_reason"]
        html = (out / "report.html").read_text()
        assert 'id="solution-table"' in html and "already fuses the GPS" in html
    assert reported >= EXPECTED_REPORTS, reported
