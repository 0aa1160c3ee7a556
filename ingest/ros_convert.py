"""The one place where ROS frame conventions become navcert's NED/FRD (and back).

ROS (REP-103, REP-145) expresses world-fixed quantities in **ENU** (x east, y north, z up)
and body quantities in **FLU** (x forward, y left, z up). navcert uses **NED** and **FRD**
(see :mod:`ingest`). The two fixed rotations are

* ``T_ne`` (ENU → NED): ``(e, n, u) -> (n, e, -u)``, a rotation by π about ``(1, 1, 0)/√2``,
  quaternion ``(0, 1/√2, 1/√2, 0)``;
* ``T_fb`` (FRD → FLU, its own inverse): ``(x, y, z) -> (x, -y, -z)``, a rotation by π
  about x, quaternion ``(0, 1, 0, 0)``.

A ROS orientation quaternion ``q_ros`` (``sensor_msgs/Imu.orientation``, ``Odometry.pose``)
rotates body FLU vectors into ENU: ``v_enu = R(q_ros) v_flu``. Hence

``C_nb = T_ne · R(q_ros) · T_fb``  and  ``q_nb = q_ne ⊗ q_ros ⊗ q_fb``.

Quaternions here are arrays of shape ``(n, 4)`` **scalar first** ``(w, x, y, z)``; ROS
messages store them ``(x, y, z, w)`` and the readers reorder them before calling these
functions. Every function is vectorised over the first axis.
"""

from __future__ import annotations

import numpy as np

_S = np.sqrt(0.5)
#: ENU → NED rotation as a quaternion, scalar first.
Q_NED_ENU = np.array([0.0, _S, _S, 0.0])
#: FRD → FLU rotation (π about x) as a quaternion, scalar first; its own inverse up to sign.
Q_FLU_FRD = np.array([0.0, 1.0, 0.0, 0.0])


def enu_to_ned(v_enu: np.ndarray) -> np.ndarray:
    """World vectors ENU → NED, shape (n, 3) → (n, 3), any unit."""
    v = np.asarray(v_enu, dtype=np.float64)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def ned_to_enu(v_ned: np.ndarray) -> np.ndarray:
    """World vectors NED → ENU, shape (n, 3) → (n, 3); the same swap (it is an involution)."""
    return enu_to_ned(v_ned)


def flu_to_frd(v_flu: np.ndarray) -> np.ndarray:
    """Body vectors FLU → FRD, shape (n, 3) → (n, 3), any unit (rates, specific force)."""
    v = np.asarray(v_flu, dtype=np.float64)
    return np.stack([v[..., 0], -v[..., 1], -v[..., 2]], axis=-1)


def frd_to_flu(v_frd: np.ndarray) -> np.ndarray:
    """Body vectors FRD → FLU, shape (n, 3) → (n, 3) (an involution)."""
    return flu_to_frd(v_frd)


def quat_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p ⊗ q`` of scalar-first quaternions, shapes broadcast to (n, 4)."""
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


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """Unit quaternions with non-negative scalar part, shape (n, 4); zero rows become NaN."""
    q = np.asarray(q, dtype=np.float64)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(norm > 0, q / norm, np.nan)
    sign = np.where(out[..., :1] < 0, -1.0, 1.0)
    return np.asarray(out * sign)


def quat_ros_to_nb(q_ros_wxyz: np.ndarray) -> np.ndarray:
    """ROS orientation (body FLU → ENU) → ``q_nb`` (body FRD → NED); (n, 4) scalar first."""
    q = quat_mul(quat_mul(Q_NED_ENU, q_ros_wxyz), Q_FLU_FRD)
    return quat_normalize(q)


def quat_nb_to_ros(q_nb_wxyz: np.ndarray) -> np.ndarray:
    """``q_nb`` (body FRD → NED) → ROS orientation (FLU → ENU); (n, 4) scalar first.

    The inverse of :func:`quat_ros_to_nb`: ``q_ros = q_ne* ⊗ q_nb ⊗ q_fb*``; both fixed
    rotations are by π, so each conjugate equals the negated quaternion and the signs cancel.
    """
    q = quat_mul(quat_mul(Q_NED_ENU, q_nb_wxyz), Q_FLU_FRD)
    return quat_normalize(q)


def quat_to_dcm(q_wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrices of scalar-first unit quaternions, (n, 4) → (n, 3, 3)."""
    q = np.asarray(q_wxyz, dtype=np.float64)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def rotate(q_wxyz: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``R(q) v`` for (n, 4) quaternions and (n, 3) vectors → (n, 3)."""
    return np.asarray(np.einsum("nij,nj->ni", quat_to_dcm(q_wxyz), np.asarray(v, np.float64)))


def quat_nb_to_euler(q_nb_wxyz: np.ndarray) -> np.ndarray:
    """``q_nb`` → aerospace 3-2-1 Euler angles ``(roll, pitch, yaw)`` in rad, (n, 4) → (n, 3).

    roll = atan2(C32, C33), pitch = −asin(C31), yaw = atan2(C21, C11) of ``C_nb``;
    yaw in (−π, π].
    """
    C = quat_to_dcm(q_nb_wxyz)
    roll = np.arctan2(C[..., 2, 1], C[..., 2, 2])
    pitch = -np.arcsin(np.clip(C[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(C[..., 1, 0], C[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


def euler_to_quat_nb(rpy_rad: np.ndarray) -> np.ndarray:
    """Aerospace 3-2-1 Euler angles (n, 3) rad → ``q_nb`` (n, 4), scalar first, w ≥ 0."""
    rpy = np.asarray(rpy_rad, dtype=np.float64)
    hr, hp, hy = rpy[..., 0] / 2, rpy[..., 1] / 2, rpy[..., 2] / 2
    cr, sr, cp, sp, cy, sy = np.cos(hr), np.sin(hr), np.cos(hp), np.sin(hp), np.cos(hy), np.sin(hy)
    q = np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )
    return quat_normalize(q)


def quat_slerp(q0: np.ndarray, q1: np.ndarray, frac: np.ndarray) -> np.ndarray:
    """Spherical interpolation between unit quaternions, (n, 4), (n, 4), (n,) → (n, 4).

    Takes the shorter arc (q and −q are the same rotation); falls back to normalised linear
    interpolation when the two are within 1e-6 rad of each other.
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
    return quat_normalize(w0 * q0 + w1 * q1)
