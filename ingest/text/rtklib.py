"""RTKLIB solution files (``.pos``, RTKPOST/RNX2RTKP output) as the GNSS reference.

A post-processed (PPK) trajectory is the usual certified reference of a test flight. The
file is text: ``%`` header lines (program, options, a legend and a column-title line), then
one line per epoch. Recognised by content (:func:`sniff`): an RTKLIB header, or, without
one, lines that look like RTKLIB solution lines.

Columns (RTKLIB ``outsolheads``/``outpos``/``outecef``, ``src/solution.c``)
    time      ``yyyy/mm/dd hh:mm:ss.sss`` or ``week tow`` (two tokens), in the time system
              of the title line: ``GPST`` → ``t_ns`` on :attr:`ClockKind.GPS` (clock id
              ``"gps"``) and ``t_gps_ns``; ``UTC`` → ``t_ns`` UNIX ns on
              :attr:`ClockKind.UTC` (clock id ``"<path>:utc"``; ``align`` applies the leap
              seconds); ``JST`` (UTC + 9 h) → :class:`IngestError` (re-export in GPST/UTC).
              No title line: GPST (RTKLIB's default), with a warning.
    llh       ``latitude(deg) longitude(deg) height(m)`` (or ``d'"`` as three tokens each);
              the legend's ``WGS84/ellipsoidal`` → :attr:`AltitudeDatum.ELLIPSOID`,
              ``/geodetic`` → :attr:`AltitudeDatum.MSL`; the ``Tokyo`` datum is an error.
    xyz       ``x/y/z-ecef(m)`` → lat/lon/ellipsoidal height (pymap3d, WGS-84).
    Q         1 fix → RTK fixed (6), 2 float → RTK float (5), 3 SBAS and 4 DGPS → DGPS (4),
              5 single → 3-D (3), 6 PPP → PPP (8) (MAVLink ``GPS_FIX_TYPE`` numbering).
    ns        → ``num_sats``.
    sd*       1σ [m] of the axes and signed square roots of the cross covariances
              (``sdne = sign(c)·√|c|``): llh ``sdn sde sdu sdne sdeu sdun`` (local ENU),
              xyz ``sdx … sdzx`` (ECEF, rotated to NED at the epoch's position). The full
              3×3 NED covariance gives ``sigma_n_m``, ``sigma_e_m``, ``cov_ne_m2`` and the
              canonical ``sigma_h_m = √((σn² + σe²)/2)`` (align's per-axis horizontal σ) and
              ``sigma_v_m = σd``.
    age/ratio → ``diff_age_s`` (age of differential [s]), ``ar_ratio`` (ambiguity ratio).
    velocity  when present: llh ``vn ve vu`` (→ ``vel_d_mps = -vu``), xyz ``vx vy vz``
              (ECEF → NED); ``sigma_vel_mps`` = RMS of the three axes' σ.

Lines that do not parse are skipped with one ``UNDECODABLE`` warning (count, first line).
The writer is :mod:`ingest.text.write.rtklib`.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ingest.cleanup import finalize_stream
from ingest.errors import IngestError, IngestWarning, MissingStreamError, WarningKind
from ingest.flightlog import (
    FIX_3D,
    FIX_DGPS,
    FIX_NO_FIX,
    FIX_RTK_FIXED,
    FIX_RTK_FLOAT,
    AltitudeDatum,
    ClockKind,
    FlightLog,
    Role,
    SourceInfo,
    Stream,
)
from ingest.roles import RoleOverrides
from ingest.text.common import (
    GPS_EPOCH_UNIX_NS,
    NS_PER_WEEK,
    check_gnss_only,
    ecef_cov_to_ned,
    ecef_vel_to_ned,
    read_text,
)
from navbase.units import NS_PER_S

FORMAT = "rtklib"
SNIFF_BYTES = 8192
#: MAVLink GPS_FIX_TYPE_PPP (flightlog's table stops at RTK fixed)
FIX_PPP = 8
#: RTKLIB solution quality Q -> MAVLink fix type
Q_TO_FIX = {0: FIX_NO_FIX, 1: FIX_RTK_FIXED, 2: FIX_RTK_FLOAT, 3: FIX_DGPS, 4: FIX_DGPS}
Q_TO_FIX |= {5: FIX_3D, 6: FIX_PPP}
Q_NAMES = {1: "fix", 2: "float", 3: "sbas", 4: "dgps", 5: "single", 6: "ppp"}

_TITLE = re.compile(r"^%\s+(GPST|UTC|JST)[\s,]+(.*(?:latitude|x-ecef|e-baseline)\(.*)$")
_LEGEND = re.compile(r"^%\s*\((lat/lon/height|x/y/z-ecef|e/n/u-baseline)=([^,)]*)")
_META = re.compile(r"^%\s*([a-z][a-z0-9 ]*?)\s*:\s*(.*)$")
_DATA = re.compile(
    r"^\s*(\d{4}/\d\d/\d\d\s+\d\d:\d\d:\d\d(\.\d+)?|\d{3,4}\s+\d+(\.\d+)?)([\s,]+-?\d+(\.\d+)?){5}"
)
#: columns of the two layouts (RTKLIB outsolheads), after the time
LLH_COLS = ("lat", "lon", "hgt", "q", "ns", "sdn", "sde", "sdu", "sdne", "sdeu", "sdun", "age")
XYZ_COLS = ("x", "y", "z", "q", "ns", "sdx", "sdy", "sdz", "sdxy", "sdyz", "sdzx", "age")
LLH_VEL = ("vn", "ve", "vu", "sdvn", "sdve", "sdvu", "sdvne", "sdveu", "sdvun")
XYZ_VEL = ("vx", "vy", "vz", "sdvx", "sdvy", "sdvz", "sdvxy", "sdvyz", "sdvzx")


@dataclass(frozen=True, slots=True)
class Header:
    """What the ``%`` lines of a ``.pos`` say."""

    time_system: str  # "GPST" or "UTC"
    layout: str  # "llh" or "xyz"
    dms: bool  # latitude/longitude as degrees, minutes, seconds (three tokens each)
    velocity: bool
    datum: AltitudeDatum
    stated: bool  # a title line was found (else RTKLIB's defaults were assumed)
    meta: dict[str, str] = field(default_factory=dict)

    @property
    def columns(self) -> tuple[str, ...]:
        base = LLH_COLS if self.layout == "llh" else XYZ_COLS
        vel = (LLH_VEL if self.layout == "llh" else XYZ_VEL) if self.velocity else ()
        return (*base, "ratio", *vel)


def sniff(path: Path, head: bytes) -> bool:
    """True for an RTKLIB header, or (no header) three RTKLIB-like solution lines first."""
    if path.is_dir():
        return False
    with path.open("rb") as fh:
        buf = fh.read(SNIFF_BYTES)
    if b"\0" in buf:
        return False
    lines = buf.decode("latin-1").splitlines()
    if len(buf) == SNIFF_BYTES:
        lines = lines[:-1]  # the last may be cut
    if any(_TITLE.match(ln) or _LEGEND.match(ln) for ln in lines):
        return True
    if any(ln.startswith("% program") and "RTK" in ln.upper() for ln in lines):
        return True
    data = [ln for ln in lines if ln.strip() and not ln.startswith("%")][:3]
    return len(data) == 3 and all(_DATA.match(ln) for ln in data)


def parse_header(path: Path, lines: list[str]) -> Header:
    """The header of ``lines`` (the ``%`` lines; raises for JST, Tokyo datum, ENU baseline)."""
    meta: dict[str, str] = {}
    title: re.Match[str] | None = None
    legend: re.Match[str] | None = None
    for ln in lines:
        if t := _TITLE.match(ln):
            title = t
        elif g := _LEGEND.match(ln):
            legend = g
        elif m := _META.match(ln):
            meta[m.group(1).strip()] = m.group(2).strip()
    if title is not None and title.group(1) == "JST":
        raise IngestError(
            path,
            "RTKLIB time system JST (Japan standard time, UTC + 9 h) is not supported: "
            "re-export the solution in GPST or UTC (RTKPOST option 'Time Format')",
        )
    cols = title.group(2) if title is not None else "latitude(deg)"
    if "e-baseline" in cols or (legend is not None and legend.group(1) == "e/n/u-baseline"):
        raise IngestError(
            path,
            "RTKLIB e/n/u-baseline solution: a baseline to the base station, not a position; "
            "re-export as lat/lon/height or x/y/z-ecef",
        )
    datum = AltitudeDatum.ELLIPSOID
    if legend is not None and legend.group(1) == "lat/lon/height":
        ref, _, height = legend.group(2).partition("/")
        if ref.strip().upper() != "WGS84":
            raise IngestError(
                path,
                f"RTKLIB datum {ref.strip()!r} is not supported (only WGS84): re-export with "
                "datum WGS84",
            )
        datum = AltitudeDatum.MSL if height.strip() == "geodetic" else AltitudeDatum.ELLIPSOID
    return Header(
        time_system=title.group(1) if title is not None else "GPST",
        layout="xyz" if "x-ecef" in cols else "llh",
        dms="d'" in cols,
        velocity="vn(" in cols or "vx(" in cols,
        datum=datum,
        stated=title is not None,
        meta=meta,
    )


def read(path: Path, roles: RoleOverrides) -> FlightLog:
    """Read a ``.pos`` file into a FlightLog with a GNSS stream (see the module docstring)."""
    check_gnss_only(path, roles, "an RTKLIB solution file")
    raw, text = read_text(path)
    lines = text.splitlines()
    head = [ln for ln in lines if ln.startswith("%")]
    hdr = parse_header(path, head)
    spath = str(path)
    warns: list[IngestWarning] = []
    if not hdr.stated:
        warns.append(
            IngestWarning(
                WarningKind.OTHER,
                "no RTKLIB column-title line: assumed GPST time and WGS84 lat/lon/height "
                "(RTKLIB's defaults)",
                spath,
            )
        )
    numbers = [i for i, ln in enumerate(lines, 1) if ln.strip() and not ln.startswith("%")]
    toks = [lines[i - 1].replace(",", " ").split() for i in numbers]
    width = 2 + len(hdr.columns) + (4 if hdr.dms else 0)
    # no title: the velocity columns tell by the width
    if not hdr.stated and toks and len(toks[0]) == width + len(LLH_VEL):
        hdr = Header(hdr.time_system, hdr.layout, hdr.dms, True, hdr.datum, False, hdr.meta)
        width += len(LLH_VEL)
    good = [k for k, t in enumerate(toks) if len(t) == width]
    cols, bad_rows = _columns(hdr, np.array([toks[k] for k in good], dtype=str).reshape(-1, width))
    ok_lines = [numbers[k] for k in good]
    bad_lines = sorted({numbers[k] for k in range(len(toks)) if len(toks[k]) != width})
    bad_lines += [ok_lines[k] for k in np.flatnonzero(bad_rows)]
    if bad_lines:
        warns.append(
            IngestWarning(
                WarningKind.UNDECODABLE,
                f"{len(bad_lines)} of {len(numbers)} solution lines do not parse as the "
                f"header's {hdr.layout} layout ({width} fields); skipped (first: line "
                f"{min(bad_lines)})",
                spath,
                index=min(bad_lines),
                count=len(bad_lines),
            )
        )
    df = pd.DataFrame({k: v[~bad_rows] for k, v in cols.items()})
    if not len(df):
        raise MissingStreamError(path, f"no readable solution line in {len(numbers)} lines")
    clock, cid = (ClockKind.GPS, "gps") if hdr.time_system == "GPST" else (ClockKind.UTC, "")
    out, w = finalize_stream(df, Role.GNSS, path, "rtklib")
    warns += w
    stream = Stream(Role.GNSS, out, clock, cid or f"{spath}:utc", f"rtklib:{hdr.layout}", hdr.datum)
    q = out["q_rtklib"].to_numpy(np.int64)
    details = {
        "time_system": hdr.time_system,
        "layout": hdr.layout,
        "altitude": str(hdr.datum),
        "solution_quality": ", ".join(
            f"{Q_NAMES.get(int(v), str(v))} {int(n)}"
            for v, n in zip(*np.unique(q, return_counts=True), strict=True)
        ),
    } | {
        k: v
        for k, v in hdr.meta.items()
        if k in ("program", "pos mode", "solution", "freqs", "ref pos", "elev mask")
    }
    info = SourceInfo(
        path=spath,
        format=FORMAT,
        size_bytes=len(raw),
        duration_s=stream.duration_s,
        messages={"solution": len(numbers)},
        roles={str(Role.GNSS): f"rtklib:{hdr.layout}"},
        sha256=hashlib.sha256(raw).hexdigest(),
        details=details,
    )
    return FlightLog(None, stream, None, (info,), (), tuple(warns))


def _columns(hdr: Header, tok: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Canonical columns from the token array (n, width); and a mask of rows that failed."""
    n = len(tok)
    t_ns = _times(tok[:, 0], tok[:, 1], hdr.time_system)
    rest = tok[:, 2:]
    if hdr.dms:
        lat = _dms(rest[:, 0:3])
        lon = _dms(rest[:, 3:6])
        rest = (
            np.column_stack([lat.astype(str), lon.astype(str), rest[:, 6:]]) if n else rest[:, 4:]
        )
    num = {
        name: pd.to_numeric(pd.Series(rest[:, j]), errors="coerce").to_numpy(np.float64)
        for j, name in enumerate(hdr.columns)
    }
    out: dict[str, np.ndarray] = {"t_ns": t_ns}
    if hdr.layout == "llh":
        lat, lon, alt = num["lat"], num["lon"], num["hgt"]
        axes = ("sdn", "sde", "sdu", "sdne", "sdeu", "sdun")
        c = _cov_from_sd(*(num[a] for a in axes))  # in N, E, U
        flip = np.diag([1.0, 1.0, -1.0])  # U -> D
        c_ned = flip @ c @ flip
    else:
        import pymap3d

        lat, lon, alt = pymap3d.ecef2geodetic(num["x"], num["y"], num["z"])
        c_ecef = _cov_xyz(*(num[a] for a in ("sdx", "sdy", "sdz", "sdxy", "sdyz", "sdzx")))
        c_ned = ecef_cov_to_ned(c_ecef, np.asarray(lat), np.asarray(lon))
    q = num["q"]
    out |= {"lat_deg": np.asarray(lat, np.float64), "lon_deg": np.asarray(lon, np.float64)}
    out |= {"alt_m": np.asarray(alt, np.float64)}
    out["fix_type"] = np.array(
        [Q_TO_FIX.get(int(v), FIX_NO_FIX) if np.isfinite(v) else 0 for v in q], np.int64
    )
    out["q_rtklib"] = np.nan_to_num(q, nan=0.0).astype(np.int64)
    out["num_sats"] = num["ns"]
    sn, se = np.sqrt(c_ned[:, 0, 0]), np.sqrt(c_ned[:, 1, 1])
    out |= {"sigma_h_m": np.sqrt((sn**2 + se**2) / 2), "sigma_v_m": np.sqrt(c_ned[:, 2, 2])}
    out |= {"sigma_n_m": sn, "sigma_e_m": se, "cov_ne_m2": c_ned[:, 0, 1]}
    out |= {"diff_age_s": num["age"], "ar_ratio": num["ratio"]}
    if hdr.velocity:
        if hdr.layout == "llh":
            v = np.column_stack([num["vn"], num["ve"], -num["vu"]])
            cv = _cov_from_sd(*(num[a] for a in LLH_VEL[3:]))
        else:
            v = ecef_vel_to_ned(
                np.column_stack([num["vx"], num["vy"], num["vz"]]), out["lat_deg"], out["lon_deg"]
            )
            cv = _cov_xyz(*(num[a] for a in XYZ_VEL[3:]))
        out |= {"vel_n_mps": v[:, 0], "vel_e_mps": v[:, 1], "vel_d_mps": v[:, 2]}
        out["sigma_vel_mps"] = np.sqrt(np.trace(cv, axis1=1, axis2=2) / 3)
    if hdr.time_system == "GPST":
        out["t_gps_ns"] = t_ns
    bad = (t_ns == np.iinfo(np.int64).min) | ~np.isfinite(q)
    bad |= ~(np.isfinite(out["lat_deg"]) & np.isfinite(out["lon_deg"]) & np.isfinite(out["alt_m"]))
    return out, bad


