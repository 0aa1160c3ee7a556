"""Resampling: Hermite position on a turn, SLERP attitude across ±180°, gaps, interval means."""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation, Slerp
from test_align_synth import Track

from align.geodesy import C_en_from_latlon, ecef_from_ned_vec
from align.resample import (
    bracket,
    bracket_rows,
    hermite,
    interval_mean,
    lerp,
    quat_nb,
    slerp_C_nb,
)


def test_hermite_position_on_a_turn_beats_linear_by_orders() -> None:
    """A rate-3°/s turn at 120 m/s sampled at 1 Hz: Hermite error ≈ Δt⁴/384·v·ω³ ≈ 4e-5 m."""
    tr = Track(segments=((2000.0, 0.05),), climb_amp_m=0.0)
    t = np.arange(0.0, 600.0, 1.0)
    s = tr.at(t)
    C = C_en_from_latlon(s["llh"][:, 0], s["llh"][:, 1])
    v_e = ecef_from_ned_vec(C, s["vel_n"])
    tq = np.arange(0.5, 599.0, 1.0) + 0.123
    truth = tr.at(tq)["x_e"]
    b = bracket(t, tq, 1.5)
    assert b.ok.all()
    err_h = np.max(np.linalg.norm(hermite(s["x_e"], v_e, b) - truth, axis=1))
    err_l = np.max(np.linalg.norm(lerp(s["x_e"], b) - truth, axis=1))
    assert err_h < 2e-4  # m
    assert 0.5 < err_l < 1.0  # ≈ Δt²/8·v·ω = 0.75 m
    # the velocity, linearly interpolated: error ≈ Δt²/8·v·ω² = 0.04 m/s at 1 Hz
    v_err = np.max(np.abs(lerp(s["vel_n"], b) - tr.at(tq)["vel_n"]))
    assert v_err < 0.05


def _rot_yaw(yaw_deg: np.ndarray) -> Rotation:
    e = np.stack([np.radians(yaw_deg), np.zeros_like(yaw_deg), np.radians(10 + 0 * yaw_deg)], 1)
    return Rotation.from_euler("ZYX", e)


def test_slerp_across_plus_minus_180_degrees() -> None:
    t = np.array([0.0, 1.0, 2.0])
    yaw = np.array([178.0, -179.0, -176.0])  # through 180°, 3° per second
    q = _rot_yaw(yaw).as_quat(scalar_first=True)
    q[1] *= -1.0  # q and −q are the same attitude
    tq = np.array([0.5, 1.0, 1.5])
    b = bracket(t, tq, 1.5)
    C, ok = slerp_C_nb(q, b)
    assert ok.all()
    yaw_out = np.degrees(Rotation.from_matrix(C).as_euler("ZYX")[:, 0])
    assert np.allclose(np.mod(yaw_out + 360, 360), [179.5, 181.0, 182.5], atol=1e-9)
    # same as scipy's Slerp on the same key rotations
    ref = Slerp(t, _rot_yaw(yaw))(tq).as_matrix()
    assert np.allclose(C, ref, atol=1e-12)


def test_attitude_from_euler_equals_quaternion() -> None:
    rng = np.random.default_rng(5)
    rot = Rotation.random(20, random_state=rng)
    q = rot.as_quat(scalar_first=True)
    yaw, pitch, roll = rot.as_euler("ZYX").T
    e = quat_nb(pd.DataFrame({"roll_rad": roll, "pitch_rad": pitch, "yaw_rad": yaw}))
    qq = quat_nb(
        pd.DataFrame(dict(zip(("q_nb_w", "q_nb_x", "q_nb_y", "q_nb_z"), q.T, strict=True)))
    )
    assert e is not None and qq is not None
    dot = np.abs(np.sum(e * qq, axis=1))
    assert np.allclose(dot, 1.0)
    assert quat_nb(pd.DataFrame({"lat_deg": [1.0]})) is None


def test_bracket_flags_gaps_and_outside() -> None:
    t = np.array([0.0, 0.1, 0.2, 2.0, 2.1])
    tq = np.array([-0.05, 0.05, 1.0, 2.05, 2.2])
    b = bracket(t, tq, 1.0)
    assert b.inside.tolist() == [False, True, True, True, False]
    assert b.ok.tolist() == [False, True, False, True, False]
    assert np.allclose(b.frac[[1, 3]], 0.5)


def test_interval_mean_and_interpolation_when_reference_is_faster() -> None:
    t = np.arange(0.0, 10.0, 0.02)  # 50 Hz
    y = np.stack([np.sin(t), t], axis=1)
    tq = np.arange(1.0, 9.0, 0.2)  # 5 Hz: mean of the 10 samples in (tq − 0.2, tq]
    m = interval_mean(t, y, tq)
    for i in (0, 7, 30):
        sel = (t > tq[i] - 0.2 + 1e-9) & (t <= tq[i] + 1e-9)
        assert sel.sum() == 10
        assert np.allclose(m[i], y[sel].mean(axis=0))
    fast = np.arange(1.0, 2.0, 0.005)  # 200 Hz: most intervals hold no INS sample
    mf = interval_mean(t, y, fast)
    assert np.all(np.isfinite(mf))
    assert np.max(np.abs(mf[:, 1] - fast)) < 0.02


def test_bracket_rows_read_only_the_rows_the_queries_need() -> None:
    """Interpolating the rows :func:`bracket_rows` names with its re-indexed bracket gives the
    same numbers, to the bit, as interpolating every row (queries inside, outside, in gaps,
    several per interval and exactly on samples)."""
    rng = np.random.default_rng(4)
    t = np.cumsum(rng.uniform(0.01, 0.03, 5000))
    t[2000:] += 5.0  # a gap
    tq = np.sort(np.concatenate((rng.uniform(t[0] - 1.0, t[-1] + 1.0, 700), t[[0, 10, -1]])))
    x, xdot = rng.standard_normal((t.size, 3)), rng.standard_normal((t.size, 3))
    b = bracket(t, tq, 1.0)
    rows, b_rows = bracket_rows(b)
    assert rows.size <= 2 * tq.size and np.all(np.diff(rows) > 0)
    np.testing.assert_array_equal(hermite(x[rows], xdot[rows], b_rows), hermite(x, xdot, b))
    np.testing.assert_array_equal(lerp(x[rows], b_rows), lerp(x, b))
    np.testing.assert_array_equal(b_rows.ok, b.ok)
