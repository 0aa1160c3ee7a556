"""Run the strapdown mechanization of :mod:`sim.strapdown` forward: the simulated INS.

The attitude recursion q_{k+1} = q_n,k ⊗ q_k ⊗ q_b,k is split as q_k = A_k ⊗ q_0 ⊗ B_k, where
B_k = q_b,0 ⊗ … ⊗ q_b,k−1 depends only on the gyro increments (computed vectorised, by a
prefix scan) and A_k = q_n,k−1 ⊗ … ⊗ q_n,0 collects the navigation-frame rotations, which
depend on the INS's own position and velocity. Likewise the body-frame velocity increment
rotated by q_0 ⊗ B_k ⊗ q(Δθ_k / 2) is vectorised, so the one sequential loop below carries only
A_k, velocity and position in plain scalar arithmetic (about 4 µs per IMU step). The nav-frame
rotation is applied in two halves, so that the velocity increment is rotated with the
mid-step attitude q(−ω_in dt/2) ⊗ q_k ⊗ q(Δθ_k/2) (:mod:`sim.strapdown`).

Vertical channel: a linear loop on an aiding height h_aid (barometric, or GNSS held between
fixes): with e = h − h_aid, h' −= k1 e, v_D' += k2 e + a, a' = k3 e (third order with poles at
−1/τ: k = 3/τ, 3/τ², 1/τ³; second order: 2ζω0, ω0², 0), open (free inertial) where h_aid is NaN.
Horizontal channels: free-inertial, or ("corrected") the paper's loop on the GNSS reference:
v' += −K1 δv, nav-frame rate ω_c = (−K2 δv_E, K2 δv_N, 0), position' += −K3 δp, with
δ = INS − GNSS (lever arm compensated) evaluated at each GNSS epoch and held until the next.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from navbase import earth, rotation
from navbase.units import WGS84_A_M, WGS84_E2, WGS84_F, WGS84_OMEGA_IE_RADPS

PROGRESS_EVERY = 20_000


@dataclass(frozen=True, slots=True)
class InsState:
    """INS state at the output steps: lat/lon [rad], alt [m], vel NED [m/s], q_nb (m, 4)."""

    lat_rad: np.ndarray
    lon_rad: np.ndarray
    alt_m: np.ndarray
    vel_ned_mps: np.ndarray
    q_nb: np.ndarray


@dataclass(frozen=True, slots=True)
class GnssAiding:
    """Reference fixes for the corrected mode, at IMU step indices ``k`` (ascending, int)."""

    k: np.ndarray
    lat_rad: np.ndarray
    lon_rad: np.ndarray
    alt_m: np.ndarray
    vel_ned_mps: np.ndarray
    gains: tuple[float, float, float]  # K1 [1/s], K2 [1/m], K3 [1/s]
    lever_arm_b_m: np.ndarray  # (3,)


def design_gains(omega0_radps: float, radius_m: float, gravity_mps2: float) -> tuple[float, ...]:
    """The paper's gains for a triple pole at −ω0 (MODEL.md §2, correct polynomial)."""
    return (2.0 * omega0_radps, 1.0 / radius_m - omega0_radps**2 / gravity_mps2, omega0_radps)


