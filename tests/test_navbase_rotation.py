"""navbase.rotation's closed forms against scipy's Rotation/Slerp (the reference they replace
in the hot loops): Euler ↔ quaternion, DCM, rotate, multiply, rotation vectors, SLERP."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from navbase import rotation as qr


def _scipy_q(r: Rotation) -> np.ndarray:
    xyzw = r.as_quat()
    return np.column_stack([xyzw[:, 3], xyzw[:, :3]])


def _same_rotation(a: np.ndarray, b: np.ndarray) -> None:
    sign = np.sign(np.sum(a * b, axis=-1, keepdims=True))  # q and −q are one rotation
    np.testing.assert_allclose(a, sign * b, atol=1e-12)


def test_closed_forms_agree_with_scipy() -> None:
    rng = np.random.default_rng(7)
    n = 500
    yaw, pitch, roll = rng.uniform(-np.pi, np.pi, n), rng.uniform(-1.5, 1.5, n), rng.uniform(
        -np.pi, np.pi, n)  # fmt: skip
    r = Rotation.from_euler("ZYX", np.column_stack([yaw, pitch, roll]))
    q = qr.from_euler(yaw, pitch, roll)
    _same_rotation(q, _scipy_q(r))
    np.testing.assert_allclose(qr.to_dcm(q), r.as_matrix(), atol=1e-12)
    got = np.column_stack(qr.to_euler(q))
    np.testing.assert_allclose(got, r.as_euler("ZYX"), atol=1e-9)
    v = rng.standard_normal((n, 3))
    np.testing.assert_allclose(qr.rotate(q, v), r.apply(v), atol=1e-12)
    r2 = Rotation.random(n, random_state=3)
    _same_rotation(qr.multiply(q, _scipy_q(r2)), _scipy_q(r * r2))
    rv = rng.normal(0.0, 1.0, (n, 3))
    _same_rotation(qr.from_rotvec(rv), _scipy_q(Rotation.from_rotvec(rv)))
    np.testing.assert_allclose(qr.to_rotvec(qr.from_rotvec(rv * 0.5)), rv * 0.5, atol=1e-10)
    np.testing.assert_allclose(qr.skew(v) @ v[0], np.cross(v, v[0]), atol=1e-12)


def test_slerp_agrees_with_scipy() -> None:
    rng = np.random.default_rng(8)
    r = Rotation.random(2, random_state=5)
    frac = rng.uniform(0.0, 1.0, 50)
    want = _scipy_q(Slerp([0.0, 1.0], r)(frac))
    q0, q1 = _scipy_q(r)
    got = qr.slerp(np.broadcast_to(q0, (50, 4)), np.broadcast_to(q1, (50, 4)), frac)
    _same_rotation(got, want)


def test_is_unit_refuses_damaged_quaternions_without_warning() -> None:
    """A recorded attitude is a unit quaternion to within a publisher's rounding; a flipped
    exponent (a huge or tiny component) or a zero/NaN record is not one, and is refused
    rather than normalised into a wrong attitude (no overflow warning escapes)."""
    import warnings

    from navbase.rotation import is_unit

    q = np.array(
        [
            [1.0, 0.0, 0.0, 0.0],
            [0.5, 0.5, 0.5, 0.5 + 1e-7],  # single-precision rounding
            [0.7071, 0.0, 0.0, 0.7071],
            [1e300, 0.5, 0.5, 0.5],  # a flipped exponent: the norm overflows
            [0.5, 0.5, 3.0e-20, 0.5],  # 0.75 norm: a component lost
            [0.0, 0.0, 0.0, 0.0],
            [np.nan, 0.0, 0.0, 1.0],
        ]
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ok = is_unit(q)
    assert ok.tolist() == [True, True, True, False, False, False, False]
