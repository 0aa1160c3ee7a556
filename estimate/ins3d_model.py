"""The 3-D INS error-state model: state layout, earth model, F matrix and its discretisation.

Frames: NED navigation frame n, body FRD frame b; ``C_nb`` maps body to navigation.
Error definitions (INS − true): position δr (NED, m), velocity δv (NED, m/s), attitude φ with
``C_nb(INS) = (I − [φ×]) C_nb(true)`` (rad; φ_D is the heading error), gyro bias b_g and
accelerometer bias b_a in body axes (measured − true; rad/s, m/s²).

Phi-angle form (Titterton & Weston §12.3, with this φ sign)::

    δṙ = F_rr δr + δv
    δv̇ = f × φ + C b_a − (2ω_ie + ω_en) × δv + v × (2δω_ie + δω_en) + δg
    φ̇  = −ω_in × φ + δω_in − C b_g
    ḃ_g = w_bg,  ḃ_a = w_ba           (random walks; the random constant is the prior)

with ARW/VRW white noise entering φ and δv. Vertical channel (:class:`VerticalChannel`): the
INS's own baro-inertial loop, a general linear loop on an external height taken as exact
(the INS's ``h' −= k1 e``, ``v_D' += k2 e + a``, ``a' = k3 e`` with e = h − h_aid; in errors,
δh = −δr_D)::

    δṙ_D ∋ −k1 δr_D,   δv̇_D ∋ −k2 δr_D + a,   ȧ = −k3 δr_D        (a: state 16)

free inertial: k = 0 (unstable, √(2g/R)); second order: k1 = 2ζω0, k2 = ω0², k3 = 0 (no
integrator: a is left out of the dynamics); third order with poles at −1/τ: 3/τ, 3/τ², 1/τ³.
GNSS-height aided (``kind="gnss_height"``): the same loop closed on a GNSS height whose white
noise (PSD ``aid_psd_m2_s`` = σ²·Δt) enters through (k1, k2, k3) as process noise (its
correlation with the reference's own noise is neglected). Decoupled (``decoupled=True``: a
pure-baro vertical, or a loop the flight could not identify): δr_D, δv_D follow their own
kinematic model (δṙ_D = δv_D, δv̇_D = white noise) and no inertial error drives them, so the
vertical data cannot move the tilt or the body biases.
Everything is stacked over epochs, shapes (n, 16, 16).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from estimate.names import Derived, Source
from navbase.earth import (
    curvilinear_offset_ned_m,
    earth_rate_ned_radps,
    gravity_first_order_mps2,
    radii_m,
    transport_rate_ned_radps,
)
from navbase.rotation import skew
from navbase.units import WGS84_OMEGA_IE_RADPS

STATE_NAMES: tuple[str, ...] = (
    "dpos_n_m",
    "dpos_e_m",
    "dpos_d_m",
    "dvel_n_mps",
    "dvel_e_mps",
    "dvel_d_mps",
    "tilt_n_rad",
    "tilt_e_rad",
    "tilt_d_rad",
    "gyro_bias_x_radps",
    "gyro_bias_y_radps",
    "gyro_bias_z_radps",
    "accel_bias_x_mps2",
    "accel_bias_y_mps2",
    "accel_bias_z_mps2",
    "baro_loop_accel_mps2",
)
N_STATES = len(STATE_NAMES)
#: measurement components (INS − reference)
COMPONENTS: tuple[str, ...] = (
    "dpos_n_m",
    "dpos_e_m",
    "dpos_d_m",
    "dvel_n_mps",
    "dvel_e_mps",
    "dvel_d_mps",
)
POS = slice(0, 3)
VEL = slice(3, 6)
ATT = slice(6, 9)
BG = slice(9, 12)
BA = slice(12, 15)
BARO = 15  # integrator of the INS's baro-inertial vertical loop (INS internal, true value 0)
HEADING = 8  # index of φ_D
#: the flight-mean quantities of a run, in row order: body biases, their navigation-frame
#: horizontal components (C_nb · body) and the drift-minus-heading-rate combinations
FLIGHT_MEANS: tuple[Source | Derived, ...] = (
    Source.GYRO_BIAS_X,
    Source.GYRO_BIAS_Y,
    Source.GYRO_BIAS_Z,
    Source.ACCEL_BIAS_X,
    Source.ACCEL_BIAS_Y,
    Source.ACCEL_BIAS_Z,
    Source.GYRO_DRIFT_N,
    Source.GYRO_DRIFT_E,
    Source.ACCEL_BIAS_N,
    Source.ACCEL_BIAS_E,
    Derived.GYRO_DRIFT_N_MINUS_HEADING_RATE,
    Derived.GYRO_DRIFT_E_MINUS_HEADING_RATE,
)

#: longest interval the third-order series is applied to directly; longer ones are halved and
#: the halves composed (Φ = Φ_h Φ_h, Q = Φ_h Q_h Φ_hᵀ + Q_h)
MAX_SERIES_DT_S = 1.0


@dataclass(frozen=True, slots=True)
class VerticalChannel:
    """The INS's vertical channel as the error model needs it (see the module docstring).

    Gains ``k1_per_s`` [1/s], ``k2_per_s2`` [1/s²], ``k3_per_s3`` [1/s³] of the loop on the
    height error δr_D; ``integrator``: the loop has the integrator state a (third order; False
    leaves state 16 inert); ``aid_psd_m2_s``: PSD of the aiding height's white noise [m²·s]
    (GNSS-height aiding, 0 for a baro height taken as exact); ``decoupled``: the vertical errors
    follow the kinematic model with acceleration noise density ``decoupled_accel_noise`` [(m/s²)
    /√Hz = (m/s)/√s] instead of the inertial error equations.
    """

    k1_per_s: float = 0.0
    k2_per_s2: float = 0.0
    k3_per_s3: float = 0.0
    integrator: bool = False
    aid_psd_m2_s: float = 0.0
    decoupled: bool = False
    decoupled_accel_noise_mps2_per_sqrt_hz: float = 0.0

    @staticmethod
    def third_order(tau_s: float | None) -> VerticalChannel:
        """The loop with a triple pole at −1/τ (τ [s]); ``None``: free inertial."""
        if tau_s is None:
            return VerticalChannel()
        return VerticalChannel(3.0 / tau_s, 3.0 / tau_s**2, 1.0 / tau_s**3, integrator=True)

    @staticmethod
    def second_order(omega0_radps: float, zeta: float) -> VerticalChannel:
        """The loop s² + 2ζω0 s + ω0² (no integrator)."""
        return VerticalChannel(2.0 * zeta * omega0_radps, omega0_radps**2, 0.0)

    @property
    def gains(self) -> tuple[float, float, float]:
        return (self.k1_per_s, self.k2_per_s2, self.k3_per_s3)

    def is_free(self) -> bool:
        return not self.decoupled and not any(self.gains) and not self.integrator


def loop_gains(omega0_radps: float, zeta: float, pole_per_s: float) -> tuple[float, float, float]:
    """(k1, k2, k3) of (s + p)(s² + 2ζω0 s + ω0²): [1/s], [1/s²], [1/s³]; p = 0: second order."""
    p, w, z = pole_per_s, omega0_radps, zeta
    return (p + 2.0 * z * w, w * w + 2.0 * z * w * p, p * w * w)


def loop_poles(gains: tuple[float, float, float], integrator: bool) -> np.ndarray:
    """Roots of s³ + k1 s² + k2 s + k3 (or s² + k1 s + k2 without integrator) [1/s]."""
    k1, k2, k3 = gains
    coeffs = [1.0, k1, k2, k3] if integrator else [1.0, k1, k2]
    roots: np.ndarray = np.roots(coeffs)
    return roots


def second_order_parameters(gains: tuple[float, float, float]) -> tuple[float, float]:
    """(ω0 [rad/s], ζ) of a second-order loop's gains (k1 = 2ζω0, k2 = ω0²); NaN when k2 ≤ 0."""
    k1, k2, _ = gains
    if not k2 > 0.0:
        return math.nan, math.nan
    w = math.sqrt(k2)
    return w, k1 / (2.0 * w)


