"""IMU error injection: biases (constant + random walk), white noise, scale factors.

Model per IMU step k of length dt (body FRD, per axis)::

    Δθ_meas = (1 + s_g) Δθ_true + b_g(t_k) dt + n_θ,   n_θ ~ N(0, ARW² dt)
    Δv_meas = (1 + s_a) Δv_true + b_a(t_k) dt + n_v,   n_v ~ N(0, VRW² dt)
    b(t_k) = b_0 + Σ_{j<k} w_j,                         w_j ~ N(0, RRW² dt)

Units inside: rad/s, m/s², rad/√s, (m/s)/√s. Each random quantity uses its own generator
derived from the seed, so adding a new error source never changes the others' draws.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navbase.units import DEG_PER_H_TO_RAD_PER_S, DEG_PER_SQRT_H_TO_RAD_PER_SQRT_S, UG_TO_MPS2
from sim.config import SimConfig

#: 1 °/h/√h in (rad/s)/√s
DEG_PER_H_PER_SQRT_H_TO_RADPS_PER_SQRT_S = DEG_PER_H_TO_RAD_PER_S / 60.0
#: 1 µg/√h in (m/s²)/√s
UG_PER_SQRT_H_TO_MPS2_PER_SQRT_S = UG_TO_MPS2 / 60.0
#: 1 µg/√Hz in (m/s)/√s
UG_PER_SQRT_HZ_TO_MPS_PER_SQRT_S = UG_TO_MPS2

# generator stream numbers (see :func:`rng_for`)
STREAM_GYRO_BIAS = 1
STREAM_ACCEL_BIAS = 2
STREAM_GYRO_RW = 3
STREAM_ACCEL_RW = 4
STREAM_ARW = 5
STREAM_VRW = 6
STREAM_GNSS = 7
STREAM_BARO = 8
STREAM_SATS = 9


def rng_for(seed: int, stream: int) -> np.random.Generator:
    """An independent generator for one random quantity of one seeded flight."""
    return np.random.default_rng([seed, stream])


@dataclass(frozen=True, slots=True)
class ImuErrors:
    """The injected IMU errors, SI units. Bias series are (N, 3), the value during step k."""

    gyro_bias0_radps: np.ndarray
    accel_bias0_mps2: np.ndarray
    gyro_bias_radps: np.ndarray
    accel_bias_mps2: np.ndarray
    gyro_scale: np.ndarray  # (3,) dimensionless
    accel_scale: np.ndarray
    arw_rad_per_sqrt_s: float
    vrw_mps_per_sqrt_s: float
    gyro_rw_radps_per_sqrt_s: float
    accel_rw_mps2_per_sqrt_s: float


def _constant(
    given: tuple[float, float, float] | None, sigma: float, rng: np.random.Generator
) -> np.ndarray:
    if given is not None:
        return np.asarray(given, dtype=np.float64)
    return rng.normal(0.0, sigma, 3)


def _random_walk(
    n: int, sigma_per_sqrt_s: float, dt_s: float, rng: np.random.Generator
) -> np.ndarray:
    if sigma_per_sqrt_s == 0.0:
        return np.zeros((n, 3))
    steps = rng.normal(0.0, sigma_per_sqrt_s * np.sqrt(dt_s), (n, 3))
    walk = np.cumsum(steps, axis=0)
    walk[1:] = walk[:-1].copy()
    walk[0] = 0.0
    return walk


def draw_errors(cfg: SimConfig, n_steps: int, dt_s: float) -> ImuErrors:
    """Draw the flight's IMU errors from ``cfg`` (deterministic for ``cfg.seed``)."""
    s = cfg.seed
    g0 = _constant(
        cfg.gyro_bias_deg_per_h, cfg.gyro_bias_sigma_deg_per_h, rng_for(s, STREAM_GYRO_BIAS)
    )
    a0 = _constant(cfg.accel_bias_ug, cfg.accel_bias_sigma_ug, rng_for(s, STREAM_ACCEL_BIAS))
    g0 = g0 * DEG_PER_H_TO_RAD_PER_S
    a0 = a0 * UG_TO_MPS2
    g_rw = cfg.gyro_bias_rw_deg_per_h_per_sqrt_h * DEG_PER_H_PER_SQRT_H_TO_RADPS_PER_SQRT_S
    a_rw = cfg.accel_bias_rw_ug_per_sqrt_h * UG_PER_SQRT_H_TO_MPS2_PER_SQRT_S
    return ImuErrors(
        gyro_bias0_radps=g0,
        accel_bias0_mps2=a0,
        gyro_bias_radps=g0 + _random_walk(n_steps, g_rw, dt_s, rng_for(s, STREAM_GYRO_RW)),
        accel_bias_mps2=a0 + _random_walk(n_steps, a_rw, dt_s, rng_for(s, STREAM_ACCEL_RW)),
        gyro_scale=np.asarray(cfg.gyro_scale_ppm, dtype=np.float64) * 1e-6,
        accel_scale=np.asarray(cfg.accel_scale_ppm, dtype=np.float64) * 1e-6,
        arw_rad_per_sqrt_s=cfg.angle_random_walk_deg_per_sqrt_h * DEG_PER_SQRT_H_TO_RAD_PER_SQRT_S,
        vrw_mps_per_sqrt_s=cfg.velocity_random_walk_ug_per_sqrt_hz
        * UG_PER_SQRT_HZ_TO_MPS_PER_SQRT_S,
        gyro_rw_radps_per_sqrt_s=g_rw,
        accel_rw_mps2_per_sqrt_s=a_rw,
    )


def apply_errors(
    errors: ImuErrors, dtheta: np.ndarray, dv: np.ndarray, dt_s: float, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """Measured increments (Δθ [rad], Δv [m/s], each (N, 3)) from the true ones."""
    n = dtheta.shape[0]
    meas_th = dtheta * (1.0 + errors.gyro_scale) + errors.gyro_bias_radps * dt_s
    meas_v = dv * (1.0 + errors.accel_scale) + errors.accel_bias_mps2 * dt_s
    if errors.arw_rad_per_sqrt_s > 0:
        sd = errors.arw_rad_per_sqrt_s * np.sqrt(dt_s)
        meas_th = meas_th + rng_for(seed, STREAM_ARW).normal(0.0, sd, (n, 3))
    if errors.vrw_mps_per_sqrt_s > 0:
        sd = errors.vrw_mps_per_sqrt_s * np.sqrt(dt_s)
        meas_v = meas_v + rng_for(seed, STREAM_VRW).normal(0.0, sd, (n, 3))
    return meas_th, meas_v
