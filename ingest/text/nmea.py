"""NMEA 0183 logs (a certified receiver's output recorded beside the INS) as the reference.

One sentence a line, optionally after a recorder timestamp (``<prefix> $GPGGA,…*hh``): UNIX
seconds (``1709287182.125``) or an ISO 8601 date-time (``2024-03-01T09:59:42.125Z``).
Recognised by content (:func:`sniff`: two checksummed GGA/GST/RMC/VTG/ZDA sentences).

Reading (:func:`read`; field tables in :mod:`ingest.text.nmea_fields`)
    * Checksums (XOR of the bytes between ``$`` and ``*``) are verified in bulk: a sentence
      that fails is dropped and counted (one ``CRC`` warning, first line); sentences without
      a checksum are kept and counted (``OTHER`` warning). Lines with no sentence →
      ``GARBAGE`` warning.
    * Epochs are the GGA sentences; GST (σ), RMC (date, velocity) and ZDA (date) join the
      GGA of the same UTC time; VTG (no time field) joins the epoch of the timed sentence
      before it. Velocity from RMC, else VTG; no vertical velocity in NMEA.
    * Time: GGA's UTC time of day on the date of the RMC/ZDA sentences. Between dated
      sentences the date is carried forward, and a time of day that steps back by more than
      12 h is the midnight roll-over (next day). Without any RMC/ZDA the recorder
      timestamps give the day; with neither: :class:`MissingStreamError`.
    * ``t_ns``: UNIX ns on :attr:`ClockKind.UTC`, clock id ``"<path>:gnss_utc"`` (the
      receiver's UTC; ``align`` applies the leap seconds). ``alt_m``: GGA's altitude plus
      its geoid separation, the ellipsoidal height (:attr:`AltitudeDatum.ELLIPSOID`), when
      every GGA states a separation; else GGA's altitude above mean sea level
      (:attr:`AltitudeDatum.MSL`).
    * Recorder timestamps: a :class:`ClockLink` receiver UTC → ``"<path>:recorder"``
      (:attr:`ClockKind.RECORDER`) from the GGA lines that have one.

Writing: :mod:`ingest.text.write.nmea`.
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

import numpy as np
import pandas as pd

from ingest.cleanup import finalize_stream
from ingest.errors import IngestWarning, MissingStreamError, WarningKind
from ingest.flightlog import (
    AltitudeDatum,
    ClockKind,
    ClockLink,
    FlightLog,
    Role,
    SourceInfo,
    Stream,
)
from ingest.roles import RoleOverrides
from ingest.text.common import NS_PER_DAY, check_gnss_only, read_text
from ingest.text.nmea_fields import DECODERS, SENTENCES, checksum
from navbase.units import NS_PER_MS, NS_PER_S

FORMAT = "nmea"
SNIFF_BYTES = 4096
_LINE = re.compile(r"^(.*?)\$([^*\r\n]*)(?:\*([0-9A-Fa-f]{2}))?\s*$")
_KNOWN = re.compile(r"^[A-Z]{2}(" + "|".join(SENTENCES) + r"),")
HALF_DAY_MS = 43_200_000
DAY_MS = 86_400_000


def _xor(bodies: list[str]) -> np.ndarray:
    """Checksums of many bodies at once (one ``reduceat`` over the joined bytes)."""
    if not bodies:
        return np.zeros(0, np.int64)
    lens = np.array([len(b) for b in bodies])
    arr = np.frombuffer("".join(bodies).encode("latin-1"), np.uint8)
    starts = np.concatenate(([0], np.cumsum(lens)[:-1]))
    out = np.bitwise_xor.reduceat(arr, np.minimum(starts, max(len(arr) - 1, 0)))
    return np.where(lens > 0, out, 0).astype(np.int64)


def sniff(path: Path, head: bytes) -> bool:
    """True when the first 4 KiB hold two checksummed GGA/GST/RMC/VTG/ZDA sentences."""
    if path.is_dir():
        return False
    with path.open("rb") as fh:
        buf = fh.read(SNIFF_BYTES)
    if b"\0" in buf:
        return False
    good = 0
    for ln in buf.decode("latin-1").splitlines():
        m = _LINE.match(ln)
        if m and m.group(3) and _KNOWN.match(m.group(2)):
            good += checksum(m.group(2)) == int(m.group(3), 16)
    return good >= 2


def read(path: Path, roles: RoleOverrides) -> FlightLog:
    """Read an NMEA 0183 log into a FlightLog with a GNSS stream (module docstring)."""
    check_gnss_only(path, roles, "an NMEA 0183 log")
    raw = read_text(path)[0]
    spath = str(path)
    lines = pd.Series(raw.decode("latin-1").splitlines(), dtype=object)
    parts = lines.str.extract(_LINE)
    parts.columns = ["prefix", "body", "cs"]
    line_no = np.arange(1, len(lines) + 1)
    warns: list[IngestWarning] = []
    blank = lines.str.strip() == ""
    junk = parts["body"].isna() & ~blank
    _count_warn(warns, WarningKind.GARBAGE, junk, line_no, spath, "lines hold no NMEA sentence")
    has = parts["body"].notna()
    parts, line_no = parts[has].reset_index(drop=True), line_no[has.to_numpy()]
    body = parts["body"].astype(str)
    stated = pd.to_numeric(parts["cs"].map(lambda v: int(v, 16), na_action="ignore"))
    sums = _xor(body.tolist())
    bad = stated.notna().to_numpy() & (stated.fillna(-1).to_numpy() != sums)
    _count_warn(
        warns, WarningKind.CRC, bad, line_no, spath, "sentences fail their checksum; dropped"
    )
    none = stated.isna().to_numpy()
    _count_warn(warns, WarningKind.OTHER, none, line_no, spath, "sentences have no checksum; kept")
    ok = ~bad
    parts, body, line_no = (
        parts[ok].reset_index(drop=True),
        body[ok].reset_index(drop=True),
        line_no[ok],
    )
    ids = body.str.split(",", n=1).str[0]
    counts = {str(k): int(v) for k, v in ids.value_counts().sort_index().items()}
    kind = body.str.extract(_KNOWN)[0]
    rec_ns = _recorder_ns(parts["prefix"].fillna("").str.strip(), line_no, spath, warns)
    dec = {
        s: (
            DECODERS[s](body[kind == s]),
            line_no[(kind == s).to_numpy()],
            rec_ns[(kind == s).to_numpy()],
        )
        for s in SENTENCES
    }
    if not len(dec["GGA"][1]):
        raise MissingStreamError(path, f"no GGA sentence (position) in {len(lines)} lines")
    df = _epochs(path, dec, warns)
    out, w = finalize_stream(df.drop(columns=["rec_ns"]), Role.GNSS, path, "NMEA")
    warns += w
    used = "+".join(s for s in SENTENCES if len(dec[s][1]))
    cid = f"{spath}:gnss_utc"
    datum = AltitudeDatum.MSL
    sep = out["geoid_sep_m"].to_numpy(np.float64)
    if np.isfinite(sep).all():  # the receiver states its geoid: h = alt + N
        out["alt_m"] = out["alt_m"].to_numpy(np.float64) + sep
        datum = AltitudeDatum.ELLIPSOID
    stream = Stream(Role.GNSS, out, ClockKind.UTC, cid, f"NMEA {used}", datum)
    links: tuple[ClockLink, ...] = ()
    has_rec = df["rec_ns"].to_numpy() != np.iinfo(np.int64).min
    if has_rec.sum() >= 2:
        links = (
            ClockLink(
                cid, ClockKind.UTC, f"{spath}:recorder", ClockKind.RECORDER,
                df["t_ns"].to_numpy(np.int64)[has_rec], df["rec_ns"].to_numpy(np.int64)[has_rec],
                "NMEA GGA time vs recorder timestamp",
            ),
        )  # fmt: skip
    info = SourceInfo(
        path=spath,
        format=FORMAT,
        size_bytes=len(raw),
        duration_s=stream.duration_s,
        messages=counts,
        roles={str(Role.GNSS): stream.source},
        ignored=tuple(sorted(k for k in counts if k[2:] not in SENTENCES)),
        sha256=hashlib.sha256(raw).hexdigest(),
        details={"recorder_timestamps": "yes" if has_rec.any() else "no"},
    )
    return FlightLog(None, stream, None, (info,), links, tuple(warns))


def _count_warn(
    warns: list[IngestWarning], kind: WarningKind, mask: object, line_no: np.ndarray,
    path: str, what: str,
) -> None:  # fmt: skip
    m = np.asarray(mask, bool)
    if m.any():
        first = int(line_no[np.flatnonzero(m)[0]])
        warns.append(
            IngestWarning(
                kind,
                f"{int(m.sum())} {what} (first: line {first})",
                path,
                index=first,
                count=int(m.sum()),
            )
        )


def _recorder_ns(
    prefix: pd.Series, line_no: np.ndarray, path: str, warns: list[IngestWarning]
) -> np.ndarray:
    """Recorder timestamps of the lines [UNIX ns], int64 min where absent or unreadable."""
    none = np.full(len(prefix), np.iinfo(np.int64).min, np.int64)
    given = (prefix != "").to_numpy()
    if not given.any():
        return none
    # UNIX seconds, parsed exactly (whole seconds and up to 9 decimals, no float rounding)
    parts = prefix.str.extract(r"^(\d{9,11})(?:\.(\d{1,9}))?$")
    unix = parts[0].notna().to_numpy()
    res = none.copy()
    if unix.any():
        whole = parts[0][unix].astype(np.int64).to_numpy()
        frac = parts[1][unix].fillna("").str.ljust(9, "0").astype(np.int64).to_numpy()
        res[unix] = whole * NS_PER_S + frac
    iso = given & ~unix
    if iso.any():
        t = pd.to_datetime(prefix[iso], utc=True, errors="coerce", format="ISO8601")
        ns = (t - pd.Timestamp(0, tz="UTC")) // pd.Timedelta(1, "ns")
        res[iso] = ns.fillna(np.iinfo(np.int64).min).astype(np.int64).to_numpy()
    unread = given & (res == np.iinfo(np.int64).min)
    what = "line prefixes are not recorder timestamps (UNIX s or ISO 8601); ignored"
    _count_warn(warns, WarningKind.OTHER, unread, line_no, path, what)
    return res


def _epochs(
    path: Path,
    dec: dict[str, tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]],
    warns: list[IngestWarning],
) -> pd.DataFrame:
    """One row per GGA with UNIX ``t_ns``, joined GST/RMC/VTG values (module docstring)."""
    timed = [s for s in ("GGA", "GST", "RMC", "ZDA") if len(dec[s][1])]
    seq = pd.DataFrame(
        {
            "line": np.concatenate([dec[s][1] for s in timed]),
            "kind": np.concatenate([[s] * len(dec[s][1]) for s in timed]),
            "tod": np.concatenate([dec[s][0]["tod_ms"] for s in timed]),
            "day": np.concatenate(
                [dec[s][0].get("day", np.full(len(dec[s][1]), np.nan)) for s in timed]
            ),
            "rec": np.concatenate([dec[s][2] for s in timed]),
        }
    ).sort_values("line", kind="stable", ignore_index=True)
    seq = seq[np.isfinite(seq["tod"])].reset_index(drop=True)
    tod = seq["tod"].to_numpy()
    wraps = np.concatenate(([0], np.cumsum(np.diff(tod) < -HALF_DAY_MS)))
    base = pd.Series(seq["day"].to_numpy() - wraps)
    if base.notna().any():
        base = base.ffill().bfill()
    else:
        rec = seq["rec"].to_numpy()
        if not (rec != np.iinfo(np.int64).min).any():
            raise MissingStreamError(
                path, "no date: no RMC or ZDA sentence and no recorder timestamps to put the "
                "GGA times of day on a calendar day",
            )  # fmt: skip
        r = np.where(rec != np.iinfo(np.int64).min, rec, np.nan)
        day0 = np.round((r - tod * NS_PER_MS) / NS_PER_DAY) - wraps
        base = pd.Series(day0).ffill().bfill()
        warns.append(
            IngestWarning(
                WarningKind.OTHER, "no RMC/ZDA date: the day is the recorder timestamps'", str(path)
            )
        )
    day = base.to_numpy() + wraps
    seq["t_ns"] = (day * DAY_MS + tod).astype(np.int64) * NS_PER_MS
    gga_rows = seq[seq["kind"] == "GGA"]
    g = dec["GGA"][0]
    lines = dec["GGA"][1]
    keep = np.isin(lines, gga_rows["line"].to_numpy())
    df = pd.DataFrame({k: v[keep] for k, v in g.items() if k != "tod_ms"})
    df.insert(0, "t_ns", gga_rows["t_ns"].to_numpy())
    df["rec_ns"] = dec["GGA"][2][keep]
    t = df["t_ns"].to_numpy()
    for s, cols in (("GST", ("sigma_n_m", "sigma_e_m", "sigma_h_m", "sigma_v_m")),):
        rows = seq[seq["kind"] == s]
        if len(rows):
            v = dec[s][0]
            sel = np.isin(dec[s][1], rows["line"].to_numpy())
            for c in cols:
                df[c] = _at(t, rows["t_ns"].to_numpy(), v[c][sel])
    vn, ve = np.full(len(df), np.nan), np.full(len(df), np.nan)
    if len(dec["VTG"][1]):  # the epoch of the timed sentence before each VTG
        prev = np.searchsorted(seq["line"].to_numpy(), dec["VTG"][1]) - 1
        tv = np.where(prev >= 0, seq["t_ns"].to_numpy()[np.maximum(prev, 0)], -1)
        vn, ve = _at(t, tv, dec["VTG"][0]["vel_n_mps"]), _at(t, tv, dec["VTG"][0]["vel_e_mps"])
    rows = seq[seq["kind"] == "RMC"]
    if len(rows):
        sel = np.isin(dec["RMC"][1], rows["line"].to_numpy())
        rn = _at(t, rows["t_ns"].to_numpy(), dec["RMC"][0]["vel_n_mps"][sel])
        re_ = _at(t, rows["t_ns"].to_numpy(), dec["RMC"][0]["vel_e_mps"][sel])
        vn, ve = np.where(np.isfinite(rn), rn, vn), np.where(np.isfinite(re_), re_, ve)
    if np.isfinite(vn).any():
        df["vel_n_mps"], df["vel_e_mps"] = vn, ve
    return df


def _at(t: np.ndarray, t_src: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``v`` at the times ``t`` where ``t_src`` has exactly that time, else NaN."""
    order = np.argsort(t_src, kind="stable")
    ts, vs = t_src[order], v[order]
    if not len(ts):
        return np.full(len(t), np.nan)
    k = np.clip(np.searchsorted(ts, t), 0, len(ts) - 1)
    return np.where(ts[k] == t, vs[k], np.nan)
