"""The two input streams as arrays: checked times, reference GPS times, INS position/velocity.

Helpers of :func:`align.align` that read the canonical :class:`~ingest.Stream` columns (units
in the names) into float arrays: latitude/longitude in rad inside, heights in m.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from align.geodesy import (
    C_en_from_latlon,
    ecef_from_llh,
    meridian_radius_m,
    ned_from_ecef_vec,
    prime_vertical_radius_m,
)
from align.pair import AlignWarning, AlignWarningKind
from ingest import RES_COURSE_DEG, RES_GROUND_SPEED_MPS, T_GPS_NS, Stream
from navbase.units import DEG_TO_RAD

VEL_COLS = ("vel_n_mps", "vel_e_mps", "vel_d_mps")
FSP_COLS = ("fsp_b_x_mps2", "fsp_b_y_mps2", "fsp_b_z_mps2")
RATE_COLS = ("rate_b_x_radps", "rate_b_y_radps", "rate_b_z_radps")


def check_increasing(stream: Stream, name: str) -> tuple[Stream, list[AlignWarning]]:
    """Drop records that do not advance time (ingest should have), with a warning."""
    t = stream.t_ns
    if t.shape[0] == 0:
        return stream, []
    prev = np.concatenate(([np.iinfo(np.int64).min], np.maximum.accumulate(t)[:-1]))
    keep = t > prev
    if keep.all():
        return stream, []
    bad = int((~keep).sum())
    first = int(np.flatnonzero(~keep)[0])
    w = AlignWarning(
        AlignWarningKind.OTHER,
        f"{name} ({stream.source}): {bad} records repeat or step back in time (first at "
        f"record {first}); dropped",
        count=bad,
    )
    return replace(stream, data=stream.data.loc[keep].reset_index(drop=True)), [w]


def reference_times(gnss: Stream, nominal: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """GPS time of each epoch (int64 ns) and whether it is known: the record's own GPS time
    (``t_gps_ns``) where present, else the stream clock's conversion."""
    m = len(gnss)
    t = np.zeros(m, np.int64) if nominal is None else nominal.copy()
    have = np.zeros(m, bool) if nominal is None else np.ones(m, bool)
    if T_GPS_NS in gnss.data.columns:
        col = gnss.data[T_GPS_NS]
        ok = col.notna().to_numpy()
        if col.dtype.kind == "f":  # NaN where absent (precision of float64: 256 ns)
            own: np.ndarray = np.where(ok, col.fillna(0).to_numpy(np.float64), 0).astype(np.int64)
        else:  # int64 or pandas' nullable Int64
            own = col.fillna(0).astype(np.int64).to_numpy()
        t = np.where(ok, own, t)
        have |= ok
    return t, have


def velocity_from_position(t_s: np.ndarray, llh: np.ndarray) -> np.ndarray:
    """NED velocity (n, 3) from positions by central differences in ECEF."""
    x = ecef_from_llh(llh)
    v_e = np.gradient(x, t_s, axis=0)
    return ned_from_ecef_vec(C_en_from_latlon(llh[:, 0], llh[:, 1]), v_e)


def ins_arrays(ins: Stream) -> tuple[np.ndarray, np.ndarray, bool]:
    """INS llh (n, 3) [rad, rad, m] and NED velocity (n, 3) or NaN; True if velocity logged."""
    df = ins.data
    llh = np.stack(
        [
            df["lat_deg"].to_numpy(np.float64) * DEG_TO_RAD,
            df["lon_deg"].to_numpy(np.float64) * DEG_TO_RAD,
            df["alt_m"].to_numpy(np.float64),
        ],
        axis=1,
    )
    if ins.has(*VEL_COLS):
        return llh, df[list(VEL_COLS)].to_numpy(np.float64), True
    return llh, np.full_like(llh, np.nan), False


def quantisation_variance(
    stream: Stream, llh: np.ndarray, vel_ned_mps: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Variance of the rounding of ``stream``'s logged integer fields (``Stream.resolution``)
    in NED at the epochs of ``llh`` (m, 3) [rad, rad, m] and ``vel_ned_mps`` (m, 3).

    Uniform quantisation: LSB²/12 per field. Latitude/longitude LSBs become north/east metres
    ((R_M + h)·Δφ, (R_N + h)·cos φ·Δλ), height and Cartesian velocities are used as they are; a
    velocity logged as ground speed v and course χ (LSBs Δv, Δχ) has along-track variance
    Δv²/12 and cross-track (v·Δχ)²/12, rotated into north/east by χ (diagonal only: the small
    N–E covariance is left out). Returns (position [m²], velocity [(m/s)²]), each (m, 3), 0 where
    nothing is quantised. An INS value interpolated between two samples has at most this
    variance ((w² + (1 − w)²)·LSB²/12).
    """
    res = stream.resolution
    m = llh.shape[0]
    pos = np.zeros((m, 3))
    vel = np.zeros((m, 3))
    if not res:
        return pos, vel
    lat, h = llh[:, 0], llh[:, 2]
    pos[:, 0] = (res.get("lat_deg", 0.0) * DEG_TO_RAD * (meridian_radius_m(lat) + h)) ** 2
    pos[:, 1] = (
        res.get("lon_deg", 0.0) * DEG_TO_RAD * (prime_vertical_radius_m(lat) + h) * np.cos(lat)
    ) ** 2
    pos[:, 2] = res.get("alt_m", 0.0) ** 2
    for j, c in enumerate(VEL_COLS):
        vel[:, j] = res.get(c, 0.0) ** 2
    if RES_GROUND_SPEED_MPS in res or RES_COURSE_DEG in res:
        speed = np.hypot(vel_ned_mps[:, 0], vel_ned_mps[:, 1])
        course = np.arctan2(vel_ned_mps[:, 1], vel_ned_mps[:, 0])
        along = res.get(RES_GROUND_SPEED_MPS, 0.0) ** 2
        cross = (speed * res.get(RES_COURSE_DEG, 0.0) * DEG_TO_RAD) ** 2
        c2, s2 = np.cos(course) ** 2, np.sin(course) ** 2
        vel[:, 0] += c2 * along + s2 * cross
        vel[:, 1] += s2 * along + c2 * cross
    return np.nan_to_num(pos / 12.0), np.nan_to_num(vel / 12.0)


#: a mean vertical INS − reference difference above this (m) points at different datums
DATUM_SUSPECT_M = 15.0


def datum_warnings(ins: Stream, gnss: Stream, dpos_valid: np.ndarray) -> list[AlignWarning]:
    """Warn when the two altitudes are on different (or unknown) datums and differ a lot."""
    if dpos_valid.shape[0] == 0:
        return []
    mean_d = float(np.nanmean(dpos_valid[:, 2]))
    if abs(mean_d) <= DATUM_SUSPECT_M:
        return []
    return [
        AlignWarning(
            AlignWarningKind.OTHER,
            f"INS − reference height is {-mean_d:+.1f} m on average: the altitudes may be on "
            f"different datums (INS {ins.alt_datum}, reference {gnss.alt_datum}); vertical "
            "differences include it",
        )
    ]
