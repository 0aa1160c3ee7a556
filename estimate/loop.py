"""The seed paper's single-channel corrected INS, linearised correctly (MODEL.md §1).

State ``x = [δV, α, δS]`` (velocity error [m/s], platform tilt [rad], position error [m]),
errors computed minus true; α is signed so that it produces a specific-force error −gα.
Inputs ``u`` in :data:`SOURCES` order: gyro drift ω_dr [rad/s], accelerometer bias Δa [m/s²],
radius error ΔR [m], gravity error Δg [m/s²], reference velocity error ΔVc [m/s], reference
position error ΔSc [m]. Corrections are K·(reference − INS)::

    δV' = −K1 δV − g α               + Δa + K1 ΔVc − α0 Δg
    α'  = (1/R − K2) δV              + ω_dr − (V/R²) ΔR + K2 ΔVc
    δS' =  δV − K3 δS                + K3 ΔSc

With K = 0 this is the free-inertial Schuler loop ``p (p² + g/R)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from estimate.errors import ModelError
from estimate.names import ModelSource
from navbase.units import PAPER_G_MPS2, PAPER_R_M, PAPER_V_MPS

#: error sources of the model, in the column order of ``G``
SOURCES: tuple[ModelSource, ...] = tuple(ModelSource)
#: SI unit of each source (a unit step of the source is 1 of this unit)
SOURCE_UNITS: dict[str, str] = {
    ModelSource.GYRO_DRIFT: "rad/s",
    ModelSource.ACCEL_BIAS: "m/s2",
    ModelSource.RADIUS_ERROR: "m",
    ModelSource.GRAVITY_ERROR: "m/s2",
    ModelSource.GNSS_VEL_ERROR: "m/s",
    ModelSource.GNSS_POS_ERROR: "m",
}
#: model outputs (state order) and their SI units
OUTPUTS: tuple[str, ...] = ("vel", "tilt", "pos")
OUTPUT_UNITS: dict[str, str] = {"vel": "m/s", "tilt": "rad", "pos": "m"}

#: state indices
I_VEL, I_TILT, I_POS = 0, 1, 2

#: the paper's ω0 as a fraction of the Schuler rate (ω0 = 0.01 ω_s)
PAPER_OMEGA0_FRACTION = 0.01


@dataclass(frozen=True, slots=True)
class LoopParams:
    """Constants of the loop: Earth radius [m], gravity [m/s²], ground speed [m/s]."""

    R_m: float = PAPER_R_M
    g_mps2: float = PAPER_G_MPS2
    V_mps: float = PAPER_V_MPS

    def __post_init__(self) -> None:
        for name in ("R_m", "g_mps2"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ModelError(f"LoopParams.{name} must be finite and > 0, got {value!r}")
        if not math.isfinite(self.V_mps):
            raise ModelError(f"LoopParams.V_mps must be finite, got {self.V_mps!r}")


@dataclass(frozen=True, slots=True)
class Gains:
    """Correction gains: K1 [1/s] on velocity, K2 [1/m] velocity→tilt, K3 [1/s] on position."""

    K1_per_s: float
    K2_per_m: float
    K3_per_s: float

    def __post_init__(self) -> None:
        for name in ("K1_per_s", "K2_per_m", "K3_per_s"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ModelError(f"Gains.{name} must be finite, got {value!r}")

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.K1_per_s, self.K2_per_m, self.K3_per_s)


#: the paper's constants (R = 6 370 000 m, g = 9.81 m/s², V = 200 m/s)
DEFAULT_PARAMS = LoopParams()

#: no corrections: the free-inertial Schuler loop
FREE_INERTIAL = Gains(0.0, 0.0, 0.0)


def schuler_rate(params: LoopParams = DEFAULT_PARAMS) -> float:
    """ω_s = √(g/R) [rad/s] (1.24098e-3 rad/s, period 84.4 min, for the paper's constants).

    The paper prints √(R/g); its numbers use √(g/R).
    """
    return math.sqrt(params.g_mps2 / params.R_m)


def characteristic_polynomial(gains: Gains, params: LoopParams = DEFAULT_PARAMS) -> np.ndarray:
    """Coefficients of det(pI − F), highest power first, shape (4,).

    Δ(p) = (p + K3)(p² + K1 p + g/R − g K2)
         = p³ + (K1+K3) p² + (K1K3 − gK2 + g/R) p + gK3/R − gK2K3.
    """
    K1, K2, K3 = gains.as_tuple()
    g, R = params.g_mps2, params.R_m
    return np.array([1.0, K1 + K3, K1 * K3 - g * K2 + g / R, g * K3 / R - g * K2 * K3])


def system_matrices(
    gains: Gains, params: LoopParams = DEFAULT_PARAMS, alpha0_rad: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """``F`` (3, 3) and ``G`` (3, 6) of ``x' = F x + G u`` (x = [δV, α, δS], u in SOURCES order).

    ``alpha0_rad`` is the nominal tilt through which the gravity error acts (−α0 Δg).
    """
    K1, K2, K3 = gains.as_tuple()
    g, R, V = params.g_mps2, params.R_m, params.V_mps
    F = np.array(
        [
            [-K1, -g, 0.0],
            [1.0 / R - K2, 0.0, 0.0],
            [1.0, 0.0, -K3],
        ]
    )
    #               ω_dr  Δa    ΔR          Δg           ΔVc  ΔSc
    G = np.array(
        [
            [0.0, 1.0, 0.0, -alpha0_rad, K1, 0.0],
            [1.0, 0.0, -V / R**2, 0.0, K2, 0.0],
            [0.0, 0.0, 0.0, 0.0, 0.0, K3],
        ]
    )
    return F, G


def source_index(source: str) -> int:
    """Column of ``source`` in ``G``; ModelError naming the valid sources otherwise."""
    try:
        return SOURCES.index(source)
    except ValueError:
        raise ModelError(
            f"unknown error source {source!r}; expected one of {', '.join(SOURCES)}"
        ) from None
