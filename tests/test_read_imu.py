"""``RoleOverrides(read_imu=False)``: every reader leaves the raw IMU unread, and the INS and
GNSS streams (and the aligned pair) are the same as when it is read; ``navcert process``
reads the IMU only when the run names it."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

import sim
from align import align
from ingest import FlightLog, RoleOverrides, load_flight
from navcert.pipeline import ProcessOptions, run_config
from navcert.stages import ingest_align

ROOT = Path(__file__).resolve().parents[1]
REAL = Path(os.environ.get("NAVCERT_REAL_LOGS", ROOT.parent / "shared" / "real_logs"))


@pytest.fixture(scope="module")
def with_imu(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A 4-minute flight with its raw IMU, in every flight format."""
    cfg = sim.SimConfig(
        profile="racetrack", duration_s=240.0, seed=3, imu_rate_hz=50.0, ins_rate_hz=10.0,
        gnss_rate_hz=2.0, clock_offset_s=1.5,
    )  # fmt: skip
    out = tmp_path_factory.mktemp("imu")
    paths = sim.write_flight(sim.simulate(cfg), out, sim.FLIGHT_FORMATS, truth=False)
    return {p.name: p for p in paths}


def _same(a: pd.DataFrame | None, b: pd.DataFrame | None) -> None:
    assert (a is None) == (b is None)
    if a is not None and b is not None:
        pd.testing.assert_frame_equal(a, b)


def _check(path: Path) -> FlightLog:
    full = load_flight(path)
    lean = load_flight(path, ins_roles=RoleOverrides(read_imu=False))
    assert full.imu is not None and len(full.imu) > 0
    assert lean.imu is None
    assert "imu" not in lean.sources[0].roles
    _same(full.ins.data if full.ins else None, lean.ins.data if lean.ins else None)
    _same(full.gnss.data if full.gnss else None, lean.gnss.data if lean.gnss else None)
    assert len(full.clock_links) == len(lean.clock_links)
    for x, y in zip(full.clock_links, lean.clock_links, strict=True):
        for f in dataclasses.fields(x):
            u, v = getattr(x, f.name), getattr(y, f.name)
            assert np.array_equal(u, v) if isinstance(u, np.ndarray) else u == v, f.name
    return full


@pytest.mark.parametrize("fmt", sim.FLIGHT_FORMATS)
def test_reader_leaves_the_imu_unread(with_imu: dict[str, Path], fmt: str) -> None:
    (path,) = [p for p in with_imu.values() if _format_of(p) == fmt]
    full = _check(path)
    a = align(full)
    b = align(load_flight(path, ins_roles=RoleOverrides(read_imu=False)))
    for name in ("t_gps_ns", "dpos_ned_m", "dvel_ned_mps", "C_nb", "fsp_b_mps2", "valid"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def _format_of(path: Path) -> str:
    from ingest import detect_format

    return detect_format(path)


def test_real_ulog_without_imu() -> None:
    if not REAL.is_dir():
        pytest.skip(f"real logs not present at {REAL} (set NAVCERT_REAL_LOGS)")
    _check(REAL / "ulog" / "pyulog_sample_px4_events_sitl.ulg")


@pytest.mark.parametrize("named", [False, True])
def test_process_reads_imu_only_when_named(
    named: bool, with_imu: dict[str, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    import ingest

    cfg = run_config(None, ProcessOptions(pdf=False))
    if named:
        cfg = dataclasses.replace(cfg, roles=RoleOverrides(imu=("IMU",)))
    seen: list[RoleOverrides] = []
    real = ingest.load_flight

    def spy(*args: Any, **kw: Any) -> Any:
        seen.append(kw["ins_roles"])
        return real(*args, **kw)

    monkeypatch.setattr(ingest, "load_flight", spy)
    front = ingest_align(cfg, with_imu["flight.bin"], None, False, "flight", None)
    assert [r.read_imu for r in seen] == [named]
    assert front.pair is not None and len(front.pair) > 0


def test_real_bag_whose_imu_topic_is_also_the_ins_attitude() -> None:
    """robot_localization's bag takes the INS attitude from ``/imu/data``, its raw IMU topic:
    left unread as the IMU, the topic still gives the INS its attitude (the same frame)."""
    if not REAL.is_dir():
        pytest.skip(f"real logs not present at {REAL} (set NAVCERT_REAL_LOGS)")
    path = REAL / "ros1_bag" / "robot_localization_test1.bag"
    full = _check(path)
    assert (
        "/imu/data" in full.sources[0].roles["ins"] and full.sources[0].roles["imu"] == "/imu/data"
    )
    lean = load_flight(path, ins_roles=RoleOverrides(read_imu=False))
    assert lean.sources[0].roles["ins"] == full.sources[0].roles["ins"]
    assert lean.warnings == full.warnings
