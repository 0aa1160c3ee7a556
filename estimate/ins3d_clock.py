"""Residual clock error of a two-recorder flight as states of the ``3d`` smoother.

When ``align``'s clock relation is uncertain (``pair.clock.uncertain``: estimated from the
motion, or the recording's nominal relation, ``"nominal_link"`` / ``"nominal_link_verified"``),
the INS samples were put on the reference's time base with ``t_ref = t_ins + ô + d̂·(t_ins −
t_mid)`` and the estimate (ô, d̂) is uncertain. The residual is modelled as

    τ(t) = δt0 + δd·(t − t_mid)      (δt0 [s] at t_mid, δd [s/s], random constants)

with the truth ``o = ô + δt0``, ``d = d̂ + δd`` (the residual is what must be ADDED to align's
estimate). Sign: the INS sample that align stamps ``T`` was truly taken at ``T + τ`` (its
assigned time is ``t_ins + ô + …`` = true time − τ), so the difference formed at reference
epoch ``T`` is ``INS(T + τ) − REF(T) ≈ v·τ`` in position and ``a·τ`` in velocity: a too-small
estimated offset (τ > 0) makes the INS position LEAD the reference along the velocity.
Hence the measurement rows ``∂dpos/∂(δt0, δd) = v_ned·[1, t − t_mid]`` and
``∂dvel/∂(δt0, δd) = a_ned·[1, t − t_mid]`` (checked against the simulator in
``tests/test_smoother3d_clock.py``).

``a_ned`` is the centred difference of the INS NED velocity over the epochs
(:func:`velocity_rate_mps2`): it is the rate of exactly the quantity being differenced, needs no
gravity model, Coriolis term or accelerometer (whose bias is one of the unknowns), and the INS
velocity is smooth, so the difference adds no noise worth speaking of.

Priors: σ(δt0) = max(``clock.sigma_offset_s``, ``SmootherOptions.clock_offset_sigma0_floor_s``),
σ(δd) = max(``clock.sigma_drift_ppm``·1e-6, ``clock_drift_sigma0_floor_s_per_s``): align's
stated σ, never narrower than a floor, because a prior narrower than align's true error pins
the residual near zero (align's motion match said 21.8 ± 0.27 ppm of a 20 ppm clock, and the
residual state ended 2.9σ off; from a wide prior the data recover 19.92 ppm). Each state is
included only when the relation is uncertain and its σ is finite; a ``"shared_clock"``,
``"link"`` or ``"given"`` relation (one clock, or the user vouches for it) adds none, so those
runs are the 16-state model unchanged, and so does a held term (σ 0: a drift the user gave).
A non-finite σ (align could not determine the drift) leaves the state out with a warning: a
flat prior would let the smoother trade the drift freely against the biases.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from align import AlignedPair
from estimate.names import Derived, Source
from estimate.options import SmootherOptions
from estimate.result import EstimateWarning, EstimateWarningKind, SourceEstimate

CLOCK_STATE_NAMES: tuple[str, str] = ("clock_offset_residual_s", "clock_drift_residual_s_per_s")
CLOCK_SOURCE_NAMES: tuple[Source, Source] = (
    Source.CLOCK_OFFSET_RESIDUAL,
    Source.CLOCK_DRIFT_RESIDUAL,
)
CLOCK_REFINED_NAMES: tuple[Derived, Derived] = (
    Derived.CLOCK_OFFSET_REFINED,
    Derived.CLOCK_DRIFT_REFINED,
)
CLOCK_UNITS: tuple[str, str] = ("s", "s/s")
#: a residual beyond this many prior σ means align's stated clock accuracy was optimistic
CLOCK_RESIDUAL_WARN_SIGMA = 3.0
PPM = 1e-6


@dataclass(frozen=True, slots=True)
class ClockStates:
    """Which residual clock states a run carries and their priors.

    ``terms`` are 0 (offset) and/or 1 (drift), in state order; ``sigma0`` (len(terms),) the
    prior 1σ in SI (s, s/s), floored; ``stated`` (len(terms),) align's own 1σ before the
    floor; ``estimate`` align's (offset [s], drift [s/s]); ``t_mid_s`` t_mid in the run's
    seconds (since its first epoch).
    """

    terms: tuple[int, ...]
    sigma0: tuple[float, ...]
    estimate: tuple[float, float]
    t_mid_s: float
    stated: tuple[float, ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(CLOCK_STATE_NAMES[j] for j in self.terms)


def clock_states(
    pair: AlignedPair,
    t0_gps_ns: int,
    enabled: bool = True,
    options: SmootherOptions | None = None,
) -> tuple[ClockStates | None, list[EstimateWarning]]:
    """The residual clock states for ``pair`` (None: none), with any warning about them.

    ``t0_gps_ns``: GPS time of the run's first epoch; ``enabled=False`` leaves them out;
    ``options``: the prior floors (module docstring; defaults when None).
    """
    c = pair.clock
    if not enabled or not c.uncertain:
        return None, []
    opts = options or SmootherOptions()
    floors = (opts.clock_offset_sigma0_floor_s, opts.clock_drift_sigma0_floor_s_per_s)
    warnings: list[EstimateWarning] = []
    terms: list[int] = []
    sig: list[float] = []
    stated: list[float] = []
    for j, (s, what) in enumerate(
        ((c.sigma_offset_s, "offset"), (c.sigma_drift_ppm * PPM, "drift"))
    ):
        if math.isfinite(s) and s > 0.0:  # σ 0: held at a value the user gave
            terms.append(j)
            sig.append(max(float(s), floors[j]))
            stated.append(float(s))
        elif not math.isfinite(s):
            warnings.append(
                EstimateWarning(
                    EstimateWarningKind.ASSUMED,
                    f"align left the clock {what} undetermined (σ = {s}); the smoother takes "
                    f"align's value as exact and does not estimate a residual {what}",
                )
            )
    if not terms:
        return None, warnings
    t_mid_s = float(c.t_mid_gps_ns - t0_gps_ns) / 1e9
    est = (float(c.offset_s), float(c.drift_ppm) * PPM)
    return ClockStates(tuple(terms), tuple(sig), est, t_mid_s, tuple(stated)), warnings


def velocity_rate_mps2(t_s: np.ndarray, vel_ned_mps: np.ndarray) -> np.ndarray:
    """d/dt of the INS NED velocity at each epoch [m/s²], (n, 3): centred differences over the
    (possibly uneven) epochs, one-sided at the ends; zeros for fewer than 2 epochs."""
    if t_s.size < 2:
        return np.zeros_like(vel_ned_mps)
    out: np.ndarray = np.gradient(vel_ned_mps, t_s, axis=0)
    return out


def clock_rows(
    cs: ClockStates, t_s: np.ndarray, vel_ned_mps: np.ndarray, accel_ned_mps2: np.ndarray
) -> np.ndarray:
    """H columns of the clock states, (n, 6, len(terms)): rows dpos NED, dvel NED."""
    basis = np.stack([np.ones_like(t_s), t_s - cs.t_mid_s], -1)[:, cs.terms]  # (n, c)
    H = np.empty((t_s.size, 6, len(cs.terms)))
    H[:, 0:3] = vel_ned_mps[:, :, None] * basis[:, None, :]
    H[:, 3:6] = accel_ned_mps2[:, :, None] * basis[:, None, :]
    return H


def initial_covariance(
    P0: np.ndarray, cs: ClockStates, H0: np.ndarray, rows: list[int]
) -> np.ndarray:
    """P0 (k, k) with the clock states' prior and their correlation with the initial errors.

    The first epoch's differences set the initial position (and velocity) error state,
    x0 = z0, while z0 = x + H_c c + noise: the error is then x − x0 = −H_c c − noise, so its
    covariance gains H_c P_c H_cᵀ and it correlates −H_c P_c with the clock states c.
    ``H0`` (len(rows), c): the clock columns of those rows at the first epoch; ``rows``: the
    state indices they initialise (measurement row j initialises state j).
    """
    k0 = P0.shape[0] - len(cs.terms)
    P = P0.copy()
    Pc = np.diag(np.square(cs.sigma0))
    HP = H0 @ Pc
    r = np.asarray(rows)
    P[k0:, k0:] = Pc
    P[np.ix_(r, r)] += HP @ H0.T
    P[np.ix_(r, np.arange(k0, P.shape[0]))] = -HP
    P[np.ix_(np.arange(k0, P.shape[0]), r)] = -HP.T
    return P


def clock_sources(
    cs: ClockStates, x: np.ndarray, P: np.ndarray, first: int
) -> tuple[dict[str, SourceEstimate], dict[str, SourceEstimate], list[EstimateWarning]]:
    """Sources (the residuals), derived (align's estimate + residual) and warnings.

    ``x`` (k,), ``P`` (k, k): a smoothed state (the clock states are constants, so any epoch's);
    ``first``: index of the first clock state.
    """
    sources: dict[str, SourceEstimate] = {}
    derived: dict[str, SourceEstimate] = {}
    warnings: list[EstimateWarning] = []
    for q, (j, s0) in enumerate(zip(cs.terms, cs.sigma0, strict=True)):
        v, s = float(x[first + q]), math.sqrt(float(P[first + q, first + q]))
        name, unit = CLOCK_SOURCE_NAMES[j], CLOCK_UNITS[j]
        what = "offset at mid-flight" if j == 0 else "drift (rate difference)"
        sources[name] = SourceEstimate(
            name,
            v,
            s,
            unit,
            s / s0,
            f"residual clock {what} to add to align's estimate (prior σ {s0:.3g} {unit}: "
            "align's stated accuracy, or the floor when that is smaller)",
        )
        ref_name = CLOCK_REFINED_NAMES[j]
        base = cs.estimate[j]
        derived[ref_name] = SourceEstimate(
            ref_name,
            base + v,
            s,
            unit,
            s / s0,
            f"clock {what}, t_ref = t_ins + offset + drift·(t_ins − t_mid): align's "
            f"{base:.6g} {unit} plus the smoother's residual"
            + (f" ({(base + v) / PPM:.3f} ± {s / PPM:.3f} ppm)" if j == 1 else ""),
        )
        said = cs.stated[q] if cs.stated else s0
        # beyond align's stated σ and the smoother's own together: align was optimistic
        if abs(v) > CLOCK_RESIDUAL_WARN_SIGMA * math.hypot(said, s):
            warnings.append(
                EstimateWarning(
                    EstimateWarningKind.OTHER,
                    f"the smoother moved align's clock {what} by {v:+.3g} {unit}, "
                    f"{abs(v) / said:.1f}× align's stated σ ({said:.3g} {unit}): the clock "
                    "estimate was optimistic",
                )
            )
    return sources, derived, warnings
