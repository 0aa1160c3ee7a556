"""Vectorised unit-quaternion algebra (scalar first ``(w, x, y, z)``), shapes (..., 4).

``q_nb`` represents ``C_nb`` (body FRD → NED): ``v_n = rotate(q_nb, v_b)``. Euler angles are
the aerospace 3-2-1 sequence (yaw about D, then pitch, then roll), radians; ``C_nb =
Rz(yaw) Ry(pitch) Rx(roll)``, which is scipy's ``Rotation.from_euler("ZYX", [yaw, pitch,
roll])``. The closed forms here agree with scipy's ``Rotation`` to rounding (tests/
test_navbase_rotation.py checks it) and are kept because they run on plain (..., 4) arrays in
the hot loops (the strapdown integrator, per-epoch attitude of every reader) without building
``Rotation`` objects; :func:`slerp` is the SLERP of scipy's ``Slerp`` for one pair per row.
"""

from __future__ import annotations

import numpy as np


def multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product p ⊗ q, shapes (..., 4) broadcast."""
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    pw, px, py, pz = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    qw, qx, qy, qz = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def conjugate(q: np.ndarray) -> np.ndarray:
    """Inverse of a unit quaternion, (..., 4)."""
    out = q.copy()
    out[..., 1:] *= -1.0
    return out


def from_rotvec(rv: np.ndarray) -> np.ndarray:
    """Unit quaternion of the rotation vector ``rv`` [rad], (..., 3) → (..., 4).

    Uses the Taylor series below 1e-4 rad so that tiny increments keep full precision.
    """
    theta2 = np.sum(rv * rv, axis=-1)
    theta = np.sqrt(theta2)
    small = theta < 1e-4
    safe = np.where(small, 1.0, theta)
    k = np.where(small, 0.5 - theta2 / 48.0 + theta2 * theta2 / 3840.0, np.sin(0.5 * safe) / safe)
    w = np.where(
        small, 1.0 - theta2 / 8.0 + theta2 * theta2 / 384.0, np.cos(0.5 * np.where(small, 0, theta))
    )
    return np.concatenate([w[..., None], k[..., None] * rv], axis=-1)


def to_rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vector [rad] (..., 3) of unit quaternion(s) (..., 4), angle in [0, π]."""
    q = np.where(q[..., :1] < 0.0, -q, q)
    v = q[..., 1:]
    s = np.sqrt(np.sum(v * v, axis=-1))
    w = q[..., 0]
    angle = 2.0 * np.arctan2(s, w)
    small = s < 1e-8
    safe = np.where(small, 1.0, s)
    # for small s: angle/s ≈ 2/w (1 + s²/(3w²)) ; exact enough below 1e-8
    k = np.where(small, 2.0 / w * (1.0 - s * s / (3.0 * w * w)), angle / safe)
    result: np.ndarray = k[..., None] * v
    return result


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (..., 3) by unit quaternions q (..., 4): C(q) @ v."""
    qv = q[..., 1:]
    t = 2.0 * np.cross(qv, v)
    return np.asarray(v + q[..., :1] * t + np.cross(qv, t))


def from_euler(yaw_rad: np.ndarray, pitch_rad: np.ndarray, roll_rad: np.ndarray) -> np.ndarray:
    """q_nb from 3-2-1 Euler angles [rad] (shapes (n,)) → (n, 4)."""
    cy, sy = np.cos(0.5 * yaw_rad), np.sin(0.5 * yaw_rad)
    cp, sp = np.cos(0.5 * pitch_rad), np.sin(0.5 * pitch_rad)
    cr, sr = np.cos(0.5 * roll_rad), np.sin(0.5 * roll_rad)
    return np.stack(
        [
            cy * cp * cr + sy * sp * sr,
            cy * cp * sr - sy * sp * cr,
            cy * sp * cr + sy * cp * sr,
            sy * cp * cr - cy * sp * sr,
        ],
        axis=-1,
    )


def to_euler(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(yaw, pitch, roll) [rad] of q_nb (..., 4); yaw in (−π, π]."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return yaw, pitch, roll


def to_dcm(q: np.ndarray) -> np.ndarray:
    """Direction cosine matrix (..., 3, 3) of unit quaternions q (..., 4) (NaN stays NaN)."""
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def normalize(q: np.ndarray) -> np.ndarray:
    """Unit quaternions with non-negative scalar part, shape (..., 4); zero rows become NaN."""
    q = np.asarray(q, dtype=np.float64)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(norm > 0, q / norm, np.nan)
    sign = np.where(out[..., :1] < 0, -1.0, 1.0)
    return np.asarray(out * sign)


#: how far from 1 a recorded quaternion's norm may be and still be an attitude (a publisher's
#: rounding, single-precision storage); beyond it the record is damaged, not an attitude
UNIT_NORM_TOLERANCE = 0.1


def is_unit(q: np.ndarray, tol: float = UNIT_NORM_TOLERANCE) -> np.ndarray:
    """(…,) bool: ``q`` (…, 4) is finite with ‖q‖ within ``tol`` of 1 (a huge component from a
    damaged record overflows the norm to inf and is refused, without a warning)."""
    with np.errstate(over="ignore", invalid="ignore"):
        n = np.linalg.norm(q, axis=-1)
    return np.asarray(np.isfinite(q).all(axis=-1) & (np.abs(n - 1.0) <= tol))


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrices [v×] of stacked vectors: (..., 3) → (..., 3, 3)."""
    v = np.asarray(v, dtype=np.float64)
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack(
        [np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], -2
    )