def earth_rates(
    lat_rad: np.ndarray, h_m: np.ndarray, vel_ned_mps: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Earth rate ω_ie and transport rate ω_en in NED [rad/s], each (n, 3)."""
    return earth_rate_ned_radps(lat_rad), transport_rate_ned_radps(lat_rad, h_m, vel_ned_mps)


def llh_offset_m(ins_llh: np.ndarray, ref_llh: np.ndarray) -> np.ndarray:
    """INS − reference position error in curvilinear NED metres at the reference, (n, 3).

    Rows (lat [rad], lon [rad], h [m]); see :func:`navbase.earth.curvilinear_offset_ned_m`.
    """
    return curvilinear_offset_ned_m(
        ins_llh[:, 0], ins_llh[:, 1], ins_llh[:, 2], ref_llh[:, 0], ref_llh[:, 1], ref_llh[:, 2]
    )


def specific_force_from_velocity(
    t_s: np.ndarray, lat_rad: np.ndarray, h_m: np.ndarray, vel_ned_mps: np.ndarray
) -> np.ndarray:
    """Navigation-frame specific force over each interval ending at epoch i [m/s²], (n, 3).

    f = v̇ + (2ω_ie + ω_en) × v − g, with v̇ the backward difference (the interval mean); the
    first row repeats the second. Used when the log has no specific force.
    """
    n = t_s.size
    f = np.zeros((n, 3))
    if n < 2:
        return f
    dv = np.diff(vel_ned_mps, axis=0) / np.diff(t_s)[:, None]
    lat_m = 0.5 * (lat_rad[1:] + lat_rad[:-1])
    h_m = 0.5 * (h_m[1:] + h_m[:-1])
    v_m = 0.5 * (vel_ned_mps[1:] + vel_ned_mps[:-1])
    w_ie, w_en = earth_rates(lat_m, h_m, v_m)
    f[1:] = dv + np.cross(2.0 * w_ie + w_en, v_m)
    f[1:, 2] -= gravity_first_order_mps2(lat_m, h_m)
    f[0] = f[1]
    return f


def system_matrix(
    lat_rad: np.ndarray,
    h_m: np.ndarray,
    vel_ned_mps: np.ndarray,
    C_nb: np.ndarray,
    fsp_ned_mps2: np.ndarray,
    vertical: VerticalChannel | None = None,
    loop_on: np.ndarray | None = None,
) -> np.ndarray:
    """Continuous-time F (c, 16, 16) from the INS state over each interval (c epochs).

    Inputs (c,), (c,), (c, 3), (c, 3, 3), (c, 3); SI units, radians; ``vertical``: the INS's
    vertical channel (None: free inertial); ``loop_on`` (c,): share of each interval the loop
    is closed (GNSS-height aiding through an outage opens it), None = always.
    """
    c = lat_rad.shape[0]
    R_M, R_N = radii_m(lat_rad)
    Rm, Rn = R_M + h_m, R_N + h_m
    tl = np.tan(lat_rad)
    cl, sl = np.cos(lat_rad), np.sin(lat_rad)
    vn, ve, vd = vel_ned_mps[:, 0], vel_ned_mps[:, 1], vel_ned_mps[:, 2]
    w_ie, w_en = earth_rates(lat_rad, h_m, vel_ned_mps)
    Om = WGS84_OMEGA_IE_RADPS

    # δω_ie = N_r δr, δω_en = M_r δr + M_v δv   (δL = δr_N/Rm, δh = −δr_D)
    N_r = np.zeros((c, 3, 3))
    N_r[:, 0, 0] = -Om * sl / Rm
    N_r[:, 2, 0] = -Om * cl / Rm
    M_r = np.zeros((c, 3, 3))
    M_r[:, 0, 2] = ve / Rn**2
    M_r[:, 1, 2] = -vn / Rm**2
    M_r[:, 2, 0] = -ve / (cl**2 * Rn * Rm)
    M_r[:, 2, 2] = -ve * tl / Rn**2
    M_v = np.zeros((c, 3, 3))
    M_v[:, 0, 1] = 1.0 / Rn
    M_v[:, 1, 0] = -1.0 / Rm
    M_v[:, 2, 1] = -tl / Rn

    F = np.zeros((c, N_STATES, N_STATES))
    # position (NED metres of the geodetic error)
    F[:, 0, 0] = -vd / Rm
    F[:, 0, 2] = vn / Rm
    F[:, 1, 0] = ve * tl / Rm
    F[:, 1, 1] = -(vd / Rn + vn * tl / Rm)
    F[:, 1, 2] = ve / Rn
    F[:, POS, VEL] = np.eye(3)
    # velocity
    V = skew(vel_ned_mps)
    F[:, VEL, POS] = V @ (2.0 * N_r + M_r)
    g = gravity_first_order_mps2(lat_rad, h_m)
    F[:, 5, 2] += 2.0 * g / np.sqrt(R_M * R_N)
    F[:, VEL, VEL] = -skew(2.0 * w_ie + w_en) + V @ M_v
    F[:, VEL, ATT] = skew(fsp_ned_mps2)
    F[:, VEL, BA] = C_nb
    # attitude
    F[:, ATT, POS] = N_r + M_r
    F[:, ATT, VEL] = M_v
    F[:, ATT, ATT] = -skew(w_ie + w_en)
    F[:, ATT, BG] = -C_nb
    if vertical is not None:
        add_vertical(F, vertical, loop_on)
    return F


def add_vertical(
    F: np.ndarray, vertical: VerticalChannel, loop_on: np.ndarray | None = None
) -> np.ndarray:
    """Add the vertical channel's terms to a free-inertial F (..., 16, 16), in place; returns F.

    ``loop_on`` (...,) scales the gains (share of each interval the loop is closed).
    """
    if vertical.decoupled:
        F[..., 5, :] = 0.0  # no inertial error reaches the vertical velocity
        F[..., 2, :] = 0.0
        F[..., 2, 5] = 1.0
        return F
    on = 1.0 if loop_on is None else loop_on
    k1, k2, k3 = vertical.gains
    F[..., 2, 2] -= k1 * on
    F[..., 5, 2] -= k2 * on
    if vertical.integrator:
        F[..., 5, BARO] = 1.0
        F[..., BARO, 2] = -k3 * on
    return F


def vertical_noise_density(vertical: VerticalChannel) -> np.ndarray:
    """The vertical channel's own continuous process noise (16, 16), to add to
    :func:`noise_density`'s: the aiding height's noise through the gains, or the decoupled
    channel's acceleration noise (scaled by loop_on² where the loop is partly open)."""
    q = np.zeros((N_STATES, N_STATES))
    if vertical.decoupled:
        q[5, 5] = vertical.decoupled_accel_noise_mps2_per_sqrt_hz**2
        return q
    if vertical.aid_psd_m2_s > 0.0:
        g = np.zeros(N_STATES)
        g[2], g[5] = vertical.k1_per_s, vertical.k2_per_s2
        if vertical.integrator:
            g[BARO] = vertical.k3_per_s3
        q += vertical.aid_psd_m2_s * np.outer(g, g)
    return q


def noise_density(
    arw_rad_per_sqrt_s: float,
    vrw_mps_per_sqrt_s: float,
    gyro_bias_rw_radps_per_sqrt_s: float,
    accel_bias_rw_mps2_per_sqrt_s: float,
) -> np.ndarray:
    """Continuous process-noise spectral density Q (16, 16), diagonal.

    ARW and VRW are isotropic in body axes, so C Q Cᵀ = Q and Q does not depend on attitude.
    """
    q = np.zeros(N_STATES)
    q[VEL] = vrw_mps_per_sqrt_s**2
    q[ATT] = arw_rad_per_sqrt_s**2
    q[BG] = gyro_bias_rw_radps_per_sqrt_s**2
    q[BA] = accel_bias_rw_mps2_per_sqrt_s**2
    return np.diag(q)


def _series_numpy(F: np.ndarray, Q: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The series of :func:`discretise` on h (c, 1, 1) [s], as batched dense products (the
    reference of the compiled ``series`` kernel, ``estimate.kernels``)."""
    k = F.shape[-1]
    Fh = F * h
    F2 = Fh @ Fh
    F3 = F2 @ Fh
    Phi = np.eye(k) + Fh + F2 / 2.0 + F3 / 6.0
    Qh = Q * h
    FQ = Fh @ Qh
    FQFt = FQ @ np.swapaxes(Fh, 1, 2)
    F2Q = Fh @ FQ
    Qd = Qh + (FQ + np.swapaxes(FQ, 1, 2)) / 2.0 + (F2Q + np.swapaxes(F2Q, 1, 2) + 2 * FQFt) / 6.0
    return Phi, Qd


def discretise(
    F: np.ndarray,
    Q: np.ndarray,
    dt_s: np.ndarray,
    *,
    compiled: bool = True,
    out: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Φ and Q_d (c, k, k) for constant F over intervals dt_s (c,) [s]; ``Q`` (k, k) or
    (c, k, k) [continuous spectral density]; ``out``: two C-contiguous (c, k, k) arrays the
    compiled series may fill in place (returned then; otherwise new arrays are).

    Third-order series Φ = I + F h + F²h²/2 + F³h³/6 and
    Q_d = Q h + (FQ + QFᵀ)h²/2 + (F²Q + 2FQFᵀ + QFᵀ²)h³/6 on h = dt / 2^j ≤ MAX_SERIES_DT_S,
    composed j times by squaring. For this model's spectrum (Schuler 1.2e-3 rad/s) the series
    is exact to ~1e-6 relative at h = 1 s; the bias → velocity → position chain is exact.
    ``compiled``: the compiled kernel (``estimate.kernels.series``, the sparse products of F;
    default) or the batched NumPy products; the two agree to rounding.
    """
    c, k, _ = F.shape
    j = np.zeros(c, dtype=np.int64)
    long = dt_s > MAX_SERIES_DT_S
    j[long] = np.ceil(np.log2(dt_s[long] / MAX_SERIES_DT_S)).astype(np.int64)
    h = dt_s / 2.0**j
    levels = int(j.max(initial=0))
    if compiled:
        from estimate import kernels

        if out is not None:
            Phi, Qd = out  # filled in place, symmetrised by the kernels
        else:
            Phi, Qd = np.empty((c, k, k)), np.empty((c, k, k))
        Q3 = np.ascontiguousarray(Q[None] if Q.ndim == 2 else Q, dtype=np.float64)
        F64 = np.ascontiguousarray(F, dtype=np.float64)
        kernels.series(F64, Q3, h.astype(np.float64), Phi, Qd, levels == 0)
        if levels:
            kernels.compose(Phi, Qd, j)
        return Phi, Qd
    Phi, Qd = _series_numpy(F, Q, h[:, None, None])
    for level in range(levels):
        sel = j > level
        P_, Q_ = Phi[sel], Qd[sel]
        Qd[sel] = P_ @ Q_ @ np.swapaxes(P_, 1, 2) + Q_
        Phi[sel] = P_ @ P_
    return Phi, 0.5 * (Qd + np.swapaxes(Qd, 1, 2))
