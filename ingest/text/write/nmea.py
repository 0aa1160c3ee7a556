"""Write a FlightLog's GNSS stream as NMEA 0183: GGA + GST + RMC per epoch (GN talker).

The stream must be on a UTC clock (NMEA carries UTC; ingest has no leap-second table, so a
GPS-time stream is converted by the caller, e.g. the simulator). Latitude/longitude with
7 decimals of arc-minutes (~0.2 mm), altitude with 3 decimals (an ellipsoidal ``alt_m`` as
altitude with geoid separation 0, which reads back as the same ellipsoidal height; an MSL
one with the separation left empty), σ of GST with 3 decimals [m], speed in knots with 4
decimals and course with 3. Fix types map to GGA quality: RTK fixed 4, RTK float 5, DGPS 2,
other fixes 1, none 0. Checksums are correct.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ingest.errors import IngestError
from ingest.flightlog import (
    FIX_2D,
    FIX_DGPS,
    FIX_RTK_FIXED,
    FIX_RTK_FLOAT,
    AltitudeDatum,
    ClockKind,
    FlightLog,
)
from ingest.text.nmea_fields import KNOT_TO_MPS, checksum

FIX_TO_QUALITY = {FIX_RTK_FIXED: 4, FIX_RTK_FLOAT: 5, FIX_DGPS: 2}


def _sentence(body: str) -> str:
    return f"${body}*{checksum(body):02X}"


def _dm(value: float, width: int, pos: str, neg: str) -> tuple[str, str]:
    a = abs(value)
    d = int(a)
    m = (a - d) * 60.0
    if round(m, 7) >= 60.0:
        d, m = d + 1, 0.0
    return f"{d:0{width}d}{m:010.7f}", (pos if value >= 0 else neg)


def write(log: FlightLog, path: Path) -> None:
    """Write ``log.gnss`` to ``path`` (see the module docstring)."""
    g = log.gnss
    if g is None or not len(g):
        raise IngestError(path, "an NMEA log holds a GNSS reference; the log has none")
    if g.clock != ClockKind.UTC:
        raise IngestError(
            path,
            f"the reference ({g.source}) is on the {g.clock} clock: NMEA needs UTC (convert "
            "GPS time with the leap seconds first)",
        )
    df = g.data
    t = pd.to_datetime(g.t_ns, unit="ns")
    hms = t.strftime("%H%M%S.%f").str[:9]
    dmy = t.strftime("%d%m%y")

    def col(name: str) -> np.ndarray:
        return df[name].to_numpy(np.float64) if name in df.columns else np.full(len(df), np.nan)

    lat, lon, alt = col("lat_deg"), col("lon_deg"), col("alt_m")
    fix = df["fix_type"].to_numpy(np.int64)
    sats, hdop = np.nan_to_num(col("num_sats")).astype(int), col("hdop")
    sn, se, sv = col("sigma_n_m"), col("sigma_e_m"), col("sigma_v_m")
    sh = col("sigma_h_m")
    sn, se = np.where(np.isfinite(sn), sn, sh), np.where(np.isfinite(se), se, sh)
    vn, ve = col("vel_n_mps"), col("vel_e_mps")
    speed = np.hypot(vn, ve) / KNOT_TO_MPS
    course = np.mod(np.degrees(np.arctan2(ve, vn)), 360.0)
    # an ellipsoidal height is written as altitude h with geoid separation 0 (h = alt + N)
    sep = "0.000" if g.alt_datum == AltitudeDatum.ELLIPSOID else ""
    out: list[str] = []
    for i in range(len(df)):
        ok = fix[i] >= FIX_2D and np.isfinite(lat[i]) and np.isfinite(lon[i])
        q = FIX_TO_QUALITY.get(int(fix[i]), 1) if ok else 0
        la, ns = _dm(lat[i], 2, "N", "S") if ok else ("", "")
        lo, ew = _dm(lon[i], 3, "E", "W") if ok else ("", "")
        h = f"{alt[i]:.3f}" if ok and np.isfinite(alt[i]) else ""
        hd = f"{hdop[i]:.2f}" if np.isfinite(hdop[i]) else ""
        out.append(
            _sentence(f"GNGGA,{hms[i]},{la},{ns},{lo},{ew},{q},{sats[i]:02d},{hd},{h},M,{sep},M,,")
        )
        if np.isfinite(sn[i]):
            s = [f"{v:.3f}" if np.isfinite(v) else "" for v in (sn[i], se[i], sv[i])]
            out.append(_sentence(f"GNGST,{hms[i]},,,,,{s[0]},{s[1]},{s[2]}"))
        sp = f"{speed[i]:.4f}" if np.isfinite(speed[i]) else ""
        cr = f"{course[i]:.3f}" if np.isfinite(course[i]) else ""
        status = "A" if ok else "V"
        mode = "D" if q in (2, 4, 5) else ("A" if ok else "N")
        out.append(
            _sentence(f"GNRMC,{hms[i]},{status},{la},{ns},{lo},{ew},{sp},{cr},{dmy[i]},,,{mode}")
        )
    path.write_text("\r\n".join(out) + "\r\n", encoding="ascii")
