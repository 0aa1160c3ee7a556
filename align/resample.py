"""The INS resampled at the reference epochs: Hermite position, linear velocity, SLERP attitude.

Times are float seconds on one origin (shape (n,) for the INS, (m,) for the query epochs).
Position is interpolated in ECEF by cubic Hermite using the INS velocity as the derivative
(error ≈ Δt⁴/384·|x⁗|: 1e-5 m at 1 Hz in a rate-one turn at 230 m/s, against
Δt²/8·|a| ≈ 0.3 m for linear interpolation); velocity linearly (error Δt²/8·|v̈|); attitude
by spherical linear interpolation on SO(3) along the shortest arc (no Euler angles, no
wrap-around at ±180°). Queries inside an INS interval longer than ``max_gap_s`` or outside
the INS span are flagged, never bridged.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from navbase import rotation

Q_COLS = ("q_nb_w", "q_nb_x", "q_nb_y", "q_nb_z")
EULER_COLS = ("roll_rad", "pitch_rad", "yaw_rad")


@dataclass(frozen=True, slots=True)
class Bracket:
    """For each query: INS index ``k`` with t[k] ≤ tq ≤ t[k+1], the fraction, and usability."""

    k: np.ndarray  # (m,) int64
    frac: np.ndarray  # (m,) in [0, 1]
    dt: np.ndarray  # (m,) interval length (s)
    inside: np.ndarray  # (m,) bool: within the INS span
    ok: np.ndarray  # (m,) bool: inside and interval ≤ max_gap_s


def bracket(t_ins: np.ndarray, tq: np.ndarray, max_gap_s: float) -> Bracket:
    """Locate each query time in the (strictly increasing) INS times."""
    n = t_ins.shape[0]
    k = np.clip(np.searchsorted(t_ins, tq, side="right") - 1, 0, n - 2)
    dt = t_ins[k + 1] - t_ins[k]
    frac = np.clip((tq - t_ins[k]) / dt, 0.0, 1.0)
    inside = (tq >= t_ins[0]) & (tq <= t_ins[-1])
    return Bracket(k, frac, dt, inside, inside & (dt <= max_gap_s))


def bracket_rows(b: Bracket) -> tuple[np.ndarray, Bracket]:
    """The INS rows (sorted, unique) the bracketed queries read, and ``b`` re-indexed onto them:
    ``lerp(y[rows], b_rows)`` equals ``lerp(y, b)`` (and ``hermite`` likewise), so a quantity
    derived row by row from the INS samples (ECEF positions, rotated velocities) need only be
    derived at ``rows``: ~2 per query instead of every INS sample (10 per 5 Hz epoch at
    50 Hz)."""
    n = int(b.k.max(initial=-1)) + 2
    read = np.zeros(n, bool)
    read[b.k] = True
    read[b.k + 1] = True
    rows = np.flatnonzero(read)
    # k + 1 follows k in ``rows`` (both are there, and no integer lies between them)
    at = np.cumsum(read) - 1
    return rows, replace(b, k=at[b.k])


def lerp(y: np.ndarray, b: Bracket) -> np.ndarray:
    """Linear interpolation of rows of ``y`` (n, k) at the bracketed queries → (m, k)."""
    out: np.ndarray = y[b.k] + (y[b.k + 1] - y[b.k]) * b.frac[:, None]
    return out


def hermite(x: np.ndarray, xdot: np.ndarray, b: Bracket) -> np.ndarray:
    """Cubic Hermite interpolation of ``x`` (n, k) with derivative ``xdot`` (n, k) → (m, k)."""
    s = b.frac[:, None]
    h = b.dt[:, None]
    s2, s3 = s * s, s * s * s
    h00 = 2 * s3 - 3 * s2 + 1
    h10 = s3 - 2 * s2 + s
    h01 = -2 * s3 + 3 * s2
    h11 = s3 - s2
    out: np.ndarray = (
        h00 * x[b.k] + h10 * h * xdot[b.k] + h01 * x[b.k + 1] + h11 * h * xdot[b.k + 1]
    )
    return out


def quat_nb(df: pd.DataFrame) -> np.ndarray | None:
    """INS attitude as scalar-first unit quaternions (n, 4): from q_nb_* else roll/pitch/yaw.

    Rows whose attitude is not finite are NaN. ``None`` when the stream has no attitude.
    """
    if all(c in df.columns for c in Q_COLS) and df[list(Q_COLS)].notna().any(axis=None):
        q = df[list(Q_COLS)].to_numpy(np.float64)
        norm = np.linalg.norm(q, axis=1, keepdims=True)
        out: np.ndarray = q / np.where(norm > 0, norm, np.nan)
        return out
    if all(c in df.columns for c in EULER_COLS) and df[list(EULER_COLS)].notna().any(axis=None):
        e = df[list(EULER_COLS)].to_numpy(np.float64)
        good = np.isfinite(e).all(axis=1)
        q = np.full((e.shape[0], 4), np.nan)
        # aerospace 3-2-1: C_nb = Rz(yaw) Ry(pitch) Rx(roll) (intrinsic Z, Y', X''), the closed
        # form of navbase.rotation (scipy's Rotation.from_euler to rounding): importing
        # scipy.spatial for this one call would cost the align stage ~0.25 s
        g = e[good]
        q[good] = rotation.from_euler(g[:, 2], g[:, 1], g[:, 0])
        return q
    return None


def slerp_C_nb(q_nb: np.ndarray, b: Bracket) -> tuple[np.ndarray, np.ndarray]:
    """C_nb (m, 3, 3) by SLERP between the bracketing quaternions; also a finiteness mask (m,).

    Along the shortest arc: the second quaternion's sign is flipped when the two are more than
    180° apart as 4-vectors, so q and −q give the same result and headings across ±180°
    interpolate correctly.
    """
    qa, qb = q_nb[b.k], q_nb[b.k + 1]
    good = np.isfinite(qa).all(axis=1) & np.isfinite(qb).all(axis=1)
    q = rotation.slerp(qa, qb, b.frac)
    C = rotation.to_dcm(q)
    C[~good] = np.nan
    return C, good


def interval_mean(t_ins: np.ndarray, y: np.ndarray, tq: np.ndarray) -> np.ndarray:
    """Mean of INS rows ``y`` (n, k) with time in (tq[i−1], tq[i]] for each query → (m, k).

    The first query uses an interval of one median query step. Where an interval holds no INS
    sample (reference faster than the INS), the value is interpolated linearly instead. NaN
    samples are left out of the mean.
    """
    step = float(np.median(np.diff(tq))) if tq.shape[0] > 1 else 0.0
    edges = np.concatenate(([tq[0] - step], tq))
    # samples with t ≤ edge (1 ns of slack: float seconds of ns-exact coincident stamps)
    idx = np.searchsorted(t_ins, edges + 1e-9, side="right")
    fin = np.isfinite(y)
    cs = np.concatenate((np.zeros((1, y.shape[1])), np.cumsum(np.where(fin, y, 0.0), axis=0)))
    cn = np.concatenate((np.zeros((1, y.shape[1])), np.cumsum(fin, axis=0)))
    total = cs[idx[1:]] - cs[idx[:-1]]
    count = cn[idx[1:]] - cn[idx[:-1]]
    out: np.ndarray = np.where(count > 0, total / np.maximum(count, 1), np.nan)
    empty = ~(count > 0)
    if empty.any():
        for j in range(y.shape[1]):
            ok = fin[:, j]
            if ok.sum() >= 2:
                col = np.interp(tq, t_ins[ok], y[ok, j], left=np.nan, right=np.nan)
                out[:, j] = np.where(empty[:, j], col, out[:, j])
    return out
