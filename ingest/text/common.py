"""Shared pieces of the reference-only readers (RTKLIB ``.pos``, NMEA 0183).

Time constants, the "this file holds only a reference" role check, the file read with its
decoding errors reported, and the ECEF → NED rotation of vectors and covariances (WGS-84).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ingest.errors import EmptyLogError, IngestError, RoleSelectionError
from ingest.roles import RoleOverrides
from navbase.units import NS_PER_S, S_PER_WEEK

#: 1980-01-06T00:00:00 (the GPS epoch) in UNIX ns: GPS time = UNIX time of the same
#: calendar reading minus this (no leap seconds: a GPST calendar date is not UTC)
GPS_EPOCH_UNIX_NS = 315_964_800 * NS_PER_S
NS_PER_WEEK = S_PER_WEEK * NS_PER_S
NS_PER_DAY = 86_400 * NS_PER_S


def check_gnss_only(path: Path, roles: RoleOverrides, what: str) -> None:
    """Raise when the user asks ``path`` (a reference-only file) for an INS or IMU role."""
    for name, asked in (("INS", roles.ins), ("IMU", roles.imu)):
        if asked:
            raise RoleSelectionError(
                path, f"{what} holds only a GNSS reference; it has no {name} ({asked})"
            )


def read_text(path: Path) -> tuple[bytes, str]:
    """The file's bytes and their text (ASCII/UTF-8; other bytes become U+FFFD)."""
    if not path.is_file():
        raise IngestError(path, "not a file")
    raw = path.read_bytes()
    if not raw:
        raise EmptyLogError(path, "file is empty (0 bytes)")
    return raw, raw.decode("utf-8", "replace")


def ned_rotation(lat_deg: np.ndarray, lon_deg: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations ``C_ne`` taking ECEF vectors to the local NED frame."""
    phi, lam = np.radians(lat_deg), np.radians(lon_deg)
    sp, cp, sl, cl = np.sin(phi), np.cos(phi), np.sin(lam), np.cos(lam)
    z = np.zeros_like(phi)
    return np.stack(
        [
            np.stack([-sp * cl, -sp * sl, cp], axis=-1),
            np.stack([-sl, cl, z], axis=-1),
            np.stack([-cp * cl, -cp * sl, -sp], axis=-1),
        ],
        axis=-2,
    )


def ecef_vel_to_ned(v_e: np.ndarray, lat_deg: np.ndarray, lon_deg: np.ndarray) -> np.ndarray:
    """ECEF vectors (n, 3) [any unit] → NED (n, 3) at the given positions."""
    return np.asarray(np.einsum("nij,nj->ni", ned_rotation(lat_deg, lon_deg), v_e))


def ecef_cov_to_ned(c_e: np.ndarray, lat_deg: np.ndarray, lon_deg: np.ndarray) -> np.ndarray:
    """ECEF covariances (n, 3, 3) [m²] → NED (n, 3, 3): ``C_ne Σ C_neᵀ``."""
    r = ned_rotation(lat_deg, lon_deg)
    return np.asarray(np.einsum("nij,njk,nlk->nil", r, c_e, r))
