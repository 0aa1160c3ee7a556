"""Does the error model fit the flight? The statistics behind :class:`~estimate.result.ModelFit`.

The χ² band of the mean NIS narrows as 1/√(updates): with 10⁴–10⁵ updates it is ±1 %, so any
small unmodelled effect (integer quantisation of a logged field, a slightly optimistic
receiver) leaves it, and a warning on it means nothing. What matters for the verdicts is
*how far* the stated noise is off, *where*, and whether the states had to do something their
model forbids. From a :class:`~estimate.kalman.KalmanRun` and its setup (``n`` epochs, ``k``
states, ``m`` measured components):

- **variance factor** (a-posteriori variance factor, dimensionless): Σ NIS / Σ dof over the
  accepted updates, i.e. mean NIS / dof; 1 when the stated noise is right. The σ of every
  verdict is multiplied by ``sigma_scale`` = max(1, √factor) (never shrunk).
- **per component**: the mean over accepted updates of ν_j² / S_jj (innovation squared over its
  predicted variance), each 1 under the model.
- **per window**: the variance factor over consecutive windows of ``fit_window_s`` from the
  first epoch (a trailing piece shorter than half a window joins the last full window).
  Windows with fewer than :data:`MIN_WINDOW_SHARE` of the median window's components (gaps)
  are reported but not judged. *Structure*: the largest judged window factor over the
  smallest exceeds ``fit_max_window_ratio`` — a model that is wrong only in turns, climbs or
  one leg, which a single scale factor cannot repair.
- **gated fraction**: components rejected by the innovation gate / components available. The
  gate is for outliers (a 5σ gate rejects 6·10⁻⁷ of Gaussian data): when it rejects a large
  share, it is hiding a model that does not fit the flight.
- **state excursions**: for each hidden random-walk state j (detected from the setup: its row
  of Φ is the unit row at every epoch, it has process noise and no measurement sees it
  directly — the gyro and accelerometer biases), with smoothed estimate x̂_j,

      E_j = max over epoch pairs a < b with b − a ∈ Λ of |x̂_j(b) − x̂_j(a)| / √(S_j(a, b)),
      S_j(a, b) = Σ_{i=a+1..b} Q_d[i, j, j]   (the random walk's variance over (a, b])

  which for a constant intensity q is |x̂_j(t_b) − x̂_j(t_a)| / (q √(t_b − t_a)): the move
  of the smoothed state in σ of its own random walk. Λ is the geometric ladder of epoch lags
  round(√2^l) plus the whole flight, so the cost is O(n log n). Under a correctly specified
  model Var(x̂(b) − x̂(a)) ≤ Var(x(b) − x(a)) = Σ Q_d (law of total variance: the smoothed
  estimate moves less than the truth), so every term has σ ≤ 1 and the maximum over the
  flight stays below √(2 ln n) ≈ 4–5 for 10³–10⁵ epochs; a state that moves tens of σ is
  absorbing something the model does not contain (the issue's b_z: 280 µg, 46σ).

:func:`judge_fit` turns them into a :class:`ModelFit` (``fits`` and its reasons) with the
thresholds of :class:`~estimate.options.SmootherOptions` (``fit_*``);
:func:`fit_warnings` into the INCONSISTENT and MODEL_MISMATCH warnings. Nothing here is
sequential over epochs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from estimate.kalman import KalmanRun, KalmanSetup
from estimate.options import SmootherOptions
from estimate.result import EstimateWarning, EstimateWarningKind, ModelFit
from navbase.units import RAD_PER_S_TO_DEG_PER_H, UG_TO_MPS2

#: a window with fewer measurement components than this share of the median window's is too
#: thin (an outage) to be judged for structure; its factor is still reported
MIN_WINDOW_SHARE = 0.25
#: |Φ[i, j, :] − e_j| below this at every epoch makes state j a random walk (exact in both
#: models' discretisations; the margin allows for Van Loan round-off)
_UNIT_ROW_TOL = 1e-12


@dataclass(frozen=True, slots=True)
class Excursion:
    """The largest smoothed move of one random-walk state: ``sigma`` (in σ of its own random
    walk), ``change`` (x̂(b) − x̂(a), in the state's SI unit) over ``span_s`` seconds from
    ``t_start_s`` (seconds since the first epoch)."""

    sigma: float
    change: float
    span_s: float
    t_start_s: float


def variance_factor(run: KalmanRun) -> float:
    """Σ NIS / Σ dof over the accepted updates (NaN when there were none)."""
    used = run.dof > 0
    dof = int(run.dof[used].sum())
    return float(run.nis[used].sum() / dof) if dof else math.nan


def component_factors(run: KalmanRun, components: Sequence[str]) -> dict[str, float]:
    """Per measured component (``components`` (m,) names): mean of ν²/S over accepted updates
    (NaN when the component was never accepted)."""
    acc = np.isfinite(run.innov) & ~run.rejected
    r = np.where(acc, run.innov**2 / np.where(acc, run.innov_var, 1.0), 0.0)
    count = acc.sum(axis=0)
    mean = r.sum(axis=0) / np.maximum(count, 1)
    return {c: float(mean[j]) if count[j] else math.nan for j, c in enumerate(components)}


def window_index(t_s: np.ndarray, window_s: float) -> np.ndarray:
    """Window of each epoch (n,) int: consecutive ``window_s`` windows from ``t_s[0]`` [s]; a
    trailing piece shorter than half a window joins the last full window."""
    rel = t_s - t_s[0]
    span = float(rel[-1]) if rel.size else 0.0
    n_full = int(span // window_s)
    k: np.ndarray = np.floor(rel / window_s).astype(np.int64)
    if n_full >= 1 and span - n_full * window_s < 0.5 * window_s:
        k = np.minimum(k, n_full - 1)
    return k


def window_factors(run: KalmanRun, t_s: np.ndarray, window_s: float) -> np.ndarray:
    """Variance factor per window (w,); NaN where the window has fewer accepted components
    than :data:`MIN_WINDOW_SHARE` of the median window's (an outage: too thin to judge)."""
    k = window_index(t_s, window_s)
    used = run.dof > 0
    nw = int(k.max()) + 1 if k.size else 0
    nis = np.bincount(k[used], weights=run.nis[used], minlength=nw)
    dof = np.bincount(k[used], weights=run.dof[used].astype(np.float64), minlength=nw)
    thick = dof > 0
    if thick.any():
        thick &= dof >= MIN_WINDOW_SHARE * float(np.median(dof[thick]))
    out: np.ndarray = np.full(nw, np.nan)
    out[thick] = nis[thick] / dof[thick]
    return out


def window_extremes(window_factors: Sequence[float] | np.ndarray) -> tuple[int, int, float] | None:
    """(index of the largest, of the smallest, their ratio) of the finite window factors;
    None with fewer than two."""
    wf = np.asarray(window_factors, dtype=np.float64)
    fin = np.flatnonzero(np.isfinite(wf))
    if fin.size < 2:
        return None
    hi, lo = int(fin[np.argmax(wf[fin])]), int(fin[np.argmin(wf[fin])])
    return hi, lo, float(wf[hi] / wf[lo]) if wf[lo] > 0 else math.inf


def gated_counts(run: KalmanRun) -> tuple[int, int]:
    """(components rejected by the gate, components available) over the run."""
    rejected = run.n_rejected
    return rejected, rejected + int(run.dof.sum())


def transition_summary(Phi: np.ndarray, Qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Of transitions ``Phi``/``Qd`` (c, k, k): the diagonal of Q_d (c, k), and which rows of Φ
    are the unit row at every one of them (k,) bool (to ``_UNIT_ROW_TOL``)."""
    c, k, _ = Phi.shape
    qd = np.einsum("ckk->ck", Qd).copy()
    if not c:
        return qd, np.ones(k, dtype=bool)
    # max_c |Φ_c − I| = max(max_c Φ_c − I, I − min_c Φ_c), to the bit (rounding of x − e is
    # monotonic in x): two reductions over the epochs instead of two (c, k, k) temporaries,
    # ~13x faster (a 4096-epoch chunk of the streamed run: 9.6 -> 0.7 ms)
    flat = Phi.reshape(c, k * k)
    eye = np.eye(k)
    above = flat.max(axis=0).reshape(k, k) - eye
    below = eye - flat.min(axis=0).reshape(k, k)
    return qd, np.maximum(above, below).max(axis=1) <= _UNIT_ROW_TOL


def random_walk_states(setup: KalmanSetup, run: KalmanRun | None = None) -> dict[int, np.ndarray]:
    """State index -> cumulative process variance (n,) (0 at epoch 0) of every hidden
    random-walk state: Φ's row is the unit row at every epoch, Q_d adds variance, and no
    measurement sees the state directly (H's column is 0: the innovations already test the
    measured ones). A streamed ``run`` carries what this needs of its transitions."""
    n, k = setup.z.shape[0], len(setup.state_names)
    if run is not None and run.transition_summary is not None:
        qd, unit = run.transition_summary
    else:
        qd, unit = transition_summary(setup.Phi[1:], setup.Qd[1:])
    out: dict[int, np.ndarray] = {}
    seen = np.any(setup.H != 0.0, axis=(0, 1))
    for j in range(k):
        q = qd[:, j]
        if n < 2 or seen[j] or not np.any(q > 0.0) or not unit[j]:
            continue
        out[j] = np.concatenate(([0.0], np.cumsum(np.clip(q, 0.0, None))))
    return out


def lag_ladder(n: int) -> np.ndarray:
    """Epoch lags of the excursion test: round(√2^l) < n, and n − 1 (the whole flight)."""
    if n < 2:
        return np.zeros(0, dtype=np.int64)
    top = math.ceil(2.0 * math.log2(n)) + 1
    lags = np.unique(np.round(np.sqrt(2.0) ** np.arange(top + 1)).astype(np.int64))
    return np.unique(np.append(lags[(lags >= 1) & (lags < n)], n - 1))


def excursion(x: np.ndarray, cum_var: np.ndarray, t_s: np.ndarray) -> Excursion:
    """The largest |x̂(b) − x̂(a)| / √(Σ Q_d) over the lag ladder (see the module docstring).

    ``x`` (n,) smoothed state, ``cum_var`` (n,) its cumulative process variance, ``t_s`` (n,).
    """
    best = Excursion(0.0, 0.0, 0.0, 0.0)
    for lag in lag_ladder(x.size).tolist():  # O(log n) lags, each vectorised over epochs
        dx = x[lag:] - x[:-lag]
        dv = cum_var[lag:] - cum_var[:-lag]
        with np.errstate(invalid="ignore", divide="ignore"):
            z = np.where(dv > 0.0, np.abs(dx) / np.sqrt(np.where(dv > 0.0, dv, 1.0)), 0.0)
        a = int(np.argmax(z))
        if z[a] > best.sigma:
            best = Excursion(float(z[a]), float(dx[a]), float(t_s[a + lag] - t_s[a]), float(t_s[a]))
    return best


def excursions(setup: KalmanSetup, run: KalmanRun, t_s: np.ndarray) -> dict[str, Excursion]:
    """State name -> its :class:`Excursion`, for every random-walk state of ``setup``."""
    return {
        run.state_names[j]: excursion(run.x_smooth[:, j], cum, t_s)
        for j, cum in random_walk_states(setup, run).items()
    }


def _amount(name: str, value: float) -> str:
    """A state change in the unit a flight-test engineer reads (µg, °/h), else SI."""
    if name.endswith("_mps2"):
        return f"{value / UG_TO_MPS2:+.3g} µg"
    if name.endswith("_radps"):
        return f"{value * RAD_PER_S_TO_DEG_PER_H:+.3g} °/h"
    return f"{value:+.3g}"


def judge_fit(
    run: KalmanRun,
    setup: KalmanSetup,
    t_s: np.ndarray,
    components: Sequence[str],
    options: SmootherOptions,
) -> ModelFit:
    """Every fit statistic of one run and the judgement ``fits`` with plain-sentence reasons.

    ``t_s`` (n,) epoch times [s]; ``components`` (m,) the measured components' names. The model
    does not fit when the variance factor (overall, of a component or of a window) exceeds
    ``fit_max_variance_factor``, the largest window factor over the smallest exceeds
    ``fit_max_window_ratio``, the gate rejected more than ``fit_max_gated_fraction`` of the
    components, or a random-walk state moved more than ``fit_max_excursion_sigma``.
    """
    o = options
    cap = o.fit_max_variance_factor
    factor = variance_factor(run)
    by_comp = component_factors(run, components)
    wf = window_factors(run, t_s, o.fit_window_s)
    n_gated, n_avail = gated_counts(run)
    gated = n_gated / n_avail if n_avail else 0.0
    exc = excursions(setup, run, t_s)
    reasons: list[str] = []
    if factor > cap:
        reasons.append(
            f"the variance factor (mean NIS / dof) is {factor:.2f}, above {cap:g}: the "
            f"innovations are {math.sqrt(factor):.2f}× larger than the model and the stated "
            "accuracies allow"
        )
    bad_c = {c: v for c, v in by_comp.items() if v > cap}
    if bad_c and not factor > cap:
        listed = ", ".join(f"{c} {v:.2f}" for c, v in bad_c.items())
        reasons.append(
            f"the variance factor of {listed} is above {cap:g}: the model does not explain "
            "these components"
        )
    ext = window_extremes(wf)
    if ext is not None:
        hi, lo, ratio = ext
        if ratio > o.fit_max_window_ratio:
            reasons.append(
                f"the variance factor changes over the flight: {wf[hi]:.2f} in the "
                f"{o.fit_window_s:g} s window from {hi * o.fit_window_s:.0f} s, {wf[lo]:.2f} in "
                f"the one from {lo * o.fit_window_s:.0f} s (ratio {ratio:.2f} > "
                f"{o.fit_max_window_ratio:g}): the model fits some parts of the flight and not "
                "others"
            )
        elif wf[hi] > cap and not factor > cap:
            reasons.append(
                f"the variance factor is {wf[hi]:.2f} in the {o.fit_window_s:g} s window from "
                f"{hi * o.fit_window_s:.0f} s, above {cap:g}"
            )
    if gated > o.fit_max_gated_fraction:
        reasons.append(
            f"the {setup.gate_sigma:g}σ innovation gate rejected {n_gated} of {n_avail} "
            f"measurement components ({gated:.1%}, more than {o.fit_max_gated_fraction:.1%}); "
            "the gate is for outliers, and data it rejects this often are data the model "
            "cannot explain"
        )
    for name, e in exc.items():
        if e.sigma > o.fit_max_excursion_sigma:
            reasons.append(
                f"the smoothed {name} moves {_amount(name, e.change)} in {e.span_s:.0f} s (from "
                f"{e.t_start_s:.0f} s), {e.sigma:.1f}σ of its own random walk (limit "
                f"{o.fit_max_excursion_sigma:g}σ): it absorbs an error the model does not contain"
            )
    return ModelFit(
        variance_factor=factor,
        tolerance=o.fit_variance_factor_tolerance,
        sigma_scale=max(1.0, math.sqrt(factor)) if math.isfinite(factor) else 1.0,
        by_component=by_comp,
        window_s=o.fit_window_s,
        window_factors=tuple(float(v) for v in wf),
        gated_fraction=gated,
        excursions={name: e.sigma for name, e in exc.items()},
        fits=not reasons,
        reasons=tuple(reasons),
        thresholds=fit_thresholds(o),
    )


def fit_thresholds(options: SmootherOptions) -> dict[str, float]:
    """The thresholds the judgement used, by name (recorded in :attr:`ModelFit.thresholds`)."""
    o = options
    return {
        "variance_factor_tolerance": o.fit_variance_factor_tolerance,
        "max_variance_factor": o.fit_max_variance_factor,
        "window_s": o.fit_window_s,
        "max_window_ratio": o.fit_max_window_ratio,
        "max_gated_fraction": o.fit_max_gated_fraction,
        "max_excursion_sigma": o.fit_max_excursion_sigma,
    }


def fit_warnings(fit: ModelFit) -> list[EstimateWarning]:
    """The warnings a :class:`ModelFit` calls for.

    INCONSISTENT only when the variance factor (overall or of a component) exceeds its
    tolerance or the window factors show structure (a window above the tolerance, or the
    largest/smallest window factor above ``max_window_ratio``): not for the χ² band of the
    mean NIS, which 10⁴ updates narrow to ±1 %. MODEL_MISMATCH once per reason the model does
    not fit.
    """
    out: list[EstimateWarning] = []
    f, tol = fit.variance_factor, fit.tolerance
    parts: list[str] = []
    if f > tol:
        parts.append(
            f"the variance factor (mean NIS / dof) is {f:.3g}, above its tolerance {tol:g}"
        )
    high = {c: v for c, v in fit.by_component.items() if v > tol}
    if high:
        listed = ", ".join(f"{c} {v:.3g}" for c, v in high.items())
        parts.append(f"per component {listed} (tolerance {tol:g})")
    ext = window_extremes(fit.window_factors)
    if ext is not None:
        hi, lo, ratio = ext
        w_hi, w_lo = fit.window_factors[hi], fit.window_factors[lo]
        if w_hi > tol and not f > tol:
            parts.append(
                f"the {fit.window_s:g} s window from {hi * fit.window_s:.0f} s reaches "
                f"{w_hi:.3g}, above the tolerance {tol:g}"
            )
        if ratio > fit.thresholds.get("max_window_ratio", math.inf):
            parts.append(f"the window factors range from {w_lo:.3g} to {w_hi:.3g}")
    if parts:
        out.append(
            EstimateWarning(
                EstimateWarningKind.INCONSISTENT,
                "; ".join(parts) + ": the stated accuracies are optimistic or the model misses "
                f"something; the σ are multiplied by {fit.sigma_scale:.3g} (√factor, never < 1)",
            )
        )
    out += [
        EstimateWarning(
            EstimateWarningKind.MODEL_MISMATCH,
            f"the error model does not fit this flight, so no verdict can rest on it: {reason}",
        )
        for reason in fit.reasons
    ]
    return out
