"""Batch handling of the INS solution kind: the manifest's ``ins_kind``, the job key, the
catalog's solution columns (also in a catalog of an earlier version) and the campaign page,
which leaves GNSS-fused flights out of its trends."""

from __future__ import annotations

from pathlib import Path

import duckdb
import pytest

from navcert.batch.campaign import write_campaign
from navcert.batch.catalog import CATALOG_NAME, open_catalog, query, upsert_flight
from navcert.batch.discover import FlightJob, ManifestError, discover
from navcert.batch.runner import BatchOptions, job_key


def _record(fid: str, kind: str, overall: str, value: float) -> dict[str, object]:
    return {
        "flight_id": fid,
        "status": "ok",
        "report": {
            "overall": overall,
            "overall_reason": f"{overall} because",
            "solution": {"kind": kind, "decided_by": "provenance"},
            "flight": {"start_gps_s": 1.4e9 + len(fid), "duration_s": 600.0},
            "estimates": {"gyro_drift_n": {"value": value, "sigma": 0.001, "unit": "deg/h"}},
            "verdicts": [
                {
                    "criterion": "gyro_drift_n",
                    "value": value,
                    "sigma": 0.002,
                    "sigma_stated": 0.001,
                    "limit": 0.01,
                    "unit": "deg/h",
                    "result": overall,
                    "reason": f"{overall}: the reason",
                }
            ],
        },
    }


def test_manifest_ins_kind_and_job_key(tmp_path: Path) -> None:
    (tmp_path / "a.bin").write_bytes(b"x")
    (tmp_path / "flights.toml").write_text(
        '[[flight]]\nins = "a.bin"\nins_kind = "fused"\n[[flight]]\nid = "b"\nins = "a.bin"\n'
    )
    jobs = {j.flight_id: j for j in discover(tmp_path)}
    assert jobs["a"].ins_kind == "fused" and jobs["b"].ins_kind is None
    plain = BatchOptions(workers=1)
    key = job_key(jobs["b"], plain)
    assert job_key(jobs["b"], BatchOptions(workers=1, ins_kind="free")) != key
    assert job_key(jobs["a"], plain) != job_key(FlightJob("a", jobs["a"].ins), plain)
    (tmp_path / "flights.toml").write_text('[[flight]]\nins = "a.bin"\nins_kind = "ekf"\n')
    with pytest.raises(ManifestError, match="ins_kind 'ekf' is not one of free, corrected"):
        discover(tmp_path)


def test_catalog_and_campaign_know_fused_flights(tmp_path: Path) -> None:
    with open_catalog(tmp_path) as con:
        upsert_flight(con, _record("F1", "free", "pass", 0.004))
        upsert_flight(con, _record("F2", "free", "pass", 0.005))
        upsert_flight(con, _record("F3", "fused", "not_applicable", 0.9))
    _, rows = query(
        tmp_path, "SELECT flight_id, overall, solution_kind FROM flights ORDER BY flight_id"
    )
    assert rows[2] == ("F3", "not_applicable", "fused")
    _, v = query(tmp_path, "SELECT reason, sigma, sigma_stated FROM verdicts WHERE flight_id='F3'")
    assert v == [("not_applicable: the reason", 0.002, 0.001)]
    page = write_campaign(tmp_path).read_text()
    assert "not_applicable" in page
    assert "1 flight(s) with a GNSS-fused INS solution (not applicable) are left out" in page


def test_a_catalog_of_an_earlier_version_gains_the_columns(tmp_path: Path) -> None:
    con = duckdb.connect(str(tmp_path / CATALOG_NAME))
    con.execute(
        "CREATE TABLE verdicts (flight_id VARCHAR, criterion VARCHAR, value DOUBLE, "
        "sigma DOUBLE, limit_value DOUBLE, unit VARCHAR, result VARCHAR)"
    )
    con.execute("INSERT INTO verdicts VALUES ('old', 'tilt', 1, 1, 60, 'arcsec', 'pass')")
    con.close()
    with open_catalog(tmp_path) as c:
        upsert_flight(c, _record("F3", "fused", "not_applicable", 0.9))
    _, rows = query(tmp_path, "SELECT flight_id, result, reason FROM verdicts ORDER BY 1")
    assert rows == [("F3", "not_applicable", "not_applicable: the reason"), ("old", "pass", None)]
