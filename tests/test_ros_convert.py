"""ENU/FLU (ROS) ↔ NED/FRD (navcert) conversions on tables of hand-checked cases."""

from __future__ import annotations

import numpy as np
import pytest

from ingest.ros.convert import (
    enu_to_ned,
    euler_to_quat_nb,
    flu_to_frd,
    quat_nb_to_euler,
    quat_nb_to_ros,
    quat_ros_to_nb,
)
from navbase.rotation import multiply as quat_mul
from navbase.rotation import rotate
from navbase.rotation import slerp as quat_slerp
from navbase.rotation import to_dcm as quat_to_dcm

S = np.sqrt(0.5)

# (v_enu, v_ned): east/north/up → north/east/down
VEC_WORLD = [
    ((1, 0, 0), (0, 1, 0)),  # east
    ((0, 1, 0), (1, 0, 0)),  # north
    ((0, 0, 1), (0, 0, -1)),  # up
    ((3, -4, 2), (-4, 3, -2)),
]
# (v_flu, v_frd): forward/left/up → forward/right/down
VEC_BODY = [
    ((1, 0, 0), (1, 0, 0)),
    ((0, 1, 0), (0, -1, 0)),  # left = −right
    ((0, 0, 1), (0, 0, -1)),  # up = −down
    ((0, 0, 9.81), (0, 0, -9.81)),  # accelerometer at rest: specific force points up
]
# (ROS quaternion w, x, y, z of FLU→ENU; expected (roll, pitch, yaw) of FRD→NED in rad)
QUAT_TABLE = [
    ((1, 0, 0, 0), (0.0, 0.0, np.pi / 2)),  # ROS identity: nose east → yaw 90°
    ((S, 0, 0, S), (0.0, 0.0, 0.0)),  # ROS yaw +90° (CCW from east): nose north → yaw 0
    ((S, 0, 0, -S), (0.0, 0.0, np.pi)),  # ROS yaw −90°: nose south → yaw 180°
    ((0, 0, 0, 1), (0.0, 0.0, -np.pi / 2)),  # ROS yaw 180°: nose west → yaw −90°
]


@pytest.mark.parametrize(("enu", "ned"), VEC_WORLD)
def test_enu_to_ned_table(enu: tuple[float, ...], ned: tuple[float, ...]) -> None:
    assert enu_to_ned(np.array([enu], float))[0] == pytest.approx(ned)
    assert enu_to_ned(np.array([ned], float))[0] == pytest.approx(enu)  # involution


@pytest.mark.parametrize(("flu", "frd"), VEC_BODY)
def test_flu_to_frd_table(flu: tuple[float, ...], frd: tuple[float, ...]) -> None:
    assert flu_to_frd(np.array([flu], float))[0] == pytest.approx(frd)


@pytest.mark.parametrize(("q_ros", "rpy"), QUAT_TABLE)
def test_ros_quaternion_to_nb_euler_table(q_ros: tuple[float, ...], rpy: tuple[float, ...]) -> None:
    q_nb = quat_ros_to_nb(np.array([q_ros], float))
    got = quat_nb_to_euler(q_nb)[0]
    d = (got - np.array(rpy) + np.pi) % (2 * np.pi) - np.pi
    assert np.abs(d).max() < 1e-12


def test_pitch_and_roll_signs() -> None:
    """Nose north and up by 30° in ROS is pitch +30° in NED/FRD; right wing down is roll +."""
    a = np.deg2rad(30)
    yaw_north = np.array([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])
    # rotation about ROS body y (left) by −30° raises the nose
    pitch_up = np.array([np.cos(-a / 2), 0, np.sin(-a / 2), 0])
    q = quat_mul(yaw_north, pitch_up)[None]
    assert quat_nb_to_euler(quat_ros_to_nb(q))[0] == pytest.approx([0, a, 0], abs=1e-12)
    # rotation about ROS body x (forward) by +30° raises the left wing (y → z), i.e. lowers
    # the right wing: roll +30° (x is the same axis in FLU and FRD)
    roll_right = np.array([np.cos(a / 2), np.sin(a / 2), 0, 0])
    q = quat_mul(yaw_north, roll_right)[None]
    assert quat_nb_to_euler(quat_ros_to_nb(q))[0] == pytest.approx([a, 0, 0], abs=1e-12)


def test_quaternion_matches_matrix_definition() -> None:
    """C_nb = T_ne · R(q_ros) · T_fb for random attitudes, and the inverse round trips."""
    rng = np.random.default_rng(3)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    T_ne = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]], float)
    T_fb = np.diag([1.0, -1.0, -1.0])
    want = T_ne @ quat_to_dcm(q) @ T_fb
    got = quat_to_dcm(quat_ros_to_nb(q))
    assert np.abs(got - want).max() < 1e-12
    back = quat_nb_to_ros(quat_ros_to_nb(q))
    assert np.abs(quat_to_dcm(back) - quat_to_dcm(q)).max() < 1e-12


def test_vector_rotation_consistent_with_frames() -> None:
    """A body vector rotated in ROS then converted equals converted then rotated in NED."""
    rng = np.random.default_rng(4)
    q = rng.normal(size=(20, 4))
    v_flu = rng.normal(size=(20, 3))
    a = enu_to_ned(rotate(q / np.linalg.norm(q, axis=1, keepdims=True), v_flu))
    b = rotate(quat_ros_to_nb(q), flu_to_frd(v_flu))
    assert np.abs(a - b).max() < 1e-12


def test_euler_round_trip_and_slerp() -> None:
    rpy = np.array([[0.1, -0.2, 3.0], [-1.0, 0.5, -2.0]])
    assert quat_nb_to_euler(euler_to_quat_nb(rpy)) == pytest.approx(rpy, abs=1e-12)
    q0 = euler_to_quat_nb(np.array([[0, 0, 0.0]]))
    q1 = euler_to_quat_nb(np.array([[0, 0, 1.0]]))
    mid = quat_slerp(q0, q1, np.array([0.25]))
    assert quat_nb_to_euler(mid)[0] == pytest.approx([0, 0, 0.25], abs=1e-12)
    # q and −q are the same rotation: slerp takes the short way
    mid = quat_slerp(q0, -q1, np.array([0.5]))
    assert quat_nb_to_euler(mid)[0] == pytest.approx([0, 0, 0.5], abs=1e-12)
