"""The INS's vertical channel for the ``3d`` model: given, or identified from the flight.

``SmootherOptions.vertical`` says what the INS does (docs/model.md, "The vertical channel"):

- ``"loop"``: a baro-inertial loop with the manufacturer's gains ``vertical_gains`` (k1 [1/s],
  k2 [1/s²], k3 [1/s³]; k3 = 0: second order), else the third-order loop of
  ``baro_time_constant_s``. No identification: one smoother run.
- ``"free"``: free inertial (short flights); ``"baro"``: a pure barometric height, the vertical
  errors decoupled from the inertial ones (accel_bias_z rests on the horizontal channels).
- ``"gnss_height"``: a loop closed on a GNSS height (its noise drives the loop); the gains as
  given, else identified.
- ``"identify"`` (default; with ``vertical_gains`` given it takes them, the cheap path): the loop
  is identified by maximum likelihood.

Identification. The innovation log-likelihood of the full 16-state model (every measured
component, no gate) is evaluated on the block-averaged problem of ``estimate.vertical_data``
(about 1500 epochs whatever the flight's length), for many candidate loops at once
(``estimate.kalman_stats.log_likelihood``). Candidates: free inertial; second order, parameters
θ = (ln ω0, ln ζ); third order, θ = (ln k1, ln k2, ln k3) (gains rather than poles: a triple
pole makes the pole parameters degenerate). A coarse grid of both orders gives the starting
points; a trust-region Newton iteration on a finite-difference quadratic fit (one batched pass
per step, both orders in lock-step) climbs to each order's maximum; the order is chosen by
BIC (ln L − ½·p·ln N). The gains' covariance is the inverse of −∂²ln L/∂θ² at the maximum
(the block-averaged likelihood keeps the slow loop's information, so it is not inflated by the
decimation). The loop counts as identified when that curvature is negative definite, the
maximum is inside the bounds and every relative 1σ is below ``vertical_identify_max_rel_sigma``;
otherwise the vertical is decoupled (``kind="decoupled"``, ``identifiable=False``): the vertical
data then cannot drive the tilt or the body biases, and accel_bias_z is reported as weakly
observable.

Gain uncertainty. Along each principal axis u of the θ covariance, the decimated smoother is
run at θ ± u; half the difference of the flight-mean sources is their sensitivity, and
Σ (Δ_u)² is added to each source's variance in :func:`inflate` (a linear propagation,
J Σ_θ Jᵀ, by central differences). ``VerticalModel.accel_bias_z_gain_sigma_mps2`` reports the
part of accel_bias_z's σ that comes from the gains.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from estimate.errors import EstimationError
from estimate.ins3d import Inputs3d
from estimate.ins3d_dynamics import aid_psd_m2_s, fixed_channel
from estimate.ins3d_model import (
    VerticalChannel,
    loop_gains,
    loop_poles,
    second_order_parameters,
)
from estimate.kalman_stats import log_likelihood
from estimate.names import Source, VerticalKind, VerticalMode, choices
from estimate.options import SmootherOptions
from estimate.parallel import split_map
from estimate.result import (
    EstimateWarning,
    EstimateWarningKind,
    VerticalModel,
)
from estimate.vertical_data import (
    SPREAD_NAMES,
    Decimated,
    candidate_transitions,
    decimate,
    flight_sources,
    gain_covariance,
)
from estimate.vertical_fit import MODEL_MARGIN, Track, optimise
from navbase.units import UG_TO_MPS2

KINDS: tuple[str, ...] = choices(VerticalMode)
#: the parameters' bounds [ln units]: order 2 (ω0 [rad/s], ζ), order 3 (k1, k2, k3)
BOUNDS: dict[int, np.ndarray] = {
    2: np.log([[5e-4, 0.5], [0.05, 5.0]]),
    3: np.log([[1e-3, 2.0], [1e-7, 0.3], [1e-11, 0.05]]),
}


@dataclass(frozen=True, slots=True)
class VerticalChoice:
    """The channel to run, its record for the Estimate, the σ each flight-mean source gains
    from the gains' uncertainty (name -> 1σ in SI, added in quadrature), and warnings."""

    channel: VerticalChannel
    record: VerticalModel
    gain_sigma: Mapping[str, float] = field(default_factory=dict)
    warnings: tuple[EstimateWarning, ...] = ()


def _describe_gains(ch: VerticalChannel) -> str:
    return f"k1 = {ch.k1_per_s:.4g} /s, k2 = {ch.k2_per_s2:.4g} /s², k3 = {ch.k3_per_s3:.4g} /s³"


