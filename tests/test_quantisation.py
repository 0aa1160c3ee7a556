"""Quantisation of logged integer fields: what the readers record (``Stream.resolution``) and
the variance ``align`` adds to the measurement σ (``align.streams.quantisation_variance``)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from align.streams import quantisation_variance
from ingest import ClockKind, Role, Stream
from ingest.ardupilot.layout import INTEGER_LSB
from ingest.flightlog import RES_COURSE_DEG, RES_GROUND_SPEED_MPS
from ingest.mavlink.streams import GLOBAL_POSITION_INT_RESOLUTION, ins_resolution
from ingest.registry import load_flight
from navbase.units import DEG_TO_RAD

SAMPLE = Path(__file__).resolve().parents[1] / "sample_logs" / "an148_20min"


def stream(resolution: dict[str, float]) -> Stream:
    return Stream(
        Role.GNSS, pd.DataFrame({"t_ns": [0]}), ClockKind.GPS, "gps", "t", resolution=resolution
    )


def test_polar_velocity_quantisation_rotates_with_the_course() -> None:
    res = {RES_GROUND_SPEED_MPS: 0.01, RES_COURSE_DEG: 0.01}
    llh = np.array([[50.0 * DEG_TO_RAD, 0.0, 1000.0]] * 3)
    v = 230.0
    vel = np.array([[v, 0.0, 0.0], [0.0, v, 0.0], [v / math.sqrt(2), v / math.sqrt(2), 0.0]])
    pos, var = quantisation_variance(stream(res), llh, vel)
    along, cross = 0.01**2 / 12, (v * 0.01 * DEG_TO_RAD) ** 2 / 12
    assert math.sqrt(cross) == pytest.approx(0.0116, abs=1e-4)  # 0.04 m/s LSB at 230 m/s
    np.testing.assert_allclose(var[0], [along, cross, 0.0], rtol=1e-12)  # northbound
    np.testing.assert_allclose(var[1], [cross, along, 0.0], rtol=1e-12)  # eastbound
    np.testing.assert_allclose(var[2], [(along + cross) / 2] * 2 + [0.0], rtol=1e-12)
    assert np.all(pos == 0.0)


def test_position_quantisation_in_metres() -> None:
    res = {"lat_deg": 1e-7, "lon_deg": 1e-7, "alt_m": 1e-3, "vel_d_mps": 0.01}
    llh = np.array([[60.0 * DEG_TO_RAD, 0.0, 0.0]])
    pos, vel = quantisation_variance(stream(res), llh, np.full((1, 3), np.nan))
    # 1e-7° at 60°: ~1.116 cm north, half that (cos 60°) and the prime-vertical radius east
    assert math.sqrt(pos[0, 0] * 12) == pytest.approx(0.01116, rel=2e-3)
    assert math.sqrt(pos[0, 1] * 12) == pytest.approx(0.5 * 0.011171, rel=2e-3)
    assert pos[0, 2] == pytest.approx(1e-6 / 12)
    np.testing.assert_allclose(vel[0], [0.0, 0.0, 1e-4 / 12])  # no velocity: no polar term
    assert not np.isnan(vel).any()


def test_no_resolution_adds_nothing() -> None:
    pos, vel = quantisation_variance(stream({}), np.zeros((4, 3)), np.ones((4, 3)))
    assert not pos.any() and not vel.any()


def test_tlog_ins_velocity_quantised_only_without_local_position_ned() -> None:
    gpi = np.zeros(3, dtype=[("time_boot_ms", "<u4")])
    gpi["time_boot_ms"] = [100, 200, 300]
    assert ins_resolution(gpi, None) == GLOBAL_POSITION_INT_RESOLUTION
    lpn = gpi.copy()
    assert "vel_n_mps" not in ins_resolution(gpi, lpn)
    assert ins_resolution(gpi, lpn[:2])["vel_n_mps"] == 0.01  # one epoch keeps the cm/s


def test_dataflash_resolution_from_the_format_characters() -> None:
    assert INTEGER_LSB["L"] == 1e-7 and INTEGER_LSB["e"] == 0.01 and INTEGER_LSB["h"] == 1.0
    assert "f" not in INTEGER_LSB and "d" not in INTEGER_LSB
    log = load_flight(SAMPLE / "flight.bin")
    assert log.ins is not None and log.gnss is not None
    # GPS: Lat/Lng 'L' (1e-7°), Alt 'e' (cm); Spd, GCrs, VZ are floats
    assert log.gnss.resolution == {"lat_deg": 1e-7, "lon_deg": 1e-7, "alt_m": 0.01}
    # INS: POS Lat/Lng 'L', Alt 'f'; XKF1 velocities 'f'
    assert log.ins.resolution == {"lat_deg": 1e-7, "lon_deg": 1e-7}


def test_float_formats_have_no_resolution() -> None:
    log = load_flight(SAMPLE / "flight.mcap")
    assert log.ins is not None and log.gnss is not None
    assert not log.ins.resolution and not log.gnss.resolution
