"""Straight northbound legs in one linked ``.tlog`` (INS on ``time_boot_ms``, SYSTEM_TIME to the
autopilot's UTC, GPS_RAW_INT in the receiver's UTC) through ``process_flight`` and
``navcert batch``, clean and damaged (``sim.damage``): reports, not refusals.

Before the nominal relation (``align.nominal``) every one of these was refused ("the velocity
match is flat"). Flights are simulated in the test (seeded; IMU 50 Hz, INS 10 Hz, reference
5 Hz): 15 minutes for the accuracy check, 6 minutes for the damaged copies and the batch.
Truth: the simulator's flight-mean drifts over the INS epochs and the drift-minus-heading-
rate combinations the data determine (as in ``tests/test_smoother3d_sim.py``). Tolerance 3σ
of the reported σ; the drifts' σ must also stay below the issue's 0.035 °/h.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from estimate.ins3d_model import earth_rates
from navbase.units import DEG_TO_RAD, NS_PER_S, RAD_PER_S_TO_DEG_PER_H
from navcert.batch.catalog import query
from navcert.batch.runner import BatchOptions, run_batch
from navcert.pipeline import ProcessOptions, process_flight
from sim import SimConfig, simulate, write_flight
from sim.damage import boot_clock_jump, corrupt_bursts, truncate

pytestmark = pytest.mark.slow

#: the autopilot's UTC ahead of the receiver's [s] (within align's 50 ms allowance)
UTC_ERROR_S = 0.02
#: the issue's bound on the drifts' σ (60 min; a 15-min flight must not do worse)
MAX_DRIFT_SIGMA_DEG_PER_H = 0.035
OPTIONS = ProcessOptions(model="3d", pdf=False)


def _write(duration_s: float, seed: int, d: Path) -> Path:
    f = simulate(
        SimConfig(
            profile="straight",
            duration_s=duration_s,
            seed=seed,
            imu_rate_hz=50,
            ins_rate_hz=10,
            gnss_rate_hz=5,
            start_heading_deg=0.0,
            clock_drift_ppm=20.0,
        )
    )
    write_flight(f, d, ("tlog",), imu=False, tlog_clock="linked", system_time_error_s=UTC_ERROR_S)
    return d / "flight.tlog"


def _truth(d: Path, t_gps_s: np.ndarray) -> dict[str, float]:
    """Flight-mean drifts [°/h] over the estimate's epochs, and the determined combinations."""
    err = pd.read_parquet(d / "truth_errors.parquet")
    traj = pd.read_parquet(d / "truth_trajectory.parquet")
    t = err["t_gps_ns"].to_numpy(np.int64)
    rows = np.isin(t, np.round(t_gps_s * NS_PER_S).astype(np.int64))
    assert rows.sum() == t_gps_s.size, "truth epochs differ"
    e, tr = err[rows], traj[rows]
    vel = tr[["vel_n_mps", "vel_e_mps", "vel_d_mps"]].to_numpy()
    w_ie, w_en = earth_rates(tr["lat_deg"].to_numpy() * DEG_TO_RAD, tr["alt_m"].to_numpy(), vel)
    w = w_ie + w_en
    psi = e["tilt_d_rad"].to_numpy()
    dn, de = e["gyro_drift_n_radps"].to_numpy(), e["gyro_drift_e_radps"].to_numpy()
    k = RAD_PER_S_TO_DEG_PER_H
    return {
        "gyro_drift_n": float(dn.mean()) * k,
        "gyro_drift_e": float(de.mean()) * k,
        "gyro_drift_n_minus_heading_rate": float(np.mean(dn + w[:, 1] * psi)) * k,
        "gyro_drift_e_minus_heading_rate": float(np.mean(de - w[:, 0] * psi)) * k,
    }


def _kinds(report: dict[str, Any]) -> set[tuple[str, str]]:
    return {(w["stage"], w["kind"]) for w in report["warnings"]}