def _fixed_record(
    kind: VerticalMode, ch: VerticalChannel, options: SmootherOptions
) -> VerticalModel:
    if kind == VerticalMode.FREE:
        return VerticalModel(VerticalKind.FREE, decided_by="config", order=0, description=(
            "free-inertial vertical channel (no height aiding), as configured"
        ))  # fmt: skip
    if kind == VerticalMode.BARO:
        return VerticalModel(
            VerticalKind.BARO, decided_by="config", identifiable=False, description=(
                "pure barometric height, as configured: the vertical errors are modelled apart "
                "from the inertial ones, so accel_bias_z rests on the horizontal channels only"
            ),
        )  # fmt: skip
    order = 3 if ch.integrator else (2 if any(ch.gains) else 0)
    w, z = second_order_parameters(ch.gains) if order == 2 else (math.nan, math.nan)
    given = options.vertical_gains is not None
    src = "as configured" if given else f"third order, τ = {options.baro_time_constant_s} s"
    aided = kind == VerticalMode.GNSS_HEIGHT
    rec_kind = (
        VerticalKind.GNSS_HEIGHT if aided else (VerticalKind.LOOP if order else VerticalKind.FREE)
    )
    aid = "GNSS-height" if aided else "baro-inertial"
    return VerticalModel(
        rec_kind, *ch.gains, decided_by="config", order=order, omega0_radps=w, zeta=z,
        description=f"{aid} loop {src}: {_describe_gains(ch)}",
    )  # fmt: skip


def resolve_vertical(inp: Inputs3d, options: SmootherOptions) -> VerticalChoice:
    """The vertical channel for ``inp`` as ``options`` ask (identifying it when they do)."""
    if options.vertical not in KINDS:
        raise EstimationError(f"unknown vertical model {options.vertical!r}; choose one of {KINDS}")
    kind = VerticalMode(options.vertical)
    if options.vertical_gains is not None and (
        len(options.vertical_gains) != 3
        or not all(math.isfinite(g) and g >= 0.0 for g in options.vertical_gains)
    ):
        raise EstimationError(
            f"vertical_gains must be three finite gains ≥ 0 (k1 [1/s], k2 [1/s²], k3 [1/s³]), "
            f"got {options.vertical_gains}"
        )
    given = options.vertical_gains is not None
    if kind in (VerticalMode.LOOP, VerticalMode.FREE, VerticalMode.BARO) or given:
        ch = fixed_channel(options, inp)  # identify / gnss_height with stated gains: no search
        return VerticalChoice(ch, _fixed_record(kind, ch, options))
    return identify(inp, options, aided=kind == VerticalMode.GNSS_HEIGHT)


# --- candidates ----------------------------------------------------------------------------


def _channel(order: int, theta: np.ndarray, psd: float) -> VerticalChannel:
    if order == 0:
        return VerticalChannel()
    if order == 2:
        w, z = math.exp(theta[0]), math.exp(theta[1])
        return VerticalChannel(2.0 * z * w, w * w, 0.0, aid_psd_m2_s=psd)
    k1, k2, k3 = (math.exp(float(t)) for t in theta)
    return VerticalChannel(k1, k2, k3, integrator=True, aid_psd_m2_s=psd)


def _grid(options: SmootherOptions) -> list[tuple[int, np.ndarray]]:
    pts: list[tuple[int, np.ndarray]] = [(0, np.zeros(0))]
    for w in np.geomspace(0.005, 0.08, 5):
        for z in (0.6, 1.0):
            pts.append((2, np.log([w, z])))
    poles = [(w, 1.0, r * w) for w in (0.005, 0.01, 0.02, 0.04) for r in (0.5, 1.0, 2.0)]
    if options.baro_time_constant_s is not None:
        inv_tau = 1.0 / options.baro_time_constant_s
        poles.append((inv_tau, 1.0, inv_tau))
    for w, z, p in poles:
        pts.append((3, np.log(loop_gains(w, z, p))))
    return pts


# --- identification ------------------------------------------------------------------------


@dataclass(frozen=True)
class _Model:
    """One candidate order at its maximum: ``score`` = ln L − BIC penalty; ``cov`` of θ."""

    name: str
    order: int
    score: float
    channel: VerticalChannel
    theta: np.ndarray
    cov: np.ndarray | None
    why_not: str  # "" when its gains are identified (or it has none)


