"""The WGS-84 Earth model every stage uses: radii, normal gravity, rates, curvilinear offsets.

Latitudes in radians, heights in metres above the ellipsoid, velocities NED in m/s, rates in
rad/s. Every function works on numpy arrays of matching shape (n,) (vectors (..., 3)) and on
scalars (returning numpy scalars; wrap in ``float`` where a Python float is wanted).

Radii of curvature come in two explicitly named forms: on the ellipsoid
(:func:`meridian_radius_m`, :func:`prime_vertical_radius_m`, :func:`radii_m`) and at a height
(:func:`radii_plus_height_m`: R_M + h, R_N + h, as the navigation equations use them).

Normal gravity: Somigliana's closed form on the ellipsoid (:func:`normal_gravity_mps2`) and
three height models, each named for what it is, each kept because a caller is defined by it:

- :func:`gravity_second_order_mps2` — the WGS-84 second-order free-air series
  g0 (1 − 2h/a (1 + f + m − 2f sin²φ) + 3h²/a²) (NIMA TR8350.2 eq. 4-3): the simulator's truth;
- :func:`gravity_first_order_mps2` — g0 (1 − 2h/a), the spherical first-order term: the 3-D
  error model (its F matrix, and the specific force recovered from velocity);
- :func:`gravity_linear_free_air_mps2` — g0 − 3.086e-6 h, the surveyors' free-air gradient
  (0.3086 mGal/m): the paper's single-channel model.

At 3 km they differ by under 2e-5 m/s² (2 µg), far below any accelerometer bias a flight can
identify; they are kept apart so that no caller's numbers move.
"""

from __future__ import annotations

import numpy as np

from navbase.units import WGS84_A_M, WGS84_E2, WGS84_F, WGS84_OMEGA_IE_RADPS

#: semi-minor axis [m]
WGS84_B_M = WGS84_A_M * np.sqrt(1.0 - WGS84_E2)
#: normal gravity at the equator [m/s²] and Somigliana's constant k (WGS-84)
GRAVITY_EQUATOR_MPS2 = 9.7803253359
SOMIGLIANA_K = 0.00193185265241
#: m = ω²a²b/GM (WGS-84)
WGS84_M = 0.00344978650684
#: free-air gravity gradient [1/s²] (0.3086 mGal/m)
FREE_AIR_GRADIENT_PER_S2 = 3.086e-6


def prime_vertical_radius_m(lat_rad: np.ndarray) -> np.ndarray:
    """N(φ) = a / sqrt(1 − e² sin²φ) [m] on the ellipsoid, same shape as ``lat_rad``."""
    s = np.sin(lat_rad)
    out: np.ndarray = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * s * s)
    return out


def meridian_radius_m(lat_rad: np.ndarray) -> np.ndarray:
    """M(φ) = a (1 − e²) / (1 − e² sin²φ)^1.5 [m] on the ellipsoid, same shape as ``lat_rad``."""
    s = np.sin(lat_rad)
    out: np.ndarray = WGS84_A_M * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s * s) ** 1.5
    return out


