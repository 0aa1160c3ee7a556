"""Sensitivity functions of the single-channel loop and the variance budget (MODEL.md §3–4).

``U_i(t)`` is the response of the state to a unit step of source i, computed exactly from the
block matrix exponential ``expm([[F, G], [0, 0]] t) = [[e^{Ft}, ∫₀ᵗ e^{Fs} ds G], [0, I]]``.
The budget σ²(t) = Σ U_i(t)² σ_i² (the paper's eq. (1)) ranks the sources by U_i·σ_i, which
is the only comparison that makes sense between sources of different units.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from estimate.errors import ModelError
from estimate.gains import check_gains
from estimate.loop import (
    DEFAULT_PARAMS,
    I_POS,
    I_TILT,
    I_VEL,
    OUTPUT_UNITS,
    OUTPUTS,
    SOURCE_UNITS,
    SOURCES,
    Gains,
    LoopParams,
    source_index,
    system_matrices,
)
from estimate.names import ModelSource

#: outputs the variance budget is kept for, with their state index
BUDGET_OUTPUTS: dict[str, int] = {"pos": I_POS, "tilt": I_TILT}


def _times(t_s: np.ndarray) -> np.ndarray:
    t = np.asarray(t_s, dtype=np.float64)
    if t.ndim != 1:
        raise ModelError(f"times must be a 1-D array of seconds, got shape {t.shape}")
    if not np.all(np.isfinite(t)) or np.any(t < 0.0):
        raise ModelError("times must be finite and ≥ 0 s")
    return t


def unit_responses(
    t_s: np.ndarray, gains: Gains, params: LoopParams = DEFAULT_PARAMS, alpha0_rad: float = 0.0
) -> np.ndarray:
    """All U_i(t): shape (n, 3, 6), state (δV, α, δS) × source (SOURCES order), per unit step."""
    t = _times(t_s)
    F, G = system_matrices(gains, params, alpha0_rad)
    M = np.zeros((9, 9))
    M[:3, :3] = F
    M[:3, 3:] = G
    if t.size == 0:
        return np.zeros((0, 3, 6))
    # balance first: g [m/s²] next to 1/R [1/m] makes M badly scaled, and expm of a badly
    # scaled matrix loses digits over long times; expm(M t) = S expm(B t) S⁻¹ exactly
    B, (scale, _perm) = scipy.linalg.matrix_balance(M, permute=False, separate=True)
    E = scipy.linalg.expm(t[:, None, None] * B[None, :, :])
    out: np.ndarray = scale[None, :3, None] * E[:, :3, 3:] / scale[None, None, 3:]
    return out


@dataclass(frozen=True, slots=True)
class StepResponse:
    """Response to a unit step of ``source`` (1 ``unit``) at t = 0, all (n,).

    ``vel_mps`` [m/s per unit], ``tilt_rad`` [rad per unit], ``pos_m`` [m per unit].
    """

    source: str
    unit: str
    t_s: np.ndarray
    vel_mps: np.ndarray
    tilt_rad: np.ndarray
    pos_m: np.ndarray

    def output(self, name: str) -> np.ndarray:
        """The response of output ``name`` ("vel", "tilt", "pos")."""
        if name == "vel":
            return self.vel_mps
        if name == "tilt":
            return self.tilt_rad
        if name == "pos":
            return self.pos_m
        raise ModelError(f"unknown output {name!r}; expected one of {', '.join(OUTPUTS)}")


def step_response(
    t_s: np.ndarray,
    source: str,
    gains: Gains,
    params: LoopParams = DEFAULT_PARAMS,
    alpha0_rad: float = 0.0,
) -> StepResponse:
    """U_source(t) for the loop with ``gains`` (exact, block matrix exponential)."""
    j = source_index(source)
    U = unit_responses(t_s, gains, params, alpha0_rad)
    return StepResponse(
        source=source,
        unit=SOURCE_UNITS[source],
        t_s=_times(t_s).copy(),
        vel_mps=U[:, I_VEL, j].copy(),
        tilt_rad=U[:, I_TILT, j].copy(),
        pos_m=U[:, I_POS, j].copy(),
    )


def steady_state(
    gains: Gains, params: LoopParams = DEFAULT_PARAMS, alpha0_rad: float = 0.0
) -> dict[str, dict[str, float]]:
    """Final values per unit step: output ("vel", "tilt", "pos") -> source -> sensitivity.

    x_ss = −F⁻¹ G (final-value theorem). Raises :class:`ModelError` when the loop is not
    asymptotically stable (no steady state exists), e.g. free inertial or K3 < 0.
    """
    check = check_gains(gains, params)
    if not check.stable:
        raise ModelError(
            "no steady state: the loop is not asymptotically stable (poles "
            + ", ".join(f"{p:.4g}" for p in check.poles)
            + ")"
        )
    F, G = system_matrices(gains, params, alpha0_rad)
    X = -np.linalg.solve(F, G)
    return {
        out: {src: float(X[i, j]) for j, src in enumerate(SOURCES)} for i, out in enumerate(OUTPUTS)
    }


@dataclass(frozen=True, slots=True)
class Contribution:
    """|U_i(t)|·σ_i of one source on one output ("pos" [m] or "tilt" [rad]), shape (n,)."""

    source: str
    output: str
    t_s: np.ndarray
    value: np.ndarray
    unit: str


@dataclass(frozen=True, slots=True)
class Budget:
    """The variance budget σ²(t) = Σ U_i(t)² σ_i² of position and tilt.

    ``total[output]`` (n,) is σ(t) [m or rad]; ``sigmas`` the 1σ of each source in SI units.
    """

    t_s: np.ndarray
    gains: Gains
    params: LoopParams
    alpha0_rad: float
    sigmas: Mapping[str, float]
    contributions: list[Contribution]
    total: dict[str, np.ndarray] = field(default_factory=dict)

    def contribution(self, source: str, output: str) -> Contribution:
        for c in self.contributions:
            if c.source == source and c.output == output:
                return c
        raise ModelError(f"no contribution of {source!r} to {output!r} in this budget")

    def ranking(self, output: str, at_t: float) -> list[tuple[str, float]]:
        """Sources by |U_i(at_t)|·σ_i on ``output``, largest first (exact at ``at_t`` [s])."""
        if output not in BUDGET_OUTPUTS:
            raise ModelError(f"unknown budget output {output!r}; expected 'pos' or 'tilt'")
        U = unit_responses(np.array([float(at_t)]), self.gains, self.params, self.alpha0_rad)
        i = BUDGET_OUTPUTS[output]
        rows = [
            (src, float(abs(U[0, i, source_index(src)]) * sig)) for src, sig in self.sigmas.items()
        ]
        return sorted(rows, key=lambda r: r[1], reverse=True)

    def ranking_rms(self, output: str) -> list[tuple[str, float]]:
        """Sources by the RMS of |U_i(t)|·σ_i over the budget's time grid, largest first."""
        rows = [
            (c.source, float(np.sqrt(np.mean(c.value**2))) if c.value.size else 0.0)
            for c in self.contributions
            if c.output == output
        ]
        if not rows and output not in BUDGET_OUTPUTS:
            raise ModelError(f"unknown budget output {output!r}; expected 'pos' or 'tilt'")
        return sorted(rows, key=lambda r: r[1], reverse=True)


