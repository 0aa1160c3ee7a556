"""The GNSS reference: antenna truth plus white noise matching the accuracies it reports.

Epochs are every ``imu_per_gnss`` IMU steps on true GPS time. Noise is drawn per axis with
the stated 1σ: north and east position each ``sigma_h_m``, down ``sigma_v_m``, each velocity
axis ``sigma_vel_mps`` (the same numbers are written in the stream's ``sigma_*`` columns).
Epochs inside an outage (start ≤ t < end, seconds since the flight start) are left out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navbase import earth, rotation
from sim.config import SimConfig
from sim.imu import STREAM_GNSS, STREAM_SATS, rng_for


@dataclass(frozen=True, slots=True)
class GnssFixes:
    """Reference fixes (m epochs): IMU step index ``k``, the measured and true antenna states.

    Angles in radians, heights in metres, velocities NED in m/s, shapes (m,) / (m, 3).
    """

    k: np.ndarray
    lat_rad: np.ndarray
    lon_rad: np.ndarray
    alt_m: np.ndarray
    vel_ned_mps: np.ndarray
    noise_pos_ned_m: np.ndarray
    noise_vel_ned_mps: np.ndarray
    num_sats: np.ndarray


def make_fixes(
    cfg: SimConfig,
    t_s: np.ndarray,
    lat_rad: np.ndarray,
    lon_rad: np.ndarray,
    alt_m: np.ndarray,
    vel_ned_mps: np.ndarray,
    q_nb: np.ndarray,
    rate_b_radps: np.ndarray,
) -> GnssFixes:
    """Fixes from the truth at the IMU steps (arrays (n,), (n, 3), (n, 4))."""
    k = np.arange(0, t_s.shape[0], cfg.imu_per_gnss)
    # noise drawn for every epoch first, so that an outage leaves the other epochs unchanged
    rng = rng_for(cfg.seed, STREAM_GNSS)
    sig_p = np.array([cfg.gnss_sigma_h_m, cfg.gnss_sigma_h_m, cfg.gnss_sigma_v_m])
    noise_p = rng.normal(0.0, 1.0, (k.shape[0], 3)) * sig_p
    noise_v = rng.normal(0.0, cfg.gnss_sigma_vel_mps, (k.shape[0], 3))
    sats = 11 + np.cumsum(
        rng_for(cfg.seed, STREAM_SATS).integers(-1, 2, k.shape[0])
        * (np.arange(k.shape[0]) % 50 == 0)
    )
    keep = np.ones(k.shape, dtype=bool)
    for start, end in cfg.gnss_outages_s:
        keep &= ~((t_s[k] >= start) & (t_s[k] < end))
    k, noise_p, noise_v, sats = k[keep], noise_p[keep], noise_v[keep], sats[keep]
    m = k.shape[0]
    lever = np.asarray(cfg.lever_arm_b_m, dtype=np.float64)
    lever_n = rotation.rotate(q_nb[k], np.broadcast_to(lever, (m, 3)))
    lever_v = rotation.rotate(
        q_nb[k], np.cross(rate_b_radps[np.minimum(k, len(rate_b_radps) - 1)], lever)
    )
    if not cfg.gnss_noise:
        noise_p[:] = 0.0
        noise_v[:] = 0.0
    lat, lon, alt = earth.offset_llh(lat_rad[k], lon_rad[k], alt_m[k], lever_n + noise_p)
    vel = vel_ned_mps[k] + lever_v + noise_v
    return GnssFixes(k, lat, lon, alt, vel, noise_p, noise_v, np.clip(sats, 7, 16))