def test_straight_linked_tlog_gives_a_report_with_honest_drifts(tmp_path: Path) -> None:
    path = _write(900.0, 7, tmp_path / "flight")
    outcome = process_flight(path, None, tmp_path / "out", options=OPTIONS)
    rep = outcome.report
    assert (tmp_path / "out" / "report.json").is_file() and outcome.exit_code in (0, 1, 2)
    a = rep["alignment"]
    assert a["method"] == "nominal_link" and a["sigma_s"] >= 0.05, a
    assert ("align", "clock_unverified") in _kinds(rep)
    t_gps_s = pd.read_parquet(tmp_path / "out" / "estimate.parquet")["t_gps_s"].to_numpy()
    truth = _truth(path.parent, t_gps_s)
    found = {**rep["estimates"], **rep["derived"]}
    bad = {}
    for name, true in truth.items():
        e = found[name]
        assert e["unit"] == "deg/h"
        if abs(e["value"] - true) > 3.0 * e["sigma"]:
            bad[name] = (e["value"], e["sigma"], true)
    assert not bad, f"(value, sigma, truth) beyond 3σ: {bad}"
    for name in ("gyro_drift_n", "gyro_drift_e"):
        assert found[name]["sigma"] <= MAX_DRIFT_SIGMA_DEG_PER_H, found[name]
    # the smoother carried the clock residual from the floored prior: offset truth −20 ms
    off = rep["derived"]["clock_offset_refined"]
    assert abs(off["value"] + UTC_ERROR_S) < 3.0 * off["sigma"], off


@pytest.fixture(scope="module")
def archive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A clean 6-minute linked tlog and three damaged copies of it, one folder each."""
    root = tmp_path_factory.mktemp("linked_archive")
    clean = _write(360.0, 5, root / "clean")
    data = clean.read_bytes()
    damaged = {
        "cut": truncate(data, 0.7),
        "bursts": corrupt_bursts(data, 5, 64, seed=3),
        "jump": boot_clock_jump(data, 0.5, -30.0),
    }
    for name, blob in damaged.items():
        (root / name).mkdir()
        (root / name / "flight.tlog").write_bytes(blob)
    for p in (root / "clean").glob("truth*"):
        p.unlink()  # not log files; the batch would skip them anyway
    return root


#: what each copy's report must name: (stage, kind) among its warnings
DAMAGE = {
    "clean": set(),
    "cut": {("ingest", "truncated")},
    "bursts": {("ingest", "garbage"), ("ingest", "crc")},
    "jump": {("ingest", "non_monotonic"), ("align", "clock_jump"), ("align", "gap")},
}


def test_a_batch_of_damaged_linked_tlogs_reports_and_catalogues_every_one(
    archive: Path, tmp_path: Path
) -> None:
    results = tmp_path / "results"
    s = run_batch(archive, results, BatchOptions(workers=1, model="3d", pdf=False, progress=False))
    assert s.found == 4 and not s.failed, s.failed
    _, rows = query(results, "SELECT flight_id, status FROM flights ORDER BY flight_id")
    ids = dict(rows)
    assert set(ids.values()) == {"ok"} and len(ids) == 4, ids
    for fid in ids:
        name = fid.split("/")[0]
        out = next((results / "flights").glob(f"{name}*"))
        rep = json.loads((out / "report.json").read_text())
        kinds = _kinds(rep)
        assert ("align", "clock_unverified") in kinds, (fid, kinds)
        assert DAMAGE[name] <= kinds, (fid, DAMAGE[name] - kinds)
        assert rep["alignment"]["method"] == "nominal_link"
        sql = f"SELECT count(*) FROM warnings WHERE flight_id = '{fid}' AND kind = '%s'"
        _, w = query(results, sql % "clock_unverified")
        assert w == [(1,)], fid
    jump = next((results / "flights").glob("jump*"))
    msgs = [w["message"] for w in json.loads((jump / "report.json").read_text())["warnings"]]
    assert any("steps by +30.000 s" in m and "stepped back" in m for m in msgs), msgs