def _judge(t: Track, psd: float, penalty: float, max_rel: float) -> _Model:
    negH = 0.5 * (-t.H - t.H.T)
    name, score = f"order {t.order}", t.L - penalty * t.theta.size
    ch = _channel(t.order, t.theta, psd)
    if not bool(np.all(np.linalg.eigvalsh(negH) > 0.0)):
        return _Model(name, t.order, score, ch, t.theta, None, "the likelihood has no maximum")
    cov = np.linalg.inv(negH)
    rel = float(np.sqrt(np.diag(cov)).max())
    why = (
        "the maximum is at a bound of the gains"
        if t.at_bound
        else f"largest relative 1σ of the gains {rel:.0%} > {max_rel:.0%}"
        if not rel <= max_rel
        else "its search was stopped"
        if t.dominated
        else ""
    )
    return _Model(name, t.order, score, ch, t.theta, cov, why)


def _gain_stats(order: int, theta: np.ndarray, cov: np.ndarray) -> dict[str, float]:
    """Gains, their 1σ, and (order 2) ω0/ζ with 1σ, from θ and its covariance."""
    if order == 2:
        w, z = math.exp(theta[0]), math.exp(theta[1])
        J = np.array([[1.0, 1.0], [2.0, 0.0]])  # ln k1 = ln 2 + ln ω0 + ln ζ, ln k2 = 2 ln ω0
        sig = np.append(np.sqrt(np.diag(J @ cov @ J.T)), 0.0)
        k = np.array([2.0 * z * w, w * w, 0.0])
        extra = {"omega0": w, "zeta": z, "sigma_omega0": w * math.sqrt(cov[0, 0])}
        extra["sigma_zeta"] = z * math.sqrt(cov[1, 1])
    else:
        k, sig = np.exp(theta), np.sqrt(np.diag(cov))
        extra = dict.fromkeys(("omega0", "zeta", "sigma_omega0", "sigma_zeta"), math.nan)
    out = {f"k{i + 1}": float(k[i]) for i in range(3)}
    out |= {f"sigma_k{i + 1}": float(k[i] * sig[i]) for i in range(3)}
    return out | extra


def _poles_text(ch: VerticalChannel) -> str:
    r = loop_poles(ch.gains, ch.integrator)
    return ", ".join(f"{x.real:.3g}{x.imag:+.3g}j" if abs(x.imag) > 1e-12 else f"{x.real:.3g}"
                     for x in r)  # fmt: skip


def identify(inp: Inputs3d, options: SmootherOptions, *, aided: bool = False) -> VerticalChoice:
    """Identify the vertical loop by maximum likelihood (see the module docstring).

    ``aided``: the loop is closed on the GNSS height (its noise, σ_D²·Δt of the reference,
    drives it). Returns the channel to run (decoupled when the flight cannot identify it) and
    the σ the gains' and the order's uncertainty add to each source.
    """
    psd = aid_psd_m2_s(inp) if aided else 0.0
    kind = VerticalKind.GNSS_HEIGHT if aided else VerticalKind.LOOP
    dec = decimate(inp, options)
    if dec.n_epochs < 20 or not np.isfinite(dec.z[:, [2, 5]]).any():
        return _unidentified(options, kind, "too few vertical measurements")
    penalty = 0.5 * math.log(max(dec.n_components, 2))

    def part(chans: Sequence[VerticalChannel]) -> np.ndarray:
        Phi, Qd = candidate_transitions(dec, options, chans)
        return log_likelihood(Phi, Qd, dec.x0, dec.P0, dec.z, dec.H, dec.R, options.kalman_engine)

    known: dict[tuple[int, bytes], float] = {}  # ln L of the candidates evaluated so far

    def evaluate(cands: Sequence[tuple[int, np.ndarray]]) -> np.ndarray:
        # a candidate met again (a track's start is its order's best grid point) is not run
        # again: its ln L is the same number. The others are independent: one part per
        # allowed core, in threads
        keys = [(o, np.asarray(th, np.float64).tobytes()) for o, th in cands]
        todo = {k: c for k, c in zip(keys, cands, strict=True) if k not in known}
        chans = [_channel(o, th, psd if o else 0.0) for o, th in todo.values()]
        if chans:
            known.update(zip(todo, (float(v) for v in split_map(part, chans)), strict=True))
        return np.array([known[k] for k in keys])

    grid = _grid(options)
    L_grid, tracks = optimise(evaluate, grid, BOUNDS, penalty)
    free_L = max(float(v) for (o, _), v in zip(grid, L_grid, strict=True) if o == 0)
    models = [_Model("free", 0, free_L, VerticalChannel(), np.zeros(0), np.zeros((0, 0)), "")]
    max_rel = options.vertical_identify_max_rel_sigma
    models += [_judge(t, psd, penalty, max_rel) for t in tracks]
    best = max(models, key=lambda mo: mo.score)
    rel_text = ", ".join(
        f"{mo.name} {'≤ ' if mo.why_not == 'its search was stopped' else ''}"
        f"{mo.score - best.score:+.1f}"
        for mo in models
    )
    if best.why_not:
        return _unidentified(options, kind, f"best fit {best.name}, but {best.why_not}; {rel_text}")
    extra = np.zeros((len(SPREAD_NAMES), len(SPREAD_NAMES)))
    if best.order and best.cov is not None:
        order = best.order
        extra += gain_covariance(
            dec, options, lambda th: _channel(order, th, psd), best.theta, best.cov
        )
    rivals = [mo for mo in models if mo is not best and mo.score > best.score - MODEL_MARGIN]
    if rivals:  # Bayesian model averaging with BIC weights, about the best model's estimate
        runs = split_map(
            lambda part: [flight_sources(dec, options, ch) for ch in part],
            [best.channel, *(mo.channel for mo in rivals)],
        )
        y_best, c_best = runs[0]
        w = np.exp([mo.score - best.score for mo in rivals])
        w /= 1.0 + w.sum()
        for wi, (y, c) in zip(w, runs[1:], strict=True):
            extra += wi * (np.outer(y - y_best, y - y_best) + c - c_best)
    lam, V = np.linalg.eigh(0.5 * (extra + extra.T))
    extra = (V * np.clip(lam, 0.0, None)) @ V.T  # the part that widens (PSD)
    gain_sigma = dict(zip(SPREAD_NAMES, np.sqrt(np.diag(extra)).tolist(), strict=True))
    scores = {mo.name: mo.score - best.score for mo in models}
    rec = _identified_record(kind, best, gain_sigma, scores, rel_text, dec)
    return VerticalChoice(best.channel, rec, gain_sigma)


