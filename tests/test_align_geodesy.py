"""WGS-84 geodesy against known values and against pymap3d (an independent implementation)."""

from __future__ import annotations

import numpy as np
import pymap3d
import pytest
from scipy.spatial.transform import Rotation

from align.geodesy import (
    WGS84_B_M,
    C_en_from_latlon,
    ecef_from_llh,
    lever_arm_offsets,
    llh_from_ecef,
    ned_difference_m,
)
from navbase.units import DEG_TO_RAD, WGS84_A_M

# (lat °, lon °, h m) → ECEF m: closed-form corner cases
KNOWN = [
    ((0.0, 0.0, 0.0), (WGS84_A_M, 0.0, 0.0)),
    ((0.0, 90.0, 0.0), (0.0, WGS84_A_M, 0.0)),
    ((0.0, 180.0, 100.0), (-(WGS84_A_M + 100.0), 0.0, 0.0)),
    ((90.0, 0.0, 0.0), (0.0, 0.0, WGS84_B_M)),
    ((-90.0, 0.0, 10.0), (0.0, 0.0, -(WGS84_B_M + 10.0))),
]


@pytest.mark.parametrize(("llh_deg", "xyz"), KNOWN)
def test_ecef_known_values(llh_deg: tuple[float, float, float], xyz: tuple[float, ...]) -> None:
    llh = np.array([[llh_deg[0] * DEG_TO_RAD, llh_deg[1] * DEG_TO_RAD, llh_deg[2]]])
    assert np.allclose(ecef_from_llh(llh)[0], xyz, atol=1e-6)


def _random_llh(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.stack(
        [
            rng.uniform(-89.9, 89.9, n) * DEG_TO_RAD,
            rng.uniform(-180, 180, n) * DEG_TO_RAD,
            rng.uniform(-5_000, 100_000, n),
        ],
        axis=1,
    )


def test_ecef_agrees_with_pymap3d_and_round_trips() -> None:
    llh = _random_llh(500, 1)
    x = ecef_from_llh(llh)
    ref = np.stack(pymap3d.geodetic2ecef(llh[:, 0], llh[:, 1], llh[:, 2], deg=False), axis=1)
    assert np.max(np.abs(x - ref)) < 1e-6  # m
    back = llh_from_ecef(x)
    assert np.max(np.abs(back[:, :2] - llh[:, :2])) < 1e-12  # rad (< 0.01 mm)
    assert np.max(np.abs(back[:, 2] - llh[:, 2])) < 1e-6  # m
    lat, _lon, h = pymap3d.ecef2geodetic(x[:, 0], x[:, 1], x[:, 2], deg=False)
    assert np.max(np.abs(back[:, 0] - lat)) < 1e-11 and np.max(np.abs(back[:, 2] - h)) < 1e-5


def test_ned_difference_agrees_with_pymap3d_up_to_300_km() -> None:
    """Exact at any separation: ECEF difference rotated into NED at the reference point."""
    rng = np.random.default_rng(2)
    ref = _random_llh(300, 3)
    ref[:, 2] = rng.uniform(0, 12_000, 300)
    other = ref + np.stack(
        [
            rng.uniform(-2.7, 2.7, 300) * DEG_TO_RAD,
            rng.uniform(-2.7, 2.7, 300) * DEG_TO_RAD,
            rng.uniform(-500, 500, 300),
        ],
        axis=1,
    )
    d = ned_difference_m(other, ref)
    n, e, dd = pymap3d.geodetic2ned(
        other[:, 0], other[:, 1], other[:, 2], ref[:, 0], ref[:, 1], ref[:, 2], deg=False
    )
    assert np.max(np.abs(d - np.stack([n, e, dd], axis=1))) < 1e-3  # 1 mm
    # the curvature is in it: 100 km due north at the same height drops ~785 m below the plane
    lat0 = 45 * DEG_TO_RAD
    r_m = 6_367_000.0
    a = np.array([[lat0, 0.0, 0.0]])
    b = np.array([[lat0 + 100_000.0 / r_m, 0.0, 0.0]])
    down = ned_difference_m(b, a)[0, 2]
    assert 700 < down < 850


def test_C_en_is_a_rotation_with_ned_axes() -> None:
    llh = _random_llh(50, 4)
    C = C_en_from_latlon(llh[:, 0], llh[:, 1])
    assert np.allclose(np.einsum("nji,njk->nik", C, C), np.eye(3), atol=1e-14)
    assert np.allclose(np.linalg.det(C), 1.0)
    # at 0°, 0°: north = +z, east = +y, down = −x in ECEF
    C0 = C_en_from_latlon(np.zeros(1), np.zeros(1))[0]
    assert np.allclose(C0, [[0, 0, -1], [0, 1, 0], [1, 0, 0]])


def test_lever_arm_position_and_velocity() -> None:
    # heading east (yaw 90°), level; antenna 2 m forward and 1 m up (z = −1 in FRD)
    C = Rotation.from_euler("ZYX", [[np.pi / 2, 0.0, 0.0]]).as_matrix()
    lever = np.array([2.0, 0.0, -1.0])
    rate = np.array([[0.0, 0.0, 0.1]])  # yawing right at 0.1 rad/s
    dp, dv = lever_arm_offsets(C, lever, rate)
    assert np.allclose(dp[0], [0.0, 2.0, -1.0], atol=1e-12)
    # ω × l = (0, 0.2, 0) body (to the right) → south when heading east
    assert np.allclose(dv[0], [-0.2, 0.0, 0.0], atol=1e-12)
    _, dv0 = lever_arm_offsets(C, lever, None)
    assert np.all(dv0 == 0)
