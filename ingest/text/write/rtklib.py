"""Write a FlightLog's GNSS stream as an RTKLIB ``.pos`` (llh, GPST, RTKLIB's own layout).

The lines follow RTKLIB's ``outpos`` formats (``%14.9f`` degrees, ``%10.4f`` height,
``%8.4f`` σ, ``%10.5f`` velocity), so RTKLIB's tools and :mod:`ingest.text.rtklib` read them.
Time is GPST (``yyyy/mm/dd hh:mm:ss.sss``) from ``t_gps_ns`` or a GPS-clock ``t_ns``, else
UTC from a UTC-clock ``t_ns`` (title ``UTC``). Fix types map back to Q (RTK fixed 1, float
2, DGPS 4, PPP 6, anything else with a fix 5 "single"); ``sigma_h_m`` is written as both
``sdn`` and ``sde`` unless ``sigma_n_m``/``sigma_e_m`` are present; cross terms are 0 unless
``cov_ne_m2`` is. A velocity is written (columns ``vn ve vu``) when the stream has one.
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
from ingest.text.common import GPS_EPOCH_UNIX_NS

FIX_TO_Q = {FIX_RTK_FIXED: 1, FIX_RTK_FLOAT: 2, FIX_DGPS: 4, 8: 6}
LEGEND = "Q=1:fix,2:float,3:sbas,4:dgps,5:single,6:ppp,ns=# of satellites"


def _col(df: pd.DataFrame, name: str, default: float = np.nan) -> np.ndarray:
    if name in df.columns:
        return df[name].to_numpy(np.float64)
    return np.full(len(df), default)


def write(log: FlightLog, path: Path) -> None:
    """Write ``log.gnss`` to ``path`` (see the module docstring)."""
    g = log.gnss
    if g is None or not len(g):
        raise IngestError(path, "an RTKLIB .pos holds a GNSS reference; the log has none")
    df = g.data
    if g.clock == ClockKind.GPS:
        t, system, epoch = g.t_ns, "GPST", GPS_EPOCH_UNIX_NS
    elif "t_gps_ns" in df.columns and bool(df["t_gps_ns"].notna().all()):
        t, system, epoch = df["t_gps_ns"].to_numpy(np.int64), "GPST", GPS_EPOCH_UNIX_NS
    elif g.clock == ClockKind.UTC:
        t, system, epoch = g.t_ns, "UTC", 0
    else:
        raise IngestError(
            path,
            f"the reference ({g.source}) is on the {g.clock} clock with no GPS time; an RTKLIB "
            ".pos needs GPST or UTC",
        )
    fix = df["fix_type"].to_numpy(np.int64)
    keep = fix >= FIX_2D
    q = np.array([FIX_TO_Q.get(int(f), 5) for f in fix], np.int64)
    sh = _col(df, "sigma_h_m", 0.0)
    sn, se = _col(df, "sigma_n_m"), _col(df, "sigma_e_m")
    sn, se = np.where(np.isfinite(sn), sn, sh), np.where(np.isfinite(se), se, sh)
    cne = _col(df, "cov_ne_m2", 0.0)
    cne = np.sign(cne) * np.sqrt(np.abs(cne))
    cols = [sn, se, _col(df, "sigma_v_m", 0.0), cne]
    cols = [np.nan_to_num(c, nan=0.0) for c in cols]
    cal = pd.to_datetime(t + epoch, unit="ns").strftime("%Y/%m/%d %H:%M:%S.%f").str[:-3]
    has_vel = g.has("vel_n_mps", "vel_e_mps")
    datum = "geodetic" if g.alt_datum == AltitudeDatum.MSL else "ellipsoidal"
    title = (
        f"%  {system:<23}latitude(deg) longitude(deg)  height(m)   Q  ns   sdn(m)   sde(m)"
        "   sdu(m)  sdne(m)  sdeu(m)  sdun(m) age(s)  ratio"
    )
    if has_vel:
        title += (
            "    vn(m/s)    ve(m/s)    vu(m/s)      sdvn     sdve     sdvu    sdvne    sdveu"
            "    sdvun"
        )
    lines = [
        "% program   : navcert (RTKLIB solution layout)",
        f"% (lat/lon/height=WGS84/{datum},{LEGEND})",
        title,
    ]
    lat, lon, alt = (df[c].to_numpy(np.float64) for c in ("lat_deg", "lon_deg", "alt_m"))
    ns = np.nan_to_num(_col(df, "num_sats", 0.0)).astype(np.int64)
    age, ratio = (
        np.nan_to_num(_col(df, "diff_age_s", 0.0)),
        np.nan_to_num(_col(df, "ar_ratio", 0.0)),
    )
    vn, ve = _col(df, "vel_n_mps", 0.0), _col(df, "vel_e_mps", 0.0)
    vu = -np.nan_to_num(_col(df, "vel_d_mps", 0.0))
    sv = np.nan_to_num(_col(df, "sigma_vel_mps", 0.0))
    for i in np.flatnonzero(keep & np.isfinite(lat) & np.isfinite(lon) & np.isfinite(alt)):
        s = (
            f"{cal[i]} {lat[i]:14.9f} {lon[i]:14.9f} {alt[i]:10.4f} {q[i]:3d} {ns[i]:3d} "
            f"{cols[0][i]:8.4f} {cols[1][i]:8.4f} {cols[2][i]:8.4f} {cols[3][i]:8.4f} "
            f"{0.0:8.4f} {0.0:8.4f} {age[i]:6.2f} {ratio[i]:6.1f}"
        )
        if has_vel:
            s += (
                f" {np.nan_to_num(vn[i]):10.5f} {np.nan_to_num(ve[i]):10.5f} {vu[i]:10.5f}"
                f" {sv[i]:9.5f} {sv[i]:8.5f} {sv[i]:8.5f} {0.0:8.5f} {0.0:8.5f} {0.0:8.5f}"
            )
        lines.append(s)
    path.write_text("\n".join(lines) + "\n", encoding="ascii")