def _identified_record(
    kind: VerticalKind,
    best: _Model,
    gain_sigma: Mapping[str, float],
    cands: dict[str, float],
    rel_text: str,
    dec: Decimated,
) -> VerticalModel:
    tail = (
        f"BIC ln L relative to the best: {rel_text}; {dec.n_epochs} epochs of {dec.block} "
        "averaged reference epochs"
    )
    if best.order == 0:
        return VerticalModel(
            VerticalKind.FREE, decided_by="identified", order=0, candidates=cands,
            description=f"free-inertial vertical identified by maximum likelihood ({tail})",
        )  # fmt: skip
    assert best.cov is not None
    st = _gain_stats(best.order, best.theta, best.cov)
    ch = best.channel
    what = (
        f"ω0 = {st['omega0']:.4g} ± {st['sigma_omega0']:.2g} rad/s, "
        f"ζ = {st['zeta']:.3g} ± {st['sigma_zeta']:.2g}"
        if best.order == 2
        else f"poles {_poles_text(ch)} /s"
    )
    aid = "GNSS-height" if kind == VerticalKind.GNSS_HEIGHT else "baro-inertial"
    bz = gain_sigma.get(Source.ACCEL_BIAS_Z, 0.0)
    return VerticalModel(
        kind, st["k1"], st["k2"], st["k3"], decided_by="identified",
        sigma_k1_per_s=st["sigma_k1"], sigma_k2_per_s2=st["sigma_k2"],
        sigma_k3_per_s3=st["sigma_k3"], identifiable=True,
        description=(
            f"{aid} loop of order {best.order} identified by maximum likelihood: {what} "
            f"({_describe_gains(ch)}); accel_bias_z's σ includes {bz / UG_TO_MPS2:.2g} µg from "
            f"the uncertainty of the loop ({tail})"
        ),
        order=best.order, omega0_radps=st["omega0"], zeta=st["zeta"],
        sigma_omega0_radps=st["sigma_omega0"], sigma_zeta=st["sigma_zeta"],
        accel_bias_z_gain_sigma_mps2=bz, candidates=cands,
    )  # fmt: skip


def _unidentified(options: SmootherOptions, kind: VerticalKind, why: str) -> VerticalChoice:
    ch = VerticalChannel(
        decoupled=True,
        decoupled_accel_noise_mps2_per_sqrt_hz=options.vertical_decoupled_accel_noise_mps2_per_sqrt_hz,
    )
    rec = VerticalModel(
        VerticalKind.DECOUPLED, decided_by="identified", identifiable=False,
        description=(
            f"the flight could not identify the INS's vertical {kind} ({why}); the vertical "
            "errors were modelled apart from the inertial ones, so the vertical data do not "
            "drive the tilt or the body biases and accel_bias_z rests on the horizontal channels"
        ),
    )  # fmt: skip
    warn = EstimateWarning(
        EstimateWarningKind.WEAK_OBSERVABILITY,
        f"vertical loop not identified ({why}): the vertical channel was decoupled and "
        "accel_bias_z is weakly observable",
    )
    return VerticalChoice(ch, rec, {}, (warn,))
