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

from navbase import rotation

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


def quat_ros_to_nb(q_ros_wxyz: np.ndarray) -> np.ndarray:
    """ROS orientation (body FLU → ENU) → ``q_nb`` (body FRD → NED); (n, 4) scalar first."""
    q = rotation.multiply(rotation.multiply(Q_NED_ENU, q_ros_wxyz), Q_FLU_FRD)
    return rotation.normalize(q)


def quat_nb_to_ros(q_nb_wxyz: np.ndarray) -> np.ndarray:
    """``q_nb`` (body FRD → NED) → ROS orientation (FLU → ENU); (n, 4) scalar first.

    The inverse of :func:`quat_ros_to_nb`: ``q_ros = q_ne* ⊗ q_nb ⊗ q_fb*``; both fixed
    rotations are by π, so each conjugate equals the negated quaternion and the signs cancel.
    """
    q = rotation.multiply(rotation.multiply(Q_NED_ENU, q_nb_wxyz), Q_FLU_FRD)
    return rotation.normalize(q)


def quat_nb_to_euler(q_nb_wxyz: np.ndarray) -> np.ndarray:
    """``q_nb`` → aerospace 3-2-1 Euler angles ``(roll, pitch, yaw)`` in rad, (n, 4) → (n, 3);
    yaw in (−π, π] (:func:`navbase.rotation.to_euler` in ROS's column order)."""
    yaw, pitch, roll = rotation.to_euler(np.asarray(q_nb_wxyz, dtype=np.float64))
    return np.stack([roll, pitch, yaw], axis=-1)


def euler_to_quat_nb(rpy_rad: np.ndarray) -> np.ndarray:
    """Aerospace 3-2-1 Euler angles (n, 3) rad → ``q_nb`` (n, 4), scalar first, w ≥ 0."""
    rpy = np.asarray(rpy_rad, dtype=np.float64)
    return rotation.normalize(rotation.from_euler(rpy[..., 2], rpy[..., 1], rpy[..., 0]))