def radii_m(lat_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Meridian and prime-vertical radii of curvature (R_M, R_N) [m] on the ellipsoid."""
    return meridian_radius_m(lat_rad), prime_vertical_radius_m(lat_rad)


def radii_plus_height_m(lat_rad: np.ndarray, h_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R_M + h, R_N + h) [m]: the radii at ellipsoidal height ``h_m`` [m]."""
    r_m, r_n = radii_m(lat_rad)
    return r_m + h_m, r_n + h_m


def normal_gravity_mps2(lat_rad: np.ndarray) -> np.ndarray:
    """Somigliana's normal gravity on the ellipsoid [m/s²], same shape as ``lat_rad``."""
    s2 = np.sin(lat_rad) ** 2
    g0: np.ndarray = GRAVITY_EQUATOR_MPS2 * (1.0 + SOMIGLIANA_K * s2) / np.sqrt(1.0 - WGS84_E2 * s2)
    return g0


def gravity_second_order_mps2(lat_rad: np.ndarray, h_m: np.ndarray) -> np.ndarray:
    """Normal gravity [m/s²] (down) at height ``h_m`` [m]: WGS-84's second-order series."""
    s2 = np.sin(lat_rad) ** 2
    h = h_m / WGS84_A_M
    out: np.ndarray = normal_gravity_mps2(lat_rad) * (
        1.0 - 2.0 * h * (1.0 + WGS84_F + WGS84_M - 2.0 * WGS84_F * s2) + 3.0 * h * h
    )
    return out


def gravity_first_order_mps2(lat_rad: np.ndarray, h_m: np.ndarray) -> np.ndarray:
    """Normal gravity [m/s²] at height ``h_m`` [m] with the spherical term: g0 (1 − 2h/a)."""
    out: np.ndarray = normal_gravity_mps2(lat_rad) * (1.0 - 2.0 * h_m / WGS84_A_M)
    return out


def gravity_linear_free_air_mps2(lat_rad: np.ndarray, h_m: np.ndarray) -> np.ndarray:
    """Normal gravity [m/s²] at height ``h_m`` [m] with the free-air gradient: g0 − 3.086e-6 h."""
    out: np.ndarray = normal_gravity_mps2(lat_rad) - FREE_AIR_GRADIENT_PER_S2 * h_m
    return out


def earth_rate_ned_radps(lat_rad: np.ndarray) -> np.ndarray:
    """Earth rate ω_ie in NED [rad/s], shape (..., 3)."""
    lat = np.asarray(lat_rad, dtype=np.float64)
    return np.stack(
        [
            WGS84_OMEGA_IE_RADPS * np.cos(lat),
            np.zeros_like(lat),
            -WGS84_OMEGA_IE_RADPS * np.sin(lat),
        ],
        axis=-1,
    )


def transport_rate_ned_radps(
    lat_rad: np.ndarray, h_m: np.ndarray, vel_ned_mps: np.ndarray, radius_error_m: float = 0.0
) -> np.ndarray:
    """Transport rate ω_en in NED [rad/s], shape (..., 3), for velocity NED (..., 3) [m/s].

    ω_en = (v_E/(R_N+h), −v_N/(R_M+h), −v_E tanφ/(R_N+h)); ``radius_error_m`` [m] is added to
    both radii (an INS running with the paper's wrong Earth radius ΔR).
    """
    r_m, r_n = radii_m(lat_rad)
    r_m = r_m + radius_error_m + h_m
    r_n = r_n + radius_error_m + h_m
    v_n = vel_ned_mps[..., 0]
    v_e = vel_ned_mps[..., 1]
    return np.stack([v_e / r_n, -v_n / r_m, -v_e * np.tan(lat_rad) / r_n], axis=-1)


def curvilinear_offset_ned_m(
    lat_rad: np.ndarray,
    lon_rad: np.ndarray,
    h_m: np.ndarray,
    lat0_rad: np.ndarray,
    lon0_rad: np.ndarray,
    h0_m: np.ndarray,
) -> np.ndarray:
    """Offset of (lat, lon, h) from (lat0, lon0, h0) in curvilinear NED metres, (..., 3).

    δr = ((R_M + h0) δφ, (R_N + h0) cos φ0 δλ, −δh) with the radii at the reference: the error
    the INS error model propagates, not the tangent-plane chord (which differs by δr²/2R, 0.1 m
    at 1 km). A longitude difference beyond ±π is wrapped (across the antimeridian).
    """
    r_m, r_n = radii_m(lat0_rad)
    d_lon = np.asarray(lon_rad - lon0_rad, dtype=np.float64)
    d_lon = np.where(np.abs(d_lon) > np.pi, np.mod(d_lon + np.pi, 2.0 * np.pi) - np.pi, d_lon)
    d_n = (lat_rad - lat0_rad) * (r_m + h0_m)
    d_e = d_lon * (r_n + h0_m) * np.cos(lat0_rad)
    d_d = -(h_m - h0_m)
    return np.stack([d_n, d_e, d_d], axis=-1)


def offset_llh(
    lat_rad: np.ndarray, lon_rad: np.ndarray, h_m: np.ndarray, d_ned_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lat [rad], lon [rad], h [m]) moved by a small NED offset [m] (..., 3); the inverse of
    :func:`curvilinear_offset_ned_m` at the same reference."""
    r_m, r_n = radii_m(lat_rad)
    lat = lat_rad + d_ned_m[..., 0] / (r_m + h_m)
    lon = lon_rad + d_ned_m[..., 1] / ((r_n + h_m) * np.cos(lat_rad))
    h = h_m - d_ned_m[..., 2]
    return lat, lon, h