def cumulative_product(q: np.ndarray, block: int = 512) -> np.ndarray:
    """Running products P_k = q_0 ⊗ q_1 ⊗ … ⊗ q_{k−1}, shape (n + 1, 4), P_0 = identity.

    Blocked scan: the products inside blocks of ``block`` elements are accumulated for all
    blocks at once (``block`` vectorised steps), then each block is prefixed by the product
    of the blocks before it. Renormalised at the end.
    """
    n = q.shape[0]
    n_blocks = -(-n // block)
    padded = np.zeros((n_blocks * block, 4))
    padded[:, 0] = 1.0
    padded[:n] = q
    grid = padded.reshape(n_blocks, block, 4)
    inner = np.empty_like(grid)
    inner[:, 0] = grid[:, 0]
    for i in range(1, block):
        inner[:, i] = multiply(inner[:, i - 1], grid[:, i])
    # product of all blocks before block b (sequential over blocks, in plain arrays)
    before = np.empty((n_blocks, 4))
    before[0] = (1.0, 0.0, 0.0, 0.0)
    for b in range(1, n_blocks):
        before[b] = multiply(before[b - 1], inner[b - 1, -1])
    full = multiply(before[:, None, :], inner).reshape(-1, 4)[:n]
    out = np.empty((n + 1, 4))
    out[0] = (1.0, 0.0, 0.0, 0.0)
    out[1:] = full
    out /= np.linalg.norm(out, axis=-1, keepdims=True)
    return out


def slerp(q0: np.ndarray, q1: np.ndarray, frac: np.ndarray) -> np.ndarray:
    """Spherical interpolation between unit quaternions, (n, 4), (n, 4), (n,) → (n, 4).

    Takes the shorter arc (q and −q are the same rotation); falls back to normalised linear
    interpolation when the two are within 1e-6 rad of each other (an error below 1e-18).
    The result is normalised with a non-negative scalar part; NaN rows stay NaN.
    """
    q0 = np.asarray(q0, dtype=np.float64)
    q1 = np.asarray(q1, dtype=np.float64)
    t = np.asarray(frac, dtype=np.float64)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    small = theta < 1e-6
    with np.errstate(invalid="ignore", divide="ignore"):
        sin_t = np.sin(theta)
        w0 = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / sin_t)
        w1 = np.where(small, t, np.sin(t * theta) / sin_t)
    return normalize(w0 * q0 + w1 * q1)
