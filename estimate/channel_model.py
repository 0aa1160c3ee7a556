"""The paper's single-channel error model for the two horizontal channels, as a Kalman model.

Each channel is the loop of :mod:`estimate.loop` augmented with its gyro drift and
accelerometer bias as states. Signs follow the 3-D model (``estimate.ins3d_model``): errors
are INS − true, ``C_nb(INS) = (I − [φ×]) C_nb(true)``, sensor errors measured − true, gyro
drift and accelerometer bias in the navigation frame (C_nb · body). Neglecting Earth rate and
the coupling between channels (the paper's model; MODEL.md §5)::

    north:  δS_N' = δV_N − K3 δS_N
            δV_N' = −K1 δV_N + g φ_E + b_N
            φ_E'  = −(1/R_M − K2) δV_N − ε_E
    east:   δS_E' = δV_E − K3 δS_E
            δV_E' = −K1 δV_E − g φ_N + b_E
            φ_N'  = (1/R_N − K2) δV_E − ε_N
    ε', b' = white noise (random walks; with zero noise: random constants)

so the paper's tilt α is −φ_E in the north channel (ω_dr = ε_E) and +φ_N in the east channel
(ω_dr = −ε_N); both produce the specific-force error −g α. Radii include the height
(:func:`navbase.earth.radii_plus_height_m`); gravity is the linear free-air model
(:func:`navbase.earth.gravity_linear_free_air_mps2`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from estimate.errors import EstimationError
from estimate.loop import Gains

#: state vector: north channel block, then east channel block
STATE_NAMES: tuple[str, ...] = (
    "dpos_n_m",
    "dvel_n_mps",
    "tilt_e_rad",
    "gyro_drift_e_radps",
    "accel_bias_n_mps2",
    "dpos_e_m",
    "dvel_e_mps",
    "tilt_n_rad",
    "gyro_drift_n_radps",
    "accel_bias_e_mps2",
)
N_STATES = len(STATE_NAMES)
IDX = {name: i for i, name in enumerate(STATE_NAMES)}
#: offsets within a channel block
S, V, PHI, DRIFT, BIAS = 0, 1, 2, 3, 4
NORTH, EAST = 0, 5
#: measured components (INS − reference) and the state each observes
COMPONENTS: tuple[str, ...] = ("dpos_n_m", "dpos_e_m", "dvel_n_mps", "dvel_e_mps")
COMPONENT_STATE = (NORTH + S, EAST + S, NORTH + V, EAST + V)


def continuous_F(R_north_m: float, R_east_m: float, g_mps2: float, gains: Gains) -> np.ndarray:
    """Continuous-time F (10, 10) of both channels (state order :data:`STATE_NAMES`)."""
    K1, K2, K3 = gains.as_tuple()
    F = np.zeros((N_STATES, N_STATES))
    for base, R, sign in ((NORTH, R_north_m, 1.0), (EAST, R_east_m, -1.0)):
        F[base + S, base + S] = -K3
        F[base + S, base + V] = 1.0
        F[base + V, base + V] = -K1
        F[base + V, base + PHI] = sign * g_mps2  # north: +g φ_E, east: −g φ_N
        F[base + V, base + BIAS] = 1.0
        F[base + PHI, base + V] = -sign * (1.0 / R - K2)  # north: −(1/R−K2) δV_N, east: +
        F[base + PHI, base + DRIFT] = -1.0  # φ' ∋ −ε (measured − true)
    return F


def continuous_Q(
    vrw_mps_per_sqrt_s: float,
    arw_rad_per_sqrt_s: float,
    gyro_rw_radps_per_sqrt_s: float,
    accel_rw_mps2_per_sqrt_s: float,
) -> np.ndarray:
    """Diagonal power spectral densities (10, 10) of the white noises driving each state."""
    q = np.zeros(N_STATES)
    for base in (NORTH, EAST):
        q[base + V] = vrw_mps_per_sqrt_s**2
        q[base + PHI] = arw_rad_per_sqrt_s**2
        q[base + DRIFT] = gyro_rw_radps_per_sqrt_s**2
        q[base + BIAS] = accel_rw_mps2_per_sqrt_s**2
    return np.diag(q)


def reference_noise_Q(
    gains: Gains, sigma_vel_mps: float, sigma_pos_m: float, dt_s: float
) -> np.ndarray:
    """PSD (10, 10) of the reference errors fed back through the gains of a corrected loop.

    A white reference error of variance σ² sampled every ``dt_s`` is modelled as continuous
    white noise of PSD σ² dt entering through K1, K2 (velocity) and K3 (position), with the
    paper's signs (north: α = −φ_E; east: α = +φ_N). Its correlation with the measurement noise
    is neglected.
    """
    K1, K2, K3 = gains.as_tuple()
    Q = np.zeros((N_STATES, N_STATES))
    for base, tilt_sign in ((NORTH, -1.0), (EAST, 1.0)):
        gv = np.zeros(N_STATES)
        gv[base + V] = K1
        gv[base + PHI] = tilt_sign * K2
        gs = np.zeros(N_STATES)
        gs[base + S] = K3
        Q += (np.outer(gv, gv) * sigma_vel_mps**2 + np.outer(gs, gs) * sigma_pos_m**2) * dt_s
    return Q


def van_loan(F: np.ndarray, Qc: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation over ``dt_s`` (Van Loan).

    Φ = e^{F dt}, Qd = ∫₀^dt e^{Fs} Qc e^{Fᵀs} ds; both (k, k).
    """
    k = F.shape[0]
    A = np.zeros((2 * k, 2 * k))
    A[:k, :k] = -F
    A[:k, k:] = Qc
    A[k:, k:] = F.T
    B = scipy.linalg.expm(A * dt_s)
    Phi = B[k:, k:].T
    Qd = Phi @ B[:k, k:]
    return Phi, 0.5 * (Qd + Qd.T)


@dataclass(frozen=True, slots=True)
class StepTransitions:
    """Φ and Q_d of the constant-F model by distinct step: ``Phi_u``/``Qd_u`` (u, k, k), one
    per distinct interval (to the microsecond), and ``step`` (n − 1,) each interval's index
    into them; a regular log has one. Epoch i ≥ 1 is reached with ``Phi_u[step[i − 1]]``."""

    Phi_u: np.ndarray
    Qd_u: np.ndarray
    step: np.ndarray

    @property
    def n_epochs(self) -> int:
        return int(self.step.size) + 1

    def make(self, lo: int, hi: int) -> tuple[np.ndarray, np.ndarray]:
        """Φ, Q_d (hi − lo, k, k) of epochs lo … hi − 1 (epoch 0: I and 0)."""
        k = self.Phi_u.shape[1]
        a = max(lo, 1)
        Phi = np.empty((hi - lo, k, k))
        Qd = np.empty((hi - lo, k, k))
        if lo == 0:
            Phi[0], Qd[0] = np.eye(k), np.zeros((k, k))
        Phi[a - lo :] = self.Phi_u[self.step[a - 1 : hi - 1]]
        Qd[a - lo :] = self.Qd_u[self.step[a - 1 : hi - 1]]
        return Phi, Qd


def step_transitions(F: np.ndarray, Qc: np.ndarray, t_s: np.ndarray) -> StepTransitions:
    """The :class:`StepTransitions` between consecutive epochs ``t_s`` (n,) [s]: one matrix
    exponential (Van Loan) per distinct step."""
    dt = np.diff(t_s)
    if np.any(~np.isfinite(dt)) or np.any(dt <= 0.0):
        i = int(np.flatnonzero(~(dt > 0.0))[0]) + 1
        raise EstimationError("epoch times are not strictly increasing", epoch=i)
    keys = np.round(dt * 1e6).astype(np.int64)
    uniq, inverse = np.unique(keys, return_inverse=True)
    k = F.shape[0]
    Phi_u, Qd_u = np.empty((uniq.size, k, k)), np.empty((uniq.size, k, k))
    for u, key in enumerate(uniq):
        Phi_u[u], Qd_u[u] = van_loan(F, Qc, float(key) * 1e-6)
    return StepTransitions(Phi_u, Qd_u, inverse.astype(np.int64))


def discretise(F: np.ndarray, Qc: np.ndarray, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stacked Φ (n, k, k) and Qd (n, k, k) between consecutive epochs ``t_s`` (n,) [s].

    ``Phi[i]`` takes epoch i−1 to i (``Phi[0]`` = I, ``Qd[0]`` = 0): :func:`step_transitions`
    written out for every epoch.
    """
    st = step_transitions(F, Qc, t_s)
    return st.make(0, st.n_epochs)


@dataclass(frozen=True, slots=True)
class ConstantFit:
    """Weighted least-squares fit of the noise-free channel model (random constants only).

    ``params`` (10,): the state at the first epoch, in :data:`STATE_NAMES` order (drifts and
    biases are constants). Tilt and accelerometer bias of one channel enter the measurements
    only as g·φ0 ± b, so the fit is rank-deficient by one per channel; ``params`` is the
    minimum-norm solution (in σ-scaled units) and ``rank`` says how many combinations the data
    determine. ``residual`` (n, m): z − H x(t) in the measurement's unit (NaN where missing).
    """

    params: np.ndarray
    rank: int
    residual: np.ndarray


def fit_constants(
    Phi: np.ndarray | StepTransitions,
    z: np.ndarray,
    R: np.ndarray,
    H: np.ndarray,
    scale: np.ndarray,
) -> ConstantFit:
    """Fit x(t_i) = Φ(t_i) x0 to ``z`` (n, m), weights 1/√R (n, m), through ``H`` (n, m, k).

    ``Phi`` (n, k, k) (or :class:`StepTransitions`) are the epoch-to-epoch transitions of the
    model (Φ does not depend on the process noise);
    ``scale`` (k,) the typical size of each state (its prior σ), used to condition the problem.
    This is the "no choice of its parameters removes it" residual of MODEL.md §5: whatever the
    model cannot follow with constant parameters is model mismatch (plus measurement noise).
    """
    from estimate import kernels

    n, m, k = H.shape
    A = np.empty((n, m, k))
    # Φ(t_i) = Φ_i Φ(t_{i−1}), carried (no (n, k, k) stack of them), compiled
    f64 = np.float64
    if isinstance(Phi, StepTransitions):
        Phi_u, step = np.ascontiguousarray(Phi.Phi_u, f64), np.asarray(Phi.step, np.int64)
    else:
        Phi_u, step = np.ascontiguousarray(Phi, f64), np.arange(1, n, dtype=np.int64)
    kernels.transition_rows(Phi_u, step, np.ascontiguousarray(H, f64), A)
    A *= scale[None, None, :]
    used = np.isfinite(z)
    w = 1.0 / np.sqrt(R[used])
    p_scaled, _res, rank, _sv = np.linalg.lstsq(A[used] * w[:, None], z[used] * w, rcond=1e-10)
    params = p_scaled * scale
    model = np.einsum("nml,l->nm", A, p_scaled)
    residual = np.where(used, z - model, np.nan)
    return ConstantFit(params=params, rank=int(rank), residual=residual)