def _times(a: np.ndarray, b: np.ndarray, system: str) -> np.ndarray:
    """int64 ns of the two time tokens (date + time, or week + tow) on the stated system's
    clock: GPS ns since 1980-01-06 (GPST) or UNIX ns (UTC); int64 min where unreadable."""
    bad = np.iinfo(np.int64).min
    if len(a) and "/" in a[0]:
        b = np.where(np.char.find(b, ".") < 0, np.char.add(b, ".0"), b)
        cal = pd.to_datetime(
            pd.Series(np.char.add(np.char.add(a, " "), b)),
            format="%Y/%m/%d %H:%M:%S.%f",
            errors="coerce",
        )
        ns = cal.to_numpy("datetime64[ns]").astype(np.int64)  # NaT -> int64 min
        ok = ns != bad
        out = np.where(ok, ns - (GPS_EPOCH_UNIX_NS if system == "GPST" else 0), bad)
        return out.astype(np.int64)
    week = pd.to_numeric(pd.Series(a), errors="coerce").to_numpy(np.float64)
    tow = pd.to_numeric(pd.Series(b), errors="coerce").to_numpy(np.float64)
    ok = np.isfinite(week) & np.isfinite(tow)
    gps = np.where(ok, week, 0).astype(np.int64) * NS_PER_WEEK
    gps += np.round(np.where(ok, tow, 0) * NS_PER_S).astype(np.int64)
    if system == "UTC":  # RTKLIB's week/tow of a UTC time: counted from the GPS epoch date
        gps += GPS_EPOCH_UNIX_NS
    return np.where(ok, gps, bad).astype(np.int64)