def run(
    dtheta: np.ndarray,
    dv: np.ndarray,
    dt_s: float,
    lat0_rad: float,
    lon0_rad: float,
    alt0_m: float,
    vel0_ned_mps: np.ndarray,
    q0_nb: np.ndarray,
    output_every: int,
    *,
    baro_alt_m: np.ndarray | None = None,
    baro_time_constant_s: float = 100.0,
    vertical_gains: tuple[float, float, float] | None = None,
    radius_error_m: float = 0.0,
    gravity_error_mps2: float = 0.0,
    aiding: GnssAiding | None = None,
    progress: Callable[[int], None] | None = None,
) -> InsState:
    """Integrate the increments Δθ, Δv (N, 3) from the initial state; output every M steps.

    ``baro_alt_m`` (N + 1,) is the aiding height at each step [m] (NaN: the loop is open at that
    step; ``None``: free vertical channel); ``vertical_gains`` (k1 [1/s], k2 [1/s²], k3 [1/s³])
    the loop's gains, None: third order from ``baro_time_constant_s`` [s].
    Returns the state at steps 0, M, 2M, … ≤ N.
    """
    n = dtheta.shape[0]
    b_cum = rotation.cumulative_product(rotation.from_rotvec(dtheta))
    q_half = rotation.from_rotvec(0.5 * dtheta)
    q0b = rotation.multiply(q0_nb[None, :], b_cum[:-1])
    u = rotation.rotate(rotation.multiply(q0b, q_half), dv)
    ux, uy, uz = u[:, 0].tolist(), u[:, 1].tolist(), u[:, 2].tolist()
    baro = baro_alt_m.tolist() if baro_alt_m is not None else None

    n_out = n // output_every + 1
    out = np.empty((n_out, 10))
    aw, ax, ay, az = 1.0, 0.0, 0.0, 0.0
    lat, lon, h = float(lat0_rad), float(lon0_rad), float(alt0_m)
    vn, ve, vd = (float(x) for x in vel0_ned_mps)
    # constants and hoisted names
    sin, cos, sqrt = math.sin, math.cos, math.sqrt
    a_m, e2, om = WGS84_A_M, WGS84_E2, WGS84_OMEGA_IE_RADPS
    ge, kso = earth.GRAVITY_EQUATOR_MPS2, earth.SOMIGLIANA_K
    fmf = 1.0 + WGS84_F + earth.WGS84_M
    f2 = 2.0 * WGS84_F
    d_r, d_g = radius_error_m, gravity_error_mps2
    if vertical_gains is None:
        tau = baro_time_constant_s
        vertical_gains = (3.0 / tau, 3.0 / tau**2, 1.0 / tau**3)
    c1, c2, c3 = (float(c) for c in vertical_gains)
    acc_b = 0.0
    # corrected mode: held correction rates, next aiding epoch
    cvn = cve = cwn = cwe = cpn = cpe = 0.0
    next_i = 0
    aid_k = aiding.k.tolist() if aiding is not None else []
    next_k = aid_k[0] if aid_k else -1
    outage_steps = 2 * (aid_k[1] - aid_k[0]) if len(aid_k) > 1 else 2
    progress_every = max(1, PROGRESS_EVERY // output_every)
    last = n_out - 1
    for j in range(n_out):
        out[j] = (lat, lon, h, vn, ve, vd, aw, ax, ay, az)
        if j == last:
            break
        if progress is not None and j and j % progress_every == 0:
            progress(progress_every * output_every)
        for k in range(j * output_every, (j + 1) * output_every):
            sl, cl = sin(lat), cos(lat)
            s2 = sl * sl
            den = 1.0 - e2 * s2
            sq = sqrt(den)
            rn = a_m / sq
            rm = rn * (1.0 - e2) / den + d_r + h
            rn += d_r + h
            if k == next_k:
                assert aiding is not None
                q_k = rotation.multiply(
                    np.array([aw, ax, ay, az]), rotation.multiply(q0_nb, b_cum[k])
                )
                cvn, cve, cwn, cwe, cpn, cpe = _corrections(
                    aiding, next_i, q_k, dtheta[k] / dt_s, lat, lon, h, vn, ve, rm, rn, cl
                )
                next_i += 1
                next_k = aid_k[next_i] if next_i < len(aid_k) else -1
            elif next_i > 0 and k - aid_k[next_i - 1] > outage_steps:
                cvn = cve = cwn = cwe = cpn = cpe = 0.0  # outage: free inertial until the next fix
            wie_n, wie_d = om * cl, -om * sl
            wen_n, wen_e, wen_d = ve / rn, -vn / rm, -ve * sl / (cl * rn)
            # half the navigation-frame rotation, q(−ω_in dt / 2), small-angle series
            pn = -0.5 * (wie_n + wen_n + cwn) * dt_s
            pe = -0.5 * (wen_e + cwe) * dt_s
            pd = -0.5 * (wie_d + wen_d) * dt_s
            t2 = pn * pn + pe * pe + pd * pd
            qw = 1.0 - t2 / 8.0
            kk = 0.5 - t2 / 48.0
            qx, qy, qz = kk * pn, kk * pe, kk * pd
            # A_mid = q(−ω_in dt / 2) ⊗ A_k: the attitude at mid-step is A_mid ⊗ q_0 ⊗ B_k ⊗ q(Δθ/2)
            aw, ax, ay, az = (
                qw * aw - qx * ax - qy * ay - qz * az,
                qw * ax + qx * aw + qy * az - qz * ay,
                qw * ay - qx * az + qy * aw + qz * ax,
                qw * az + qx * ay - qy * ax + qz * aw,
            )
            # rotate u_k by A_mid
            x, y, z = ux[k], uy[k], uz[k]
            tx = 2.0 * (ay * z - az * y)
            ty = 2.0 * (az * x - ax * z)
            tz = 2.0 * (ax * y - ay * x)
            dvn = x + aw * tx + (ay * tz - az * ty)
            dve = y + aw * ty + (az * tx - ax * tz)
            dvd = z + aw * tz + (ax * ty - ay * tx)
            # A_{k+1} = q(−ω_in dt / 2) ⊗ A_mid = q(−ω_in dt) ⊗ A_k
            aw, ax, ay, az = (
                qw * aw - qx * ax - qy * ay - qz * az,
                qw * ax + qx * aw + qy * az - qz * ay,
                qw * ay - qx * az + qy * aw + qz * ax,
                qw * az + qx * ay - qy * ax + qz * aw,
            )
            # gravity and Coriolis
            hh = h / a_m
            g = (
                ge * (1.0 + kso * s2) / sq * (1.0 - 2.0 * hh * (fmf - f2 * s2) + 3.0 * hh * hh)
                + d_g
            )
            wn, we, wd = 2.0 * wie_n + wen_n, wen_e, 2.0 * wie_d + wen_d
            vn1 = vn + dvn - (we * vd - wd * ve) * dt_s + cvn * dt_s
            ve1 = ve + dve - (wd * vn - wn * vd) * dt_s + cve * dt_s
            vd1 = vd + dvd + (g - (wn * ve - we * vn)) * dt_s
            dh = -0.5 * (vd + vd1) * dt_s
            if baro is not None and baro[k] == baro[k]:  # NaN: loop open
                e = h - baro[k]
                dh -= c1 * e * dt_s
                vd1 += (c2 * e + acc_b) * dt_s
                acc_b += c3 * e * dt_s
            lat += (0.5 * (vn + vn1) + cpn) * dt_s / rm
            lon += (0.5 * (ve + ve1) + cpe) * dt_s / (rn * cl)
            h += dh
            vn, ve, vd = vn1, ve1, vd1

    a_out = out[:, 6:10]
    q_out = rotation.multiply(
        rotation.multiply(a_out, q0_nb[None, :]), b_cum[::output_every][:n_out]
    )
    q_out /= np.linalg.norm(q_out, axis=-1, keepdims=True)
    return InsState(out[:, 0], out[:, 1], out[:, 2], out[:, 3:6].copy(), q_out)


def _corrections(
    aiding: GnssAiding,
    i: int,
    q_k: np.ndarray,
    rate_b: np.ndarray,
    lat: float,
    lon: float,
    h: float,
    vn: float,
    ve: float,
    rm: float,
    rn: float,
    cl: float,
) -> tuple[float, float, float, float, float, float]:
    """Held correction rates (cv_N, cv_E [m/s²], cω_N, cω_E [rad/s], cp_N, cp_E [m/s])."""
    k1, k2, k3 = aiding.gains
    lever_n = rotation.rotate(q_k, aiding.lever_arm_b_m)
    lever_v = rotation.rotate(q_k, np.cross(rate_b, aiding.lever_arm_b_m))
    dpn = (lat - float(aiding.lat_rad[i])) * rm + float(lever_n[0])
    dpe = (lon - float(aiding.lon_rad[i])) * rn * cl + float(lever_n[1])
    dvn = vn + float(lever_v[0]) - float(aiding.vel_ned_mps[i, 0])
    dve = ve + float(lever_v[1]) - float(aiding.vel_ned_mps[i, 1])
    return -k1 * dvn, -k1 * dve, -k2 * dve, k2 * dvn, -k3 * dpn, -k3 * dpe
