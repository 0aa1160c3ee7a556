"""The EKF-fused output mode: an INS solution that fuses the GNSS reference (``mode="fused"``).

This is what an autopilot's EKF or a loosely coupled GNSS/INS filter outputs: the free
strapdown INS of :mod:`sim.ins` runs unaided, and a causal (forward-only) Kalman filter on the
INS − GNSS differences estimates its position, velocity and apparent-acceleration errors; the
output is the INS minus the estimated error. Its errors are bounded at the reference's noise
level, with no Schuler growth: a free-inertial error model does not describe it, and the
criteria that assume one must not PASS it (the test of ``estimate.solution``).

Per NED axis, the error state is x = [δp (m), δv (m/s), a (m/s²)] with
δṗ = δv, δv̇ = a + w_v, ȧ = w_a (white noises of PSD ``q_vel`` [m²/s³] and ``q_acc``
[m²/s⁵]), discretised exactly between fixes. Each GNSS fix measures δp and δv (INS −
GNSS, lever arm applied with the INS attitude) with the reference's stated σ. Between fixes
the estimate is propagated; during outages the output dead-reckons on it.

The attitude is levelled as an EKF levels it: the horizontal apparent acceleration
a_N = g φ_E + b_N, a_E = −g φ_N + b_E (C_nb(INS) = (I − [φ×]) C_nb(true), level flight) is
attributed to tilt, φ̂_E = a_N / g, φ̂_N = −a_E / g, and removed:
q_out = q(φ̂) ⊗ q_INS. On a straight leg the remaining tilt is −b/g, as in any such filter.
Heading is not corrected.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navbase import earth, rotation
from sim.gnss import GnssFixes
from sim.ins import InsState

G_MPS2 = 9.80665


@dataclass(frozen=True, slots=True)
class FusionTuning:
    """Process noise PSDs of the fusing filter (per axis) and its initial acceleration σ."""

    q_vel_m2ps3: float = 1e-6
    q_acc_m2ps5: float = 1e-8
    sigma_acc0_mps2: float = 1e-3


def _transition(tau: float) -> np.ndarray:
    return np.array([[1.0, tau, 0.5 * tau * tau], [0.0, 1.0, tau], [0.0, 0.0, 1.0]])


def _process(tau: float, t: FusionTuning) -> np.ndarray:
    t2, t3, t4, t5 = tau**2, tau**3, tau**4, tau**5
    qa = t.q_acc_m2ps5 * np.array(
        [[t5 / 20, t4 / 8, t3 / 6], [t4 / 8, t3 / 3, t2 / 2], [t3 / 6, t2 / 2, tau]]
    )
    qv = t.q_vel_m2ps3 * np.array([[t3 / 3, t2 / 2, 0.0], [t2 / 2, tau, 0.0], [0.0, 0.0, 0.0]])
    out: np.ndarray = qa + qv
    return out


def _at(x: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """``x`` (m, ...) linearly interpolated at fractional output indices ``idx`` (k,)."""
    i0 = np.clip(np.floor(idx).astype(np.int64), 0, x.shape[0] - 1)
    i1 = np.minimum(i0 + 1, x.shape[0] - 1)
    w = (idx - i0).reshape((-1,) + (1,) * (x.ndim - 1))
    out: np.ndarray = x[i0] * (1.0 - w) + x[i1] * w
    return out


def _differences(
    state: InsState,
    fixes: GnssFixes,
    every: int,
    rate_b_radps: np.ndarray,
    lever_arm_b_m: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """INS − GNSS position [m] and velocity [m/s] in NED at each fix, (k, 3) each."""
    idx = fixes.k / every
    lat = _at(state.lat_rad, idx)
    lon = _at(state.lon_rad, idx)
    alt = _at(state.alt_m, idx)
    vel = _at(state.vel_ned_mps, idx)
    q = state.q_nb[np.clip(np.round(idx).astype(np.int64), 0, state.q_nb.shape[0] - 1)]
    r_m, r_n = earth.radii_m(lat)
    lever = np.broadcast_to(lever_arm_b_m, (fixes.k.size, 3))
    rate = rate_b_radps[np.minimum(fixes.k, rate_b_radps.shape[0] - 1)]
    dpos = np.column_stack(
        [
            (lat - fixes.lat_rad) * (r_m + alt),
            (lon - fixes.lon_rad) * (r_n + alt) * np.cos(lat),
            -(alt - fixes.alt_m),
        ]
    ) + rotation.rotate(q, lever)
    dvel = vel + rotation.rotate(q, np.cross(rate, lever)) - fixes.vel_ned_mps
    return dpos, dvel


def fuse(
    state: InsState,
    fixes: GnssFixes,
    every: int,
    dt_s: float,
    sigma_pos_ned_m: tuple[float, float, float],
    sigma_vel_mps: float,
    rate_b_radps: np.ndarray,
    lever_arm_b_m: np.ndarray,
    tuning: FusionTuning = FusionTuning(),
) -> InsState:
    """The fused output at the INS output steps (0, ``every``, 2·``every`` … IMU steps).

    ``state``: the free INS at its output steps; ``fixes``: the reference at IMU steps
    ``fixes.k``; ``dt_s``: the IMU step; σ as the reference states them; ``rate_b_radps``
    (N, 3) body rates at the IMU steps (lever-arm velocity).
    """
    n_out = state.lat_rad.shape[0]
    if fixes.k.size == 0:
        return state
    dpos, dvel = _differences(state, fixes, every, rate_b_radps, lever_arm_b_m)
    t_fix = fixes.k * dt_s
    # the sequential filter: one small loop over the fixes, the three axes stacked
    x = np.zeros((3, 3))  # axis, [δp, δv, a]
    p = np.zeros((3, 3, 3))
    for i in range(3):
        p[i] = np.diag([sigma_pos_ned_m[i] ** 2, sigma_vel_mps**2, tuning.sigma_acc0_mps2**2])
    r = np.zeros((3, 2, 2))
    for i in range(3):
        r[i] = np.diag([sigma_pos_ned_m[i] ** 2, sigma_vel_mps**2])
    xs = np.empty((fixes.k.size, 3, 3))
    t_prev = t_fix[0]
    for j in range(fixes.k.size):
        tau = float(t_fix[j] - t_prev)
        if tau > 0:
            phi, qd = _transition(tau), _process(tau, tuning)
            x = x @ phi.T
            p = phi @ p @ phi.T + qd
        z = np.stack([dpos[j], dvel[j]], axis=-1)  # (3 axes, 2)
        s = p[:, :2, :2] + r
        # K = P Hᵀ S⁻¹, (3 axes, 3, 2); Kᵀ = S⁻¹ H P since S and P are symmetric
        k_gain = np.linalg.solve(s, p[:, :2, :]).transpose(0, 2, 1)
        x = x + np.einsum("aij,aj->ai", k_gain, z - x[:, :2])
        ikh = np.eye(3)[None] - np.concatenate([k_gain, np.zeros((3, 3, 1))], axis=2)
        p = ikh @ p @ ikh.transpose(0, 2, 1) + k_gain @ r @ k_gain.transpose(0, 2, 1)  # Joseph
        xs[j] = x
        t_prev = t_fix[j]
    # the estimate at each output step: the last update, propagated to it
    t_out = np.arange(n_out) * every * dt_s
    last = np.searchsorted(t_fix, t_out + 1e-9, side="right") - 1
    have = last >= 0
    xk = xs[np.maximum(last, 0)]  # (n_out, 3, 3)
    since = np.where(have, t_out - t_fix[np.maximum(last, 0)], 0.0)[:, None]  # s since fix
    err_p = np.where(
        have[:, None], xk[:, :, 0] + xk[:, :, 1] * since + 0.5 * xk[:, :, 2] * since**2, 0.0
    )
    err_v = np.where(have[:, None], xk[:, :, 1] + xk[:, :, 2] * since, 0.0)
    acc = np.where(have[:, None], xk[:, :, 2], 0.0)
    r_m, r_n = earth.radii_m(state.lat_rad)
    lat = state.lat_rad - err_p[:, 0] / (r_m + state.alt_m)
    lon = state.lon_rad - err_p[:, 1] / ((r_n + state.alt_m) * np.cos(state.lat_rad))
    alt = state.alt_m + err_p[:, 2]
    vel = state.vel_ned_mps - err_v
    tilt = np.column_stack([-acc[:, 1] / G_MPS2, acc[:, 0] / G_MPS2, np.zeros(n_out)])
    q = rotation.multiply(rotation.from_rotvec(tilt), state.q_nb)
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return InsState(lat, lon, alt, vel, q)
