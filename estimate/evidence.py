"""Evidence that a smoother's answer can be trusted: NIS consistency, forward/backward separation,
observability, correlations. Shared by the ``3d`` and ``channel`` models.

All functions take a :class:`~estimate.kalman.KalmanRun` (or plain arrays) and return plain
floats/mappings or the :class:`~estimate.result.Consistency` record; nothing here is sequential.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd
from scipy.special import chdtri  # (not scipy.stats: ~0.7 s of imports per process)

from estimate.kalman import KalmanRun
from estimate.result import Consistency


def chi2_band_of_mean(dof_total: int, n_terms: int, p: float = 0.95) -> tuple[float, float]:
    """Two-sided ``p`` band of the mean of ``n_terms`` independent chi-square terms.

    The terms sum to χ²(``dof_total``); the band of their mean is the sum's band / ``n_terms``.
    Returns (NaN, NaN) when there is nothing to test.
    """
    if n_terms < 1 or dof_total < 1:
        return (math.nan, math.nan)
    # the χ² quantile at q is the inverse survival function at 1 − q
    lo = float(chdtri(dof_total, 0.5 * (1.0 + p))) / n_terms
    hi = float(chdtri(dof_total, 0.5 * (1.0 - p))) / n_terms
    return lo, hi


def consistency(run: KalmanRun, gate_sigma: float, p: float = 0.95) -> Consistency:
    """Mean NIS over the updates with its ``p`` chi-square band and a verdict.

    ``dof`` is the most common number of components per update. The verdict is ``consistent``
    inside the band, ``optimistic`` above it (stated σ too small), ``pessimistic`` below it.
    """
    used = run.dof > 0
    n_updates = int(used.sum())
    dof_total = int(run.dof[used].sum())
    if n_updates == 0:
        nan = math.nan
        return Consistency(nan, 0, 0, nan, nan, "no updates", run.n_rejected, gate_sigma)
    nis_mean = float(run.nis[used].mean())
    lo, hi = chi2_band_of_mean(dof_total, n_updates, p)
    verdict = "consistent"
    if nis_mean > hi:
        verdict = "optimistic"
    elif nis_mean < lo:
        verdict = "pessimistic"
    dof_mode = int(np.bincount(run.dof[used]).argmax())
    return Consistency(
        nis_mean=nis_mean,
        dof=dof_mode,
        n_updates=n_updates,
        lower=lo,
        upper=hi,
        verdict=verdict,
        outliers_rejected=run.n_rejected,
        gate_sigma=gate_sigma,
    )


def separation(run: KalmanRun, columns: Mapping[str, int]) -> dict[str, float]:
    """Per state: max over the flight of |forward − smoothed| / smoothed σ (dimensionless).

    ``columns`` maps the reported name to the state index.
    """
    out: dict[str, float] = {}
    for name, j in columns.items():
        sig = np.sqrt(run.P_smooth[:, j, j])
        out[name] = float(np.max(np.abs(run.x_filt[:, j] - run.x_smooth[:, j]) / sig))
    return out


def correlation(P: np.ndarray, a: int, b: int) -> float:
    """Correlation coefficient of components ``a`` and ``b`` of one covariance matrix (k, k)."""
    return float(P[a, b] / math.sqrt(P[a, a] * P[b, b]))


def innovations_frame(
    t_gps_s: np.ndarray, run: KalmanRun, components: Sequence[str]
) -> pd.DataFrame:
    """``t_gps_s`` and per component ``innov_<c>`` (units of c) and ``nu_<c>`` (innovation / σ).

    Rejected components keep their innovation; missing ones are NaN.
    """
    data: dict[str, np.ndarray] = {"t_gps_s": t_gps_s}
    nu = run.innov / np.sqrt(run.innov_var)
    for j, c in enumerate(components):
        data[f"innov_{c}"] = run.innov[:, j]
        data[f"nu_{c}"] = nu[:, j]
    return pd.DataFrame(data)


def smoothed_residual_rms(
    z: np.ndarray, H: np.ndarray, x_smooth: np.ndarray, groups: Mapping[str, Sequence[int]]
) -> dict[str, float]:
    """RMS over epochs of the norm of z − H x̂ (smoothed) per group of components.

    ``z`` (n, m) with NaN missing, ``H`` (n, m, k), ``x_smooth`` (n, k); ``groups`` maps a name
    with its unit (``"pos_m"``) to component indices. Epochs missing any component of a group
    are left out of that group.
    """
    res = z - np.einsum("nmk,nk->nm", H, x_smooth)
    out: dict[str, float] = {}
    for name, idx in groups.items():
        r = res[:, list(idx)]
        ok = np.all(np.isfinite(r), axis=1)
        out[name] = float(np.sqrt(np.mean(np.sum(r[ok] ** 2, axis=1)))) if ok.any() else math.nan
    return out
