"""WGS-84 geodesy, vectorised: geodetic ↔ ECEF, NED rotations, local NED differences, lever arm.

The radii of curvature are :mod:`navbase.earth`'s (re-exported here).

Shapes: ``llh`` is (n, 3) = latitude [rad], longitude [rad], ellipsoidal height [m];
``xyz_e_m`` is (n, 3) ECEF [m]; ``C_en`` is (n, 3, 3) and rotates NED vectors into ECEF
(``v_e = C_en @ v_n``). Differences are formed in ECEF and rotated into the NED frame at the
reference position, so they are exact (no flat-Earth scaling) at any separation.
"""

from __future__ import annotations

import numpy as np

from navbase.earth import WGS84_B_M, meridian_radius_m, prime_vertical_radius_m
from navbase.units import WGS84_A_M, WGS84_E2

__all__ = [
    "WGS84_B_M",
    "C_en_from_latlon",
    "ecef_from_llh",
    "ecef_from_ned_vec",
    "lever_arm_offsets",
    "llh_from_ecef",
    "meridian_radius_m",
    "ned_difference_m",
    "ned_from_ecef_vec",
    "prime_vertical_radius_m",
]


def ecef_from_llh(llh: np.ndarray) -> np.ndarray:
    """Geodetic (n, 3) [rad, rad, m] → ECEF (n, 3) [m] (closed form)."""
    lat, lon, h = llh[:, 0], llh[:, 1], llh[:, 2]
    n = prime_vertical_radius_m(lat)
    cl = np.cos(lat)
    out = np.empty_like(llh, dtype=np.float64)
    out[:, 0] = (n + h) * cl * np.cos(lon)
    out[:, 1] = (n + h) * cl * np.sin(lon)
    out[:, 2] = (n * (1.0 - WGS84_E2) + h) * np.sin(lat)
    return out


def llh_from_ecef(xyz_e_m: np.ndarray, iterations: int = 4) -> np.ndarray:
    """ECEF (n, 3) [m] → geodetic (n, 3) [rad, rad, m].

    Bowring's starting value refined by fixed-point iterations on latitude; after 4
    iterations the error is far below 1 µm for any height between −10 km and 1000 km.
    """
    x, y, z = xyz_e_m[:, 0], xyz_e_m[:, 1], xyz_e_m[:, 2]
    lon = np.arctan2(y, x)
    p = np.hypot(x, y)
    ep2 = WGS84_E2 / (1.0 - WGS84_E2)
    theta = np.arctan2(z * WGS84_A_M, p * WGS84_B_M)
    lat = np.arctan2(
        z + ep2 * WGS84_B_M * np.sin(theta) ** 3, p - WGS84_E2 * WGS84_A_M * np.cos(theta) ** 3
    )
    for _ in range(iterations):
        n = prime_vertical_radius_m(lat)
        lat = np.arctan2(z + WGS84_E2 * n * np.sin(lat), p)
    n = prime_vertical_radius_m(lat)
    cl, sl = np.cos(lat), np.sin(lat)
    # height formula well conditioned at all latitudes
    h = p * cl + z * sl - WGS84_A_M * WGS84_A_M / n
    out = np.empty_like(xyz_e_m, dtype=np.float64)
    out[:, 0], out[:, 1], out[:, 2] = lat, lon, h
    return out


def C_en_from_latlon(lat_rad: np.ndarray, lon_rad: np.ndarray) -> np.ndarray:
    """Rotation NED → ECEF at each position, (n, 3, 3); columns are the N, E, D unit vectors."""
    sl, cl = np.sin(lat_rad), np.cos(lat_rad)
    so, co = np.sin(lon_rad), np.cos(lon_rad)
    c = np.empty((np.shape(lat_rad)[0], 3, 3))
    c[:, 0, 0], c[:, 0, 1], c[:, 0, 2] = -sl * co, -so, -cl * co
    c[:, 1, 0], c[:, 1, 1], c[:, 1, 2] = -sl * so, co, -cl * so
    c[:, 2, 0], c[:, 2, 1], c[:, 2, 2] = cl, 0.0, -sl
    return c


def ned_from_ecef_vec(C_en: np.ndarray, v_e: np.ndarray) -> np.ndarray:
    """Rotate ECEF vectors (n, 3) into the NED frames given by ``C_en`` (n, 3, 3)."""
    out: np.ndarray = np.matmul(np.swapaxes(C_en, 1, 2), v_e[:, :, None])[:, :, 0]
    return out


def ecef_from_ned_vec(C_en: np.ndarray, v_n: np.ndarray) -> np.ndarray:
    """Rotate NED vectors (n, 3) into ECEF with ``C_en`` (n, 3, 3)."""
    out: np.ndarray = np.matmul(C_en, v_n[:, :, None])[:, :, 0]
    return out


def ned_difference_m(llh_a: np.ndarray, llh_ref: np.ndarray) -> np.ndarray:
    """Position of ``a`` minus position of ``ref`` in the NED frame at ``ref``, (n, 3) [m]."""
    d_e = ecef_from_llh(llh_a) - ecef_from_llh(llh_ref)
    return ned_from_ecef_vec(C_en_from_latlon(llh_ref[:, 0], llh_ref[:, 1]), d_e)


def lever_arm_offsets(
    C_nb: np.ndarray, lever_arm_b_m: np.ndarray, rate_b_radps: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """NED position and velocity of the antenna relative to the INS point.

    ``dpos_n = C_nb · l`` [m] and ``dvel_n = C_nb · (ω_nb × l)`` [m/s], each (n, 3), with
    ``C_nb`` (n, 3, 3), ``l`` (3,) body FRD [m] and ``ω`` (n, 3) body angular rate [rad/s]
    (the INS's measured rate; Earth and transport rates, < 1e-4 rad/s, are neglected: below
    1 mm/s for a lever arm under 10 m). Without a rate the velocity term is zero.
    """
    dpos = np.einsum("nij,j->ni", C_nb, lever_arm_b_m)
    if rate_b_radps is None:
        return dpos, np.zeros_like(dpos)
    w = np.where(np.isfinite(rate_b_radps), rate_b_radps, 0.0)
    dvel = np.einsum("nij,nj->ni", C_nb, np.cross(w, lever_arm_b_m[None, :]))
    return dpos, dvel
