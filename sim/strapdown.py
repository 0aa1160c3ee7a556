"""The simulated INS: one discrete nonlinear strapdown mechanization on WGS-84, and its inverse.

Mechanization, IMU step k → k+1 (interval ``dt`` [s]; increments Δθ_k, Δv_k in body FRD)::

    ω_in = ω_ie(L_k) + ω_en(L_k, h_k, v_k) [+ ω_c]            (radii + ΔR in ω_en)
    q_{k+1} = q(−ω_in dt / 2) ⊗ q(−ω_in dt / 2) ⊗ q_k ⊗ q(Δθ_k)
    v_{k+1} = v_k + C(q(−ω_in dt / 2) ⊗ q_k ⊗ q(Δθ_k / 2)) Δv_k
              + ([0, 0, g(L_k, h_k) + Δg] − (2 ω_ie + ω_en) × v_k) dt [+ corrections]
    L_{k+1} = L_k + ½ (v_N,k + v_N,k+1) dt / (R_M + ΔR + h_k)
    λ_{k+1} = λ_k + ½ (v_E,k + v_E,k+1) dt / ((R_N + ΔR + h_k) cos L_k)
    h_{k+1} = h_k − ½ (v_D,k + v_D,k+1) dt [+ baro loop]

The navigation-frame rotation is applied in two halves so that Δv is rotated with the
mid-step attitude; a stationary IMU then reads exactly C_bn ω_ie and C_bn (0, 0, −g).

:func:`invert` computes, from a truth trajectory sampled at the IMU steps, the increments for
which this mechanization (with ΔR = Δg = 0, no corrections) reproduces the trajectory exactly,
and :func:`truth_positions` integrates a truth velocity with the mechanization's own position
rule. :mod:`sim.ins` runs the mechanization forward, with the INS's errors.
"""

from __future__ import annotations

import numpy as np

from navbase import earth, rotation

DOWN = np.array([0.0, 0.0, 1.0])


def truth_positions(
    vel_ned_mps: np.ndarray, dt_s: float, lat0_rad: float, lon0_rad: float, alt0_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Latitude, longitude [rad] and height [m], shape (n,), from velocity NED (n, 3).

    Uses the mechanization's position rule (trapezoidal in velocity, radii at step k). The
    latitude recursion is solved by fixed-point iteration of a cumulative sum, which
    converges to machine precision in a few passes (the radii depend weakly on latitude).
    """
    v_n, v_e, v_d = vel_ned_mps[:, 0], vel_ned_mps[:, 1], vel_ned_mps[:, 2]
    alt = np.concatenate([[alt0_m], alt0_m - np.cumsum(0.5 * (v_d[1:] + v_d[:-1]) * dt_s)])
    dn = 0.5 * (v_n[1:] + v_n[:-1]) * dt_s
    lat = np.full(v_n.shape, lat0_rad)
    for _ in range(30):
        r_m, _ = earth.radii_m(lat[:-1])
        new = np.concatenate([[lat0_rad], lat0_rad + np.cumsum(dn / (r_m + alt[:-1]))])
        change = float(np.max(np.abs(new - lat)))
        lat = new
        if change < 1e-15:
            break
    _, r_n = earth.radii_m(lat[:-1])
    de = 0.5 * (v_e[1:] + v_e[:-1]) * dt_s / ((r_n + alt[:-1]) * np.cos(lat[:-1]))
    lon = np.concatenate([[lon0_rad], lon0_rad + np.cumsum(de)])
    return lat, lon, alt


def nav_rates(
    lat_rad: np.ndarray, alt_m: np.ndarray, vel_ned_mps: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """ω_ie and ω_en in NED [rad/s], each (n, 3), as the mechanization computes them."""
    return earth.earth_rate_ned_radps(lat_rad), earth.transport_rate_ned_radps(
        lat_rad, alt_m, vel_ned_mps
    )


def invert(
    lat_rad: np.ndarray,
    alt_m: np.ndarray,
    vel_ned_mps: np.ndarray,
    q_nb: np.ndarray,
    dt_s: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Exact IMU increments (Δθ [rad], Δv [m/s], each (n − 1, 3)) along a truth trajectory.

    Inputs are the truth at the n IMU step instants: latitude (n,), height (n,), velocity NED
    (n, 3), attitude quaternion q_nb (n, 4).
    """
    w_ie, w_en = nav_rates(lat_rad, alt_m, vel_ned_mps)
    w_in = (w_ie + w_en)[:-1]
    q_half_nav = rotation.from_rotvec(-0.5 * w_in * dt_s)
    q_nav = rotation.multiply(q_half_nav, q_half_nav)
    q_k = q_nb[:-1]
    q_b = rotation.multiply(
        rotation.multiply(rotation.conjugate(q_k), rotation.conjugate(q_nav)), q_nb[1:]
    )
    dtheta = rotation.to_rotvec(q_b)
    g = earth.gravity_second_order_mps2(lat_rad[:-1], alt_m[:-1])
    v = vel_ned_mps
    cor = np.cross(2.0 * w_ie[:-1] + w_en[:-1], v[:-1])
    dv_n = v[1:] - v[:-1] - (g[:, None] * DOWN - cor) * dt_s
    q_mid = rotation.multiply(
        rotation.multiply(q_half_nav, q_k), rotation.from_rotvec(0.5 * dtheta)
    )
    dv_b = rotation.rotate(rotation.conjugate(q_mid), dv_n)
    return dtheta, dv_b
