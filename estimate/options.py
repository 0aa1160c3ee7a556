"""Settings shared by the smoothers: priors and noise of the error sources.

Defaults describe a navigation-grade INS (MODEL.md §5, the estimate issue): angle random walk
0.002 °/√h, velocity random walk 20 µg/√Hz, bias random walks 0.001 °/h/√h and 5 µg/√h.
All fields are SI (rad, rad/s, m/s², m, m/s); the names say the unit.
"""

from __future__ import annotations

from dataclasses import dataclass

from estimate.names import VerticalMode
from navbase.units import (
    ARCSEC_TO_RAD,
    DEG_PER_H_TO_RAD_PER_S,
    DEG_PER_SQRT_H_TO_RAD_PER_SQRT_S,
    DEG_TO_RAD,
    UG_TO_MPS2,
)

#: 1 µg/√Hz of velocity random walk in (m/s)/√s
UG_PER_SQRT_HZ_TO_MPS_PER_SQRT_S = UG_TO_MPS2
#: 1 °/h/√h of gyro bias random walk in (rad/s)/√s
DEG_PER_H_PER_SQRT_H_TO_RADPS_PER_SQRT_S = DEG_PER_H_TO_RAD_PER_S / 60.0
#: 1 µg/√h of accelerometer bias random walk in (m/s²)/√s
UG_PER_SQRT_H_TO_MPS2_PER_SQRT_S = UG_TO_MPS2 / 60.0


@dataclass(frozen=True, slots=True)
class SmootherOptions:
    """Priors (1σ at the first epoch) and process noise of the error-state models."""

    # priors
    tilt_sigma0_rad: float = 60.0 * ARCSEC_TO_RAD
    heading_sigma0_rad: float = 0.1 * DEG_TO_RAD
    gyro_bias_sigma0_radps: float = 0.02 * DEG_PER_H_TO_RAD_PER_S
    accel_bias_sigma0_mps2: float = 100.0 * UG_TO_MPS2
    #: None: taken from the first measurement's stated accuracy
    pos_sigma0_m: float | None = None
    vel_sigma0_mps: float | None = None
    #: floors of the residual clock states' prior 1σ (estimate.ins3d_clock): align's stated σ,
    #: never below these. Offset: 50 ms, align's allowance for an autopilot's UTC against the
    #: receiver's (AlignOptions.nominal_clock_allowance_s). Drift: 5 ppm (5e-6 s/s), wide
    #: enough that the flight's data decide it (align's motion match once said 21.8 ± 0.27 ppm
    #: of a 20 ppm clock; crystal clocks are specified to ±20–50 ppm)
    clock_offset_sigma0_floor_s: float = 0.05
    clock_drift_sigma0_floor_s_per_s: float = 5e-6
    # process noise
    angle_random_walk_rad_per_sqrt_s: float = 0.002 * DEG_PER_SQRT_H_TO_RAD_PER_SQRT_S
    velocity_random_walk_mps_per_sqrt_s: float = 20.0 * UG_PER_SQRT_HZ_TO_MPS_PER_SQRT_S
    gyro_bias_rw_radps_per_sqrt_s: float = 0.001 * DEG_PER_H_PER_SQRT_H_TO_RADPS_PER_SQRT_S
    accel_bias_rw_mps2_per_sqrt_s: float = 5.0 * UG_PER_SQRT_H_TO_MPS2_PER_SQRT_S
    # measurement handling
    gate_sigma: float = 5.0  # innovation gate, in σ of the innovation, per component
    use_velocity: bool = True
    # model fit (estimate.fit, docs/model.md "Does the model fit the flight?"): with 10⁴–10⁵
    # updates the χ² band of the mean NIS is ±1 %, so these are engineering tolerances
    #: variance factor (mean NIS / dof) above which inconsistency is warned about; the verdicts'
    #: σ are multiplied by max(1, √factor) whatever it is (1.5: stated σ 22 % optimistic)
    fit_variance_factor_tolerance: float = 1.5
    #: variance factor (overall, of one component or one window) above which the model does not
    #: fit the flight and no verdict may rest on it (2× the tolerance; σ 1.7× optimistic)
    fit_max_variance_factor: float = 3.0
    #: length of the consecutive windows of the per-window variance factors [s]
    fit_window_s: float = 600.0
    #: largest / smallest window factor above which the windows show structure (does not fit)
    fit_max_window_ratio: float = 2.0
    #: share of the measurement components the gate may reject before the model is judged not
    #: to fit (a 5σ gate rejects 6e-7 of Gaussian data) [fraction, 0.01 = 1 %]
    fit_max_gated_fraction: float = 0.01
    #: largest move of a random-walk state (bias) in σ of its own random walk, |Δx̂| / (q√Δt),
    #: beyond which it absorbs an unmodelled error (a correct model stays below ~√(2 ln n) ≈ 5)
    fit_max_excursion_sigma: float = 8.0
    #: the Kalman engine (``estimate.kalman.ENGINES``): ``"compiled"`` (the C kernels, or numba's
    #: where they are not built: ``estimate.kernels``) or ``"numpy"`` (the reference loop); the
    #: same numbers to rounding
    kalman_engine: str = "compiled"
    # the INS under test
    #: time constant of the INS's barometric vertical-channel loop (third order, poles at −1/τ)
    #: used by ``vertical="loop"`` when ``vertical_gains`` is None (None there: free inertial),
    #: and one of the starting points of the identification
    baro_time_constant_s: float | None = 100.0
    #: the INS's vertical channel (docs/model.md, "The vertical channel"): ``"identify"`` (the
    #: loop's gains by maximum likelihood from the flight; for an unknown INS), ``"loop"`` (a
    #: baro-inertial loop with ``vertical_gains``, else the third-order loop of
    #: ``baro_time_constant_s``), ``"free"`` (free inertial; short flights), ``"gnss_height"``
    #: (a loop closed on a GNSS height: ``vertical_gains``, else identified), ``"baro"`` (a pure
    #: barometric height: the vertical errors are decoupled from the inertial ones)
    vertical: VerticalMode = VerticalMode.IDENTIFY
    #: (k1 [1/s], k2 [1/s²], k3 [1/s³]) of the loop δṙ_D −= k1 δr_D, δv̇_D += −k2 δr_D + a,
    #: ȧ = −k3 δr_D, as the INS manufacturer states them (k3 = 0: second order, no integrator)
    vertical_gains: tuple[float, float, float] | None = None
    #: identification: number of block-averaged epochs its likelihood is evaluated on
    vertical_identify_epochs: int = 400
    #: identification: longest block of reference epochs averaged into one of those [s]
    vertical_identify_max_block_s: float = 10.0
    #: identification: largest relative 1σ of ω0, ζ (and the real pole) for the loop to count
    #: as identified; beyond it the vertical is decoupled and accel_bias_z weakly observable
    vertical_identify_max_rel_sigma: float = 0.3
    #: decoupled vertical (``"baro"``, or a loop the flight cannot identify): white acceleration
    #: noise driving the vertical velocity error [(m/s²)/√Hz = (m/s)/√s]
    vertical_decoupled_accel_noise_mps2_per_sqrt_hz: float = 1e-3
