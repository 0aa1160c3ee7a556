"""WGS-84 Earth model shared by the truth generator and the simulated INS.

Radii of curvature, normal gravity (Somigliana with the second-order free-air correction),
Earth rate and transport rate in the local NED frame. Every function works on scalars or on
numpy arrays of matching shape (n,); latitudes in radians, heights in metres above the
ellipsoid, velocities NED in m/s, rates in rad/s.

The INS may run with a *wrong* Earth model (the paper's ΔR and Δg): ``radius_error_m`` is
added to both radii of curvature and ``gravity_error_mps2`` to the gravity magnitude.
"""

from __future__ import annotations

import numpy as np

from ingest.units import WGS84_A_M, WGS84_E2, WGS84_F, WGS84_OMEGA_IE_RADPS

#: normal gravity at the equator [m/s²] and Somigliana's constant k (WGS-84)
GRAVITY_EQUATOR_MPS2 = 9.7803253359
SOMIGLIANA_K = 0.00193185265241
#: ω²a²b/GM (WGS-84)
WGS84_M = 0.00344978650684
OMEGA_IE_RADPS = WGS84_OMEGA_IE_RADPS
A_M = WGS84_A_M
E2 = WGS84_E2
F = WGS84_F


def radii_m(lat_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Meridian radius R_M and prime-vertical radius R_N [m] at geodetic latitude [rad]."""
    s2 = np.sin(lat_rad) ** 2
    den = 1.0 - E2 * s2
    r_n = A_M / np.sqrt(den)
    r_m = r_n * (1.0 - E2) / den
    return r_m, r_n


def gravity_mps2(lat_rad: np.ndarray, alt_m: np.ndarray) -> np.ndarray:
    """Normal gravity magnitude [m/s²] (down) at latitude [rad] and ellipsoidal height [m]."""
    s2 = np.sin(lat_rad) ** 2
    g0 = GRAVITY_EQUATOR_MPS2 * (1.0 + SOMIGLIANA_K * s2) / np.sqrt(1.0 - E2 * s2)
    h = alt_m / A_M
    result: np.ndarray = g0 * (1.0 - 2.0 * h * (1.0 + F + WGS84_M - 2.0 * F * s2) + 3.0 * h * h)
    return result


def earth_rate_n(lat_rad: np.ndarray) -> np.ndarray:
    """Earth rate ω_ie in NED [rad/s], shape (..., 3)."""
    lat = np.asarray(lat_rad, dtype=np.float64)
    return np.stack(
        [OMEGA_IE_RADPS * np.cos(lat), np.zeros_like(lat), -OMEGA_IE_RADPS * np.sin(lat)],
        axis=-1,
    )


def transport_rate_n(
    lat_rad: np.ndarray,
    alt_m: np.ndarray,
    vel_ned_mps: np.ndarray,
    radius_error_m: float = 0.0,
) -> np.ndarray:
    """Transport rate ω_en in NED [rad/s], shape (..., 3), for velocity NED (..., 3)."""
    r_m, r_n = radii_m(lat_rad)
    r_m = r_m + radius_error_m + alt_m
    r_n = r_n + radius_error_m + alt_m
    v_n = vel_ned_mps[..., 0]
    v_e = vel_ned_mps[..., 1]
    return np.stack([v_e / r_n, -v_n / r_m, -v_e * np.tan(lat_rad) / r_n], axis=-1)


def ned_offset_m(
    lat_rad: np.ndarray,
    lon_rad: np.ndarray,
    alt_m: np.ndarray,
    lat0_rad: np.ndarray,
    lon0_rad: np.ndarray,
    alt0_m: np.ndarray,
) -> np.ndarray:
    """Small NED offset [m] of (lat, lon, alt) from (lat0, lon0, alt0), shape (..., 3).

    Linearised with the radii at the reference point; exact to well below 1 mm for offsets
    of a few kilometres (the INS − truth errors this is used for).
    """
    r_m, r_n = radii_m(lat0_rad)
    d_n = (lat_rad - lat0_rad) * (r_m + alt0_m)
    d_e = (lon_rad - lon0_rad) * (r_n + alt0_m) * np.cos(lat0_rad)
    d_d = -(alt_m - alt0_m)
    return np.stack([d_n, d_e, d_d], axis=-1)


def offset_llh(
    lat_rad: np.ndarray, lon_rad: np.ndarray, alt_m: np.ndarray, d_ned_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lat, lon, alt) moved by a small NED offset [m] (..., 3); inverse of :func:`ned_offset_m`."""
    r_m, r_n = radii_m(lat_rad)
    lat = lat_rad + d_ned_m[..., 0] / (r_m + alt_m)
    lon = lon_rad + d_ned_m[..., 1] / ((r_n + alt_m) * np.cos(lat_rad))
    alt = alt_m - d_ned_m[..., 2]
    return lat, lon, alt