def variance_budget(
    t_s: np.ndarray,
    gains: Gains,
    params: LoopParams,
    sigmas: Mapping[str, float],
    alpha0_rad: float = 0.0,
) -> Budget:
    """Contributions |U_i(t)|·σ_i and σ(t) for position and tilt.

    ``sigmas``: source -> 1σ in the source's SI unit (SOURCE_UNITS); sources not given do not
    contribute. Unknown names or negative/non-finite σ raise :class:`ModelError`.
    """
    for src, sig in sigmas.items():
        source_index(src)
        if not (np.isfinite(sig) and sig >= 0.0):
            raise ModelError(f"sigma of {src!r} must be finite and ≥ 0, got {sig!r}")
    t = _times(t_s)
    U = unit_responses(t, gains, params, alpha0_rad)
    contributions: list[Contribution] = []
    total: dict[str, np.ndarray] = {}
    for out, i in BUDGET_OUTPUTS.items():
        var = np.zeros(t.shape)
        for src, sig in sigmas.items():
            value = np.abs(U[:, i, source_index(src)]) * float(sig)
            var += value**2
            contributions.append(Contribution(src, out, t, value, OUTPUT_UNITS[out]))
        total[out] = np.sqrt(var)
    return Budget(
        t_s=t,
        gains=gains,
        params=params,
        alpha0_rad=alpha0_rad,
        sigmas=dict(sigmas),
        contributions=contributions,
        total=total,
    )


@dataclass(frozen=True, slots=True)
class ConclusionVerdict:
    """Whether the paper's conclusion "gyro drift dominates both position and tilt" holds.

    ``dominant_pos``/``dominant_tilt``: the top source by U_i·σ_i (at ``at_t`` [s], or by RMS
    over the budget's grid when ``at_t`` is None), with its share of the variance.
    """

    at_t_s: float | None
    dominant_pos: str
    dominant_tilt: str
    share_pos: float
    share_tilt: float
    holds_pos: bool
    holds_tilt: bool

    @property
    def holds(self) -> bool:
        return self.holds_pos and self.holds_tilt

    def text(self) -> str:
        when = "over the flight (RMS)" if self.at_t_s is None else f"at t = {self.at_t_s:.0f} s"
        verdict = "holds" if self.holds else "does NOT hold"
        return (
            f"paper's conclusion 'gyro drift dominates both' {verdict} {when}: position is "
            f"dominated by {self.dominant_pos} ({100 * self.share_pos:.0f} % of variance), tilt by "
            f"{self.dominant_tilt} ({100 * self.share_tilt:.0f} % of variance)"
        )


def paper_conclusion(budget: Budget, at_t: float | None = None) -> ConclusionVerdict:
    """Judge the paper's conclusion on ``budget`` (weighted by U_i·σ_i, MODEL.md §4)."""
    tops: dict[str, tuple[str, float]] = {}
    for out in BUDGET_OUTPUTS:
        rank = budget.ranking(out, at_t) if at_t is not None else budget.ranking_rms(out)
        if not rank:
            raise ModelError("the budget has no sources to rank")
        var = sum(v * v for _, v in rank)
        tops[out] = (rank[0][0], rank[0][1] ** 2 / var if var > 0 else 0.0)
    return ConclusionVerdict(
        at_t_s=at_t,
        dominant_pos=tops["pos"][0],
        dominant_tilt=tops["tilt"][0],
        share_pos=tops["pos"][1],
        share_tilt=tops["tilt"][1],
        holds_pos=tops["pos"][0] == ModelSource.GYRO_DRIFT,
        holds_tilt=tops["tilt"][0] == ModelSource.GYRO_DRIFT,
    )
