"""Catalog upserts replace a flight's rows atomically; queries are read-only."""

from __future__ import annotations

from pathlib import Path

import pytest

from navcert.batch.catalog import CatalogError, open_catalog, query, upsert_flight


def _record(fid: str, overall: str = "pass", value: float = 0.004) -> dict[str, object]:
    return {
        "flight_id": fid,
        "status": "ok",
        "job_key": "k" + fid,
        "ins_path": f"/a/{fid}.bin",
        "timings_s": {"ingest": 0.1, "align": 0.2},
        "report": {
            "overall": overall,
            "flight": {"start_gps_s": 1.4e9, "duration_s": 600.0},
            "inputs": [
                {"role": "ins", "path": f"/a/{fid}.bin", "sha256": "ab", "format": "dataflash"}
            ],
            "estimates": {"gyro_drift_n": {"value": value, "sigma": 0.001, "unit": "deg/h"}},
            "verdicts": [
                {
                    "criterion": "gyro_drift",
                    "value": value,
                    "sigma": 0.001,
                    "limit": 0.01,
                    "unit": "deg/h",
                    "result": overall,
                }
            ],
            "warnings": [{"stage": "align", "kind": "gap", "message": "one gap"}],
        },
    }


def test_upsert_replaces_rows(tmp_path: Path) -> None:
    with open_catalog(tmp_path) as con:
        upsert_flight(con, _record("F1"))
        upsert_flight(con, _record("F2"))
        upsert_flight(con, _record("F1", overall="fail", value=0.02))
    cols, rows = query(tmp_path, "SELECT flight_id, overall FROM flights ORDER BY flight_id")
    assert cols == ["flight_id", "overall"]
    assert rows == [("F1", "fail"), ("F2", "pass")]
    _, est = query(tmp_path, "SELECT flight_id, value FROM estimates ORDER BY flight_id")
    assert est == [("F1", 0.02), ("F2", 0.004)]
    _, n = query(tmp_path, "SELECT count(*) FROM timings")
    assert n == [(4,)]
    _, w = query(tmp_path, "SELECT stage, kind, message FROM warnings WHERE flight_id = 'F1'")
    assert w == [("align", "gap", "one gap")]


def test_failed_flight_has_a_row(tmp_path: Path) -> None:
    with open_catalog(tmp_path) as con:
        upsert_flight(con, {"flight_id": "bad", "status": "failed", "error": "x.bin: truncated"})
    _, rows = query(tmp_path, "SELECT status, error FROM flights")
    assert rows == [("failed", "x.bin: truncated")]


def test_query_errors_are_clear(tmp_path: Path) -> None:
    with pytest.raises(CatalogError, match="no catalog here"):
        query(tmp_path, "SELECT 1")
    with open_catalog(tmp_path):
        pass
    with pytest.raises(CatalogError, match="query failed"):
        query(tmp_path, "SELECT * FROM nope")
    with pytest.raises(CatalogError, match="statements are not run"):
        query(tmp_path, "DELETE FROM flights")  # read-only


def test_campaign_outliers_use_robust_spread() -> None:
    import numpy as np

    from navcert.batch.campaign import find_outliers

    ids = [f"F{i}" for i in range(6)]
    vals = np.array([0.004, 0.005, 0.0045, 0.0042, 0.0048, 0.02])
    sig = np.full(6, 0.0005)
    out = find_outliers(ids, vals, sig, "gyro_drift_n", "deg/h")
    assert [o.flight_id for o in out] == ["F5"]
    assert out[0].centre == pytest.approx(float(np.median(vals)))
    assert find_outliers(ids[:2], vals[:2], sig[:2], "x", "u") == []  # too few flights
