"""Turn decoded ROS / MCAP topics into canonical INS, GNSS and IMU streams (NED/FRD).

Each chosen topic becomes columns by the field rules of :mod:`ingest.ros.columns` (frame
conversions: :mod:`ingest.ros.convert`); this module puts them on common epochs and makes
the streams (:func:`assemble_streams`).

Time: header stamp (ClockKind.ROS, UNIX-like) or, where a stamp is zero, the container's
receive time (a warning counts them). The navcert metadata (:mod:`ingest.ros.meta`)
restores the clock and altitude datum of files navcert wrote.

INS assembly: the INS epochs are those of its position topic (else attitude, else velocity
topic); the other topics are interpolated onto them — linearly for vectors, slerp for
quaternions — only between two samples at most :data:`MAX_GAP_FACTOR` × that topic's median
step apart (an exact time match is always taken); elsewhere the values are NaN. The GNSS
velocity is put on the GNSS position epochs in the same way; its fix type, satellites and
HDOP (a GnssStatus topic) are the nearest message's, its ``t_gps_ns`` comes from a
TimeReference topic (:func:`gps_time_onto`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ingest.cleanup import finalize_stream
from ingest.errors import IngestWarning, WarningKind
from ingest.flightlog import AltitudeDatum, ClockKind, Role, Stream
from ingest.ros.columns import (
    Cols,
    attitude_cols,
    gps_ns,
    imu_cols,
    int_if_whole,
    position_cols,
    quat_cols,
    solution_cols,
    velocity_cols,
)
from ingest.ros.decode import TopicData
from ingest.ros.fields import J_INS, NAVSATFIX
from ingest.ros.meta import stream_meta
from ingest.ros.roles import RolePlan
from navbase import rotation

MAX_GAP_FACTOR = 2.5
#: altitude datum of each position type by its definition (navcert metadata overrides it)
DATUM_OF_TYPE = {NAVSATFIX: AltitudeDatum.ELLIPSOID, J_INS: AltitudeDatum.ELLIPSOID}

Streams = tuple[Stream | None, Stream | None, Stream | None]


def topic_times(td: TopicData, path: str, warnings: list[IngestWarning]) -> np.ndarray:
    """Header stamps, with the receive time where a stamp is zero (warned), int64 ns (n,)."""
    t = td.t_stamp_ns.copy()
    zero = (t == 0) & (td.t_recv_ns != 0)  # a stamp of 0 logged at time 0 is just time 0
    if zero.any():
        t[zero] = td.t_recv_ns[zero]
        warnings.append(
            IngestWarning(
                WarningKind.OTHER,
                f"{td.topic}: {int(zero.sum())} messages have a zero header stamp; "
                "their receive time is used instead",
                path,
                index=int(np.flatnonzero(zero)[0]),
                count=int(zero.sum()),
            )
        )
    return t


def median_step(t_ns: np.ndarray) -> float:
    """The median of the positive steps of ``t_ns`` [ns] (0 when there is none): a topic
    whose messages were recorded twice has steps of 0 half the time, which must not make
    the interpolation tolerance 0."""
    d = np.diff(t_ns)
    d = d[d > 0]
    return float(np.median(d)) if len(d) else 0.0


def interp_onto(t_to: np.ndarray, t_from: np.ndarray, cols: Cols, quat: bool) -> Cols:
    """Resample columns given at ``t_from`` onto ``t_to`` (int64 ns), NaN outside tolerance.

    Exact time matches are copied; otherwise the two bracketing samples must be at most
    MAX_GAP_FACTOR × median step apart. With ``quat`` the ``q_nb_*`` columns are slerped and
    roll/pitch/yaw recomputed from the result; all other columns interpolate linearly.
    """
    n = len(t_to)
    if len(t_from) == 0:
        return {k: np.full(n, np.nan) for k in cols}
    step = median_step(t_from)
    max_gap = MAX_GAP_FACTOR * step
    i1 = np.searchsorted(t_from, t_to, side="left")
    exact = (i1 < len(t_from)) & (t_from[np.minimum(i1, len(t_from) - 1)] == t_to)
    i1c = np.clip(i1, 1, max(len(t_from) - 1, 1))
    i0c = i1c - 1
    inside = (i1 > 0) & (i1 < len(t_from))
    if len(t_from) > 1:
        gap = (t_from[i1c] - t_from[i0c]).astype(np.float64)
        inside &= gap <= max_gap
        frac = np.where(gap > 0, (t_to - t_from[i0c]) / np.where(gap > 0, gap, 1.0), 0.0)
    else:
        inside &= False
        frac = np.zeros(n)
    j = np.minimum(i1, len(t_from) - 1)
    out: Cols = {}
    qnames = [f"q_nb_{c}" for c in "wxyz"]
    for k, col in cols.items():
        if quat and (k in qnames or k in ("roll_rad", "pitch_rad", "yaw_rad")):
            continue
        c = np.asarray(col, dtype=np.float64)
        lin = c[i0c] + frac * (c[i1c] - c[i0c]) if len(c) > 1 else np.full(n, np.nan)
        out[k] = np.where(exact, c[j], np.where(inside, lin, np.nan))
    if quat and all(q in cols for q in qnames):
        q = np.stack([cols[q] for q in qnames], axis=1)
        qi = rotation.slerp(q[i0c], q[i1c], frac) if len(q) > 1 else np.full((n, 4), np.nan)
        qi = np.where(exact[:, None], q[j], np.where(inside[:, None], qi, np.nan))
        out.update(quat_cols(qi))
    return out


def gps_time_onto(t_to: np.ndarray, td: TopicData, t_from: np.ndarray) -> np.ndarray | None:
    """``t_gps_ns`` (int64) at ``t_to`` from a TimeReference topic stamped ``t_from``.

    The offset t_gps − t is taken at exact stamp matches and interpolated linearly (as
    :func:`interp_onto`) elsewhere; None unless every epoch gets a value.
    """
    t_gps = gps_ns(td.col("time_ref.sec"), td.col("time_ref.nanosec"))
    if t_gps is None:
        return None
    off = t_gps - t_from
    base = int(off[0])
    rel = interp_onto(t_to, t_from, {"rel": (off - base).astype(np.float64)}, quat=False)["rel"]
    if not np.isfinite(rel).all():
        return None
    return np.asarray(t_to + base + np.round(rel).astype(np.int64))


def status_onto(t_to: np.ndarray, td: TopicData, t_from: np.ndarray) -> Cols:
    """fix_type, num_sats, hdop from a GnssStatus topic: the nearest message at most half a
    median step away (exact matches for navcert's own files), else absent (NaN)."""
    n = len(t_to)
    out = {k: np.full(n, np.nan) for k in ("fix_type", "num_sats", "hdop")}
    if len(t_from) == 0:
        return out
    step = median_step(t_from)
    j = np.clip(np.searchsorted(t_from, t_to), 0, len(t_from) - 1)
    jl = np.maximum(j - 1, 0)
    j = np.where(np.abs(t_from[jl] - t_to) < np.abs(t_from[j] - t_to), jl, j)
    ok = np.abs(t_from[j] - t_to) <= 0.5 * step
    for k in out:
        out[k] = np.where(ok, td.col(k)[j], np.nan)
    out["num_sats"] = np.where(out["num_sats"] < 0, np.nan, out["num_sats"])
    return out


def make_stream(
    role: Role,
    cols: Mapping[str, np.ndarray],
    path: str,
    source: str,
    clock: ClockKind,
    clock_id: str,
    datum: AltitudeDatum,
    warnings: list[IngestWarning],
) -> Stream:
    """Validated :class:`Stream` from canonical columns (``t_ns`` first)."""
    df = pd.DataFrame(dict(cols))
    df, w = finalize_stream(df, role, Path(path), source)
    warnings.extend(w)
    return Stream(role, df, clock, clock_id, source, datum)


def all_nan(cols: Cols, names: list[str]) -> bool:
    return all(n not in cols or not np.isfinite(cols[n]).any() for n in names)


def assemble_ins(
    plan: RolePlan, data: Mapping[str, TopicData], times: Mapping[str, np.ndarray]
) -> tuple[np.ndarray, Cols, str] | None:
    """INS columns on its epochs (see module doc), or None when no INS topic has data."""
    parts: list[tuple[str, Cols, bool]] = []
    if plan.ins_pos:
        td = data[plan.ins_pos]
        cols = solution_cols(td) if td.msgtype == J_INS else position_cols(td)
        if td.msgtype != J_INS:
            cols = {k: cols[k] for k in ("lat_deg", "lon_deg", "alt_m")}
        parts.append((plan.ins_pos, cols, True))
    if plan.ins_att:
        a = attitude_cols(data[plan.ins_att])
        # the raw IMU topic stands in for the INS only when it carries an orientation
        needed = (
            ["q_nb_w"] if plan.ins_att == plan.imu else ["q_nb_w", "rate_b_x_radps", "fsp_b_x_mps2"]
        )
        if not all_nan(a, needed):
            parts.append((plan.ins_att, a, True))
    if plan.ins_vel:
        parts.append((plan.ins_vel, velocity_cols(data[plan.ins_vel]), False))
    parts = [p for p in parts if len(times[p[0]])]
    if not parts:
        return None
    order = sorted(
        parts, key=lambda p: 0 if p[0] == plan.ins_pos else (1 if p[0] == plan.ins_att else 2)
    )
    base_topic = order[0][0]
    t0 = times[base_topic]
    out: Cols = {"t_ns": t0}
    for topic, cols, is_quat in order:
        if topic == base_topic:
            out.update(cols)
        else:
            out.update(interp_onto(t0, times[topic], cols, quat=is_quat))
    if "lat_deg" not in out:
        for c in ("lat_deg", "lon_deg", "alt_m"):
            out[c] = np.full(len(t0), np.nan)
    source = "+".join(dict.fromkeys(p[0] for p in order))
    return t0, out, source


def assemble_streams(
    plan: RolePlan,
    data: Mapping[str, TopicData],
    path: str,
    meta: Mapping[str, Any] | None,
    warnings: list[IngestWarning],
    imu_stream: bool = True,
) -> Streams:
    """The INS, GNSS and IMU streams (None where the plan has no topic with data) from the
    decoded topics of ``plan``; ``meta`` is the file's navcert metadata, if any.
    ``imu_stream`` False: no IMU stream (its topic may still give the INS its attitude)."""
    times = {t: topic_times(td, path, warnings) for t, td in data.items()}
    datum_of = {t: DATUM_OF_TYPE.get(td.msgtype, AltitudeDatum.UNKNOWN) for t, td in data.items()}
    ins = _ins_stream(plan, data, times, datum_of, path, meta, warnings)
    gnss = imu = None
    if plan.gnss_pos and len(times[plan.gnss_pos]):
        t0 = times[plan.gnss_pos]
        cols = {"t_ns": t0, **position_cols(data[plan.gnss_pos])}
        source = plan.gnss_pos
        if plan.gnss_vel:
            vel = velocity_cols(data[plan.gnss_vel])
            cols.update(interp_onto(t0, times[plan.gnss_vel], vel, quat=False))
            source += "+" + plan.gnss_vel
        if plan.gnss_status:
            st = status_onto(t0, data[plan.gnss_status], times[plan.gnss_status])
            got_fix = np.isfinite(st["fix_type"])
            cols["fix_type"] = np.where(got_fix, st["fix_type"], cols["fix_type"]).astype(np.int64)
            for k in ("num_sats", "hdop"):
                if np.isfinite(st[k]).any():
                    cols[k] = int_if_whole(st[k]) if k == "num_sats" else st[k]
            source += "+" + plan.gnss_status
        if plan.gnss_time:
            t_gps = gps_time_onto(t0, data[plan.gnss_time], times[plan.gnss_time])
            if t_gps is not None:
                cols["t_gps_ns"] = t_gps
                source += "+" + plan.gnss_time
        clock, cid, datum = stream_meta(meta, path, Role.GNSS, datum_of[plan.gnss_pos])
        gnss = make_stream(Role.GNSS, cols, path, source, clock, cid, datum, warnings)
    if imu_stream and plan.imu and len(times[plan.imu]):
        cols = {"t_ns": times[plan.imu], **imu_cols(data[plan.imu])}
        clock, cid, _ = stream_meta(meta, path, Role.IMU, AltitudeDatum.UNKNOWN)
        imu = make_stream(
            Role.IMU, cols, path, plan.imu, clock, cid, AltitudeDatum.UNKNOWN, warnings
        )
    return ins, gnss, imu


def _ins_stream(
    plan: RolePlan,
    data: Mapping[str, TopicData],
    times: Mapping[str, np.ndarray],
    datum_of: Mapping[str, AltitudeDatum],
    path: str,
    meta: Mapping[str, Any] | None,
    warnings: list[IngestWarning],
) -> Stream | None:
    got = assemble_ins(plan, data, times)
    if got is None:
        return None
    t0, cols, source = got
    datum = datum_of.get(plan.ins_pos or "", AltitudeDatum.UNKNOWN)
    clock, cid, datum = stream_meta(meta, path, Role.INS, datum)
    if not np.isfinite(cols["lat_deg"]).any():
        warnings.append(
            IngestWarning(
                WarningKind.OTHER,
                f"INS ({source}) has no position topic: lat/lon/alt are NaN "
                "(name one with --ins-topic, or RoleOverrides(ins=...) from Python)",
                path,
            )
        )
    if plan.ins_vel and data[plan.ins_vel].msgtype == "nav_msgs/msg/Odometry":
        frame = data[plan.ins_vel].frame_id or "?"
        warnings.append(
            IngestWarning(
                WarningKind.OTHER,
                f"INS velocity from Odometry {plan.ins_vel}: pose orientation × twist, in "
                f"frame {frame!r}, assumed ENU (REP-103); wrong if that frame is not "
                "geo-referenced (e.g. wheel odometry)",
                path,
            )
        )
    if plan.ins_time:
        t_gps = gps_time_onto(t0, data[plan.ins_time], times[plan.ins_time])
        if t_gps is not None:
            cols["t_gps_ns"] = t_gps
            source += "+" + plan.ins_time
    return make_stream(Role.INS, cols, path, source, clock, cid, datum, warnings)
