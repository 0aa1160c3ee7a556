"""NMEA 0183 sentences → columns, in bulk (one pandas string split per sentence type).

Field tables (NMEA 0183 v4.10; talker any of GP/GN/GL/GA/GB/BD/GQ):

GGA  ``hhmmss.ss, ddmm.mmmm, N|S, dddmm.mmmm, E|W, quality, sats, hdop, alt, M, sep, M,
     age, station`` — quality 0 invalid → no fix (1), 1 GPS → 3-D (3), 2 DGPS → DGPS (4),
     3 PPS → 3-D, 4 RTK fixed → 6, 5 RTK float → 5, 6 dead reckoning, 7 manual, 8 simulated
     → no fix (1) (MAVLink ``GPS_FIX_TYPE``); ``alt`` [m] above mean sea level; ``sep`` (geoid
     separation [m]) → ``geoid_sep_m``; ``age`` → ``diff_age_s``.
GST  ``hhmmss.ss, rms, σ major, σ minor, orientation, σ lat, σ lon, σ alt`` [m, 1σ] →
     ``sigma_n_m``, ``sigma_e_m``, ``sigma_h_m = √((σlat² + σlon²)/2)``, ``sigma_v_m``.
RMC  ``hhmmss.ss, A|V, lat, N|S, lon, E|W, speed kn, course °true, ddmmyy, …`` → date,
     horizontal velocity (``V``: not valid, no velocity).
VTG  ``course °true, T, course °mag, M, speed kn, N, speed km/h, K, mode`` (no time: it
     belongs to the epoch of the timed sentence before it) → horizontal velocity.
ZDA  ``hhmmss.ss, dd, mm, yyyy, zone h, zone min`` → date.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ingest.flightlog import FIX_3D, FIX_DGPS, FIX_NO_FIX, FIX_RTK_FIXED, FIX_RTK_FLOAT

KNOT_TO_MPS = 1852.0 / 3600.0
KMH_TO_MPS = 1.0 / 3.6
GGA_QUALITY_TO_FIX = {0: FIX_NO_FIX, 1: FIX_3D, 2: FIX_DGPS, 3: FIX_3D, 4: FIX_RTK_FIXED}
GGA_QUALITY_TO_FIX |= {5: FIX_RTK_FLOAT}
SENTENCES = ("GGA", "GST", "RMC", "VTG", "ZDA")


def checksum(body: str) -> int:
    """NMEA checksum of a sentence body (the characters between ``$`` and ``*``)."""
    x = 0
    for b in body.encode("latin-1"):
        x ^= b
    return x


def fields(bodies: pd.Series, n: int) -> pd.DataFrame:
    """Comma-separated fields 1..n of sentence bodies (``GPGGA,…`` without ``$``/checksum)."""
    if not len(bodies):
        return pd.DataFrame({k: pd.Series([], dtype=object) for k in range(1, n + 1)})
    f = bodies.str.split(",", expand=True)
    f = f.reindex(columns=range(n + 1))
    return f.iloc[:, 1:].fillna("").astype(str)


def num(s: pd.Series) -> np.ndarray:
    """Numbers of a string column; empty or malformed fields → NaN."""
    return pd.to_numeric(s.replace("", np.nan), errors="coerce").to_numpy(np.float64)


def tod_ms(s: pd.Series) -> np.ndarray:
    """``hhmmss.ss`` → ms of the UTC day (float, NaN when malformed)."""
    v = num(s)
    hh, rest = np.floor(v / 10000), np.mod(v, 10000)
    mm, ss = np.floor(rest / 100), np.mod(rest, 100)
    ok = (hh < 24) & (mm < 60) & (ss < 61)
    return np.where(ok, np.round((hh * 3600 + mm * 60 + ss) * 1000), np.nan)


def angle(value: pd.Series, hemi: pd.Series, neg: str) -> np.ndarray:
    """``(d)ddmm.mmmm`` + hemisphere letter → signed degrees."""
    v = num(value)
    deg = np.floor(v / 100) + np.mod(v, 100) / 60.0
    return np.where(hemi.str.strip() == neg, -deg, np.where(hemi.str.strip() == "", np.nan, deg))


def gga(b: pd.Series) -> dict[str, np.ndarray]:
    f = fields(b, 14)
    q = num(f[6])
    fix = np.array([GGA_QUALITY_TO_FIX.get(int(x), FIX_NO_FIX) if x == x else 0 for x in q])
    return {
        "tod_ms": tod_ms(f[1]),
        "lat_deg": angle(f[2], f[3], "S"),
        "lon_deg": angle(f[4], f[5], "W"),
        "gga_quality": np.nan_to_num(q, nan=-1).astype(np.int64),
        "fix_type": fix.astype(np.int64),
        "num_sats": num(f[7]),
        "hdop": num(f[8]),
        "alt_m": num(f[9]),
        "geoid_sep_m": num(f[11]),
        "diff_age_s": num(f[13]),
    }


def gst(b: pd.Series) -> dict[str, np.ndarray]:
    f = fields(b, 8)
    sn, se = num(f[6]), num(f[7])
    return {
        "tod_ms": tod_ms(f[1]),
        "sigma_n_m": sn,
        "sigma_e_m": se,
        "sigma_h_m": np.sqrt((sn**2 + se**2) / 2),
        "sigma_v_m": num(f[8]),
    }


def _ddmmyy(s: pd.Series) -> np.ndarray:
    """``ddmmyy`` → days since 1970-01-01 (NaN when malformed); years 80-99 → 19xx."""
    v = num(s)
    dd, mm, yy = np.floor(v / 10000), np.mod(np.floor(v / 100), 100), np.mod(v, 100)
    year = np.where(yy >= 80, 1900 + yy, 2000 + yy)
    return _days(year, mm, dd)


def _days(year: np.ndarray, month: np.ndarray, day: np.ndarray) -> np.ndarray:
    ok = np.isfinite(year + month + day) & (month >= 1) & (month <= 12) & (day >= 1)
    ok &= day <= 31
    frame = pd.DataFrame(
        {
            "year": np.where(ok, year, 1970),
            "month": np.where(ok, month, 1),
            "day": np.where(ok, day, 1),
        }
    ).astype(np.int64)
    d = pd.to_datetime(frame, errors="coerce").to_numpy("datetime64[D]").astype(np.float64)
    return np.where(ok, d, np.nan)


def _velocity(speed_mps: np.ndarray, course_deg: np.ndarray) -> dict[str, np.ndarray]:
    # a receiver at rest often leaves the course empty: the velocity is still zero
    c = np.radians(np.where(np.isnan(course_deg) & (speed_mps == 0), 0.0, course_deg))
    return {"vel_n_mps": speed_mps * np.cos(c), "vel_e_mps": speed_mps * np.sin(c)}


def rmc(b: pd.Series) -> dict[str, np.ndarray]:
    f = fields(b, 12)
    valid = f[2].str.strip() == "A"
    speed = np.where(valid, num(f[7]) * KNOT_TO_MPS, np.nan)
    return {"tod_ms": tod_ms(f[1]), "day": _ddmmyy(f[9]), **_velocity(speed, num(f[8]))}


def vtg(b: pd.Series) -> dict[str, np.ndarray]:
    f = fields(b, 9)
    kmh, kn = num(f[7]), num(f[5])
    speed = np.where(np.isfinite(kmh), kmh * KMH_TO_MPS, kn * KNOT_TO_MPS)
    speed = np.where(f[9].str.strip() == "N", np.nan, speed)  # mode N: data not valid
    return _velocity(speed, num(f[1]))


def zda(b: pd.Series) -> dict[str, np.ndarray]:
    f = fields(b, 6)
    return {"tod_ms": tod_ms(f[1]), "day": _days(num(f[4]), num(f[3]), num(f[2]))}


DECODERS = {"GGA": gga, "GST": gst, "RMC": rmc, "VTG": vtg, "ZDA": zda}
