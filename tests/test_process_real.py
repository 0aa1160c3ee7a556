"""Every real third-party log (PROVENANCE.md, via the ``real_logs`` fixture) either produces a
complete report or is refused with one documented NavcertError that names the input; a
refusal writes nothing."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from navbase.errors import NavcertError
from navcert.pipeline import ProcessOptions, process_flight
from report.jsonout import REQUIRED_KEYS

pytestmark = pytest.mark.slow

REPORT = "report"
TOO_SHORT = r"only \d+ usable reference epochs"
#: relative path -> REPORT, or a regex the refusal must match
EXPECTED: dict[str, str] = {
    "ardupilot_bin/spark404_dataflashlog_log.bin": REPORT,
    "ardupilot_bin/dronekit_la_log171.bin": REPORT,
    "mavlink_tlog/uavlogviewer_vtol_sitl.tlog": REPORT,
    # the bench log whose GPS never had a fix
    "mavlink_tlog/dronekit_la_fs-batt.tlog": r"no GNSS reference stream.*never got a fix",
    # a ground robot: IMU orientation and wheel odometry, no INS position
    "ros1_bag/robot_localization_test1.bag": r"has no position",
    "bad_input/ardupilot_bin_truncated/amc_backend_log_80k.bin": TOO_SHORT,
    "bad_input/ardupilot_bin_truncated/pymavlink_test.BIN": TOO_SHORT,
    "bad_input/ros2_missing_metadata_mcap": r"no metadata\.yaml",
    "bad_input/ros2_missing_metadata_mcap/multiple_files_0.mcap": r"no INS stream",
    "bad_input/ros2_wrong_serialization_sqlite3": r"unsupported serialization format",
    "ros2_conformance_synthetic/talker_mcap": r"no INS stream",
    "ros2_conformance_synthetic/talker_sqlite3": r"no INS stream",
    # PX4 EKF2 output: a report whose verdicts are not_applicable (a GNSS-fused INS)
    "ulog/mcap_ulog2mcap_test_ulog.ulg": REPORT,
    "ulog/pyulog_sample_px4_events_sitl.ulg": REPORT,
}


@pytest.mark.parametrize("rel", sorted(EXPECTED))
def test_real_log_reports_or_refuses_clearly(real_logs: Path, rel: str, tmp_path: Path) -> None:
    path = real_logs / rel
    assert path.exists(), f"{path} listed in PROVENANCE.md is missing"
    out = tmp_path / "out"
    expected = EXPECTED[rel]
    if expected == REPORT:
        outcome = process_flight(path, None, out, options=ProcessOptions(pdf=False))
        rep = json.loads((out / "report.json").read_text())
        assert set(REQUIRED_KEYS) <= rep.keys()
        assert rep["inputs"][0]["path"] == str(path)
        assert outcome.exit_code in (0, 1, 2) and rep["overall"] == outcome.overall
        assert (out / "report.html").stat().st_size > 10_000
        for e in rep["estimates"].values():
            assert e["sigma"] is None or e["sigma"] >= 0
        return
    with pytest.raises(NavcertError) as info:
        process_flight(path, None, out, options=ProcessOptions(pdf=False))
    msg = str(info.value)
    assert re.search(expected, msg), msg
    assert "\n" not in msg
    assert path.name in msg or path.parent.name in msg
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []
