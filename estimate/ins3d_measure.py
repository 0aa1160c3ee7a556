"""The 3-D model's measurements and prior (:func:`measurements`), from its prepared inputs.

Rows of H: INS − reference position (NED [m], with the lever-arm attitude term) and velocity
(NED [m/s]) on the error states of ``estimate.ins3d_model``, plus the residual clock states'
rows when there are any (``estimate.ins3d_clock``). The first valid epoch's position (and, when
it has one, velocity) difference sets the initial error state instead of updating it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from estimate.ins3d_clock import clock_rows, initial_covariance, velocity_rate_mps2
from estimate.ins3d_model import ATT, BA, BARO, BG, COMPONENTS, N_STATES, POS, VEL
from estimate.options import SmootherOptions
from navbase.rotation import skew

if TYPE_CHECKING:
    from estimate.ins3d import Inputs3d

#: prior σ of the velocity error when neither the options nor the first epoch give one [m/s]
DEFAULT_VEL_SIGMA0_MPS = 1.0


@dataclass(frozen=True)
class Measurements:
    """The model's measurements and prior: ``z`` (n, 6) with the epoch-0 rows that set the
    initial state NaN'd, ``H`` (n, 6, k), ``R`` (n, 6) variances (NaN where z is), ``x0`` (k,),
    ``P0`` (k, k)."""

    z: np.ndarray
    H: np.ndarray
    R: np.ndarray
    x0: np.ndarray
    P0: np.ndarray


def measurements(inp: Inputs3d, options: SmootherOptions) -> Measurements:
    """H, R, the prior from the first epoch's differences, and the remaining measurements."""
    n, k = inp.t_s.size, inp.n_states
    k0 = N_STATES
    m = len(COMPONENTS)
    H = np.zeros((n, m, k))
    H[:, 0:3, POS] = np.eye(3)
    H[:, 0:3, ATT] = skew(inp.C_nb @ inp.lever_arm_b_m)
    H[:, 3:6, VEL] = np.eye(3)
    if inp.clock is not None:
        acc = velocity_rate_mps2(inp.t_s, inp.vel_ned_mps)
        H[:, :, k0:] = clock_rows(inp.clock, inp.t_s, inp.vel_ned_mps, acc)
    R = inp.sigma**2

    z = inp.z.copy()
    x0 = np.zeros(k)
    p0 = np.zeros(k)
    x0[POS] = z[0, 0:3]
    p0[POS] = options.pos_sigma0_m**2 if options.pos_sigma0_m is not None else R[0, 0:3]
    z[0, 0:3] = np.nan  # used for the initial state
    init_rows = [0, 1, 2]  # measurement rows that set the initial state
    if np.all(np.isfinite(z[0, 3:6])):
        init_rows += [3, 4, 5]
        x0[VEL] = z[0, 3:6]
        p0[VEL] = options.vel_sigma0_mps**2 if options.vel_sigma0_mps is not None else R[0, 3:6]
        z[0, 3:6] = np.nan
    else:
        v0 = options.vel_sigma0_mps
        p0[VEL] = (v0 if v0 is not None else DEFAULT_VEL_SIGMA0_MPS) ** 2
    p0[ATT] = (
        options.tilt_sigma0_rad**2,
        options.tilt_sigma0_rad**2,
        options.heading_sigma0_rad**2,
    )
    p0[BG] = options.gyro_bias_sigma0_radps**2
    p0[BA] = options.accel_bias_sigma0_mps2**2
    p0[BARO] = options.accel_bias_sigma0_mps2**2
    P0 = np.diag(p0)
    if inp.clock is not None:
        P0 = initial_covariance(P0, inp.clock, H[0, init_rows, k0:], init_rows)
    return Measurements(z=z, H=H, R=np.where(np.isfinite(z), R, np.nan), x0=x0, P0=P0)


__all__ = ["DEFAULT_VEL_SIGMA0_MPS", "Measurements", "measurements"]