def _dms(t: np.ndarray) -> np.ndarray:
    """Degrees from RTKLIB's ``d m s`` tokens (sign on the degrees, ``-0`` included)."""
    d = pd.to_numeric(pd.Series(t[:, 0]), errors="coerce").to_numpy(np.float64)
    m = pd.to_numeric(pd.Series(t[:, 1]), errors="coerce").to_numpy(np.float64)
    s = pd.to_numeric(pd.Series(t[:, 2]), errors="coerce").to_numpy(np.float64)
    sign = np.where(np.char.startswith(t[:, 0], "-"), -1.0, 1.0)
    return np.asarray(sign * (np.abs(d) + m / 60.0 + s / 3600.0))


def _signed_sq(s: np.ndarray) -> np.ndarray:
    return np.asarray(np.sign(s) * s**2)


def _cov_from_sd(
    s1: np.ndarray,
    s2: np.ndarray,
    s3: np.ndarray,
    s12: np.ndarray,
    s23: np.ndarray,
    s31: np.ndarray,
) -> np.ndarray:
    """(n, 3, 3) covariance from RTKLIB's σ and signed-root cross terms (order 1, 2, 3)."""
    n = len(s1)
    c = np.empty((n, 3, 3))
    c[:, 0, 0], c[:, 1, 1], c[:, 2, 2] = s1**2, s2**2, s3**2
    c[:, 0, 1] = c[:, 1, 0] = _signed_sq(s12)
    c[:, 1, 2] = c[:, 2, 1] = _signed_sq(s23)
    c[:, 2, 0] = c[:, 0, 2] = _signed_sq(s31)
    return c


_cov_xyz = _cov_from_sd
