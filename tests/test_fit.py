"""The model-fit statistics (``estimate.fit``) on SYNTHETIC linear runs with known answers.

A three-state model (position p [m], velocity v [m/s], a hidden accelerometer-bias random walk
b [m/s²]: ṗ = v, v̇ = b + w_v, ḃ = w_b; p and v measured at 1 Hz) is discretised exactly
(Van Loan), a truth is drawn from the same Φ and Q_d, and the filter + smoother run on it.
Correctly specified, the variance factor lies in its χ² band and nothing is flagged; the
known departures (stated σ 2× too small, a ramp the random walk cannot follow, outliers,
a noisy stretch) give the factor, reasons and warnings the module docstring promises.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pytest
from scipy.stats import chi2

from estimate.channel_model import van_loan
from estimate.fit import (
    excursion,
    fit_warnings,
    judge_fit,
    lag_ladder,
    random_walk_states,
    window_index,
)
from estimate.kalman import KalmanRun, KalmanSetup, filter_smooth
from estimate.options import SmootherOptions
from estimate.result import EstimateWarningKind, ModelFit

N = 6_000  # epochs, 1 Hz: 100 min, 10 windows of 600 s
SIGMA_P_M = 0.5
SIGMA_V_MPS = 0.05
Q_V = 2e-3  # velocity random walk (m/s)/√s
Q_B = 1e-5  # bias random walk (m/s²)/√s
COMPONENTS = ("dpos_m", "dvel_mps")
STATES = ("p_m", "v_mps", "b_mps2")
OPTIONS = SmootherOptions()


@dataclass(frozen=True)
class Synthetic:
    setup: KalmanSetup
    run: KalmanRun
    t_s: np.ndarray


def model() -> tuple[np.ndarray, np.ndarray]:
    F = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    return van_loan(F, np.diag([0.0, Q_V**2, Q_B**2]), 1.0)


def synthetic(
    seed: int,
    *,
    stated_sigma_factor: float = 1.0,
    ramp_mps3: float = 0.0,
    noise_scale: np.ndarray | None = None,
    outliers: float = 0.0,
) -> Synthetic:
    """Truth from the model (plus ``ramp_mps3`` · t on b), measurements with true noise
    ``noise_scale`` (n,) × σ, ``outliers`` share of epochs with a 30σ position spike; the
    filter is told σ × ``stated_sigma_factor``."""
    rng = np.random.default_rng(seed)
    t = np.arange(N, dtype=np.float64)
    Phi1, Qd1 = model()
    P0 = np.diag([SIGMA_P_M**2, SIGMA_V_MPS**2, (1e-3) ** 2])
    L = np.linalg.cholesky(Qd1)
    w = rng.standard_normal((N, 3)) @ L.T
    x = np.empty((N, 3))
    x[0] = np.sqrt(np.diag(P0)) * rng.standard_normal(3)
    drive = np.array([0.0, 0.0, ramp_mps3])  # the ramp: b grows by r each 1 s step
    for i in range(1, N):  # the truth (test set-up, not the code under test)
        x[i] = Phi1 @ x[i - 1] + w[i] + drive
    sig = np.array([SIGMA_P_M, SIGMA_V_MPS])
    scale = np.ones(N) if noise_scale is None else noise_scale
    z = x[:, :2] + sig * scale[:, None] * rng.standard_normal((N, 2))
    spikes = rng.random(N) < outliers
    z[spikes, 0] += 30.0 * SIGMA_P_M
    H = np.zeros((N, 2, 3))
    H[:, 0, 0] = H[:, 1, 1] = 1.0
    R = np.broadcast_to((sig * stated_sigma_factor) ** 2, (N, 2)).copy()
    setup = KalmanSetup(
        STATES,
        np.zeros(3),
        P0,
        np.broadcast_to(Phi1, (N, 3, 3)).copy(),
        np.broadcast_to(Qd1, (N, 3, 3)).copy(),
        z,
        H,
        R,
        gate_sigma=5.0,
    )
    return Synthetic(setup, filter_smooth(setup), t)


def fit_of(s: Synthetic, options: SmootherOptions = OPTIONS) -> ModelFit:
    return judge_fit(s.run, s.setup, s.t_s, COMPONENTS, options)


def band(dof: float, p: float = 0.99) -> tuple[float, float]:
    """Two-sided ``p`` band of χ²(dof)/dof."""
    return chi2.ppf(0.5 * (1 - p), dof) / dof, chi2.ppf(0.5 * (1 + p), dof) / dof


@pytest.fixture(scope="module")
def correct() -> Synthetic:
    return synthetic(1)


def test_correct_model_factor_in_its_band_and_fits(correct: Synthetic) -> None:
    fit = fit_of(correct)
    used = correct.run.dof > 0
    lo, hi = band(float(correct.run.dof[used].sum()), 0.99)
    assert lo <= fit.variance_factor <= hi, (fit.variance_factor, lo, hi)
    n_acc = int(used.sum())
    for c in COMPONENTS:
        lo, hi = band(n_acc, 0.99)
        assert lo <= fit.by_component[c] <= hi, (c, fit.by_component[c])
    wf = np.asarray(fit.window_factors)
    assert wf.size == N // 600 and np.all(np.isfinite(wf))
    lo, hi = band(2 * 600, 0.999)  # 10 windows of 1200 components each
    assert np.all((wf > lo) & (wf < hi)), wf
    # the smoothed bias moves less than its random walk: well under √(2 ln n) ≈ 4.4
    assert set(fit.excursions) == {"b_mps2"}
    assert fit.excursions["b_mps2"] < math.sqrt(2 * math.log(N))
    assert fit.gated_fraction == 0.0
    assert fit.fits and not fit.reasons
    assert fit.sigma_scale == max(1.0, math.sqrt(fit.variance_factor))
    assert fit.tolerance == OPTIONS.fit_variance_factor_tolerance
    assert fit.thresholds["max_excursion_sigma"] == OPTIONS.fit_max_excursion_sigma
    assert fit.window_s == OPTIONS.fit_window_s
    assert not fit_warnings(fit)


def test_noise_stated_two_times_too_small_gives_factor_four() -> None:
    fit = fit_of(synthetic(2, stated_sigma_factor=0.5))
    # 4 less the gate's trim: the 5σ gate (2.5 true σ) rejects the tails, E[x²; |x| < 2.5] = 0.9
    assert 3.4 < fit.variance_factor < 4.0, fit.variance_factor
    assert all(3.3 < v < 4.1 for v in fit.by_component.values()), fit.by_component
    assert fit.sigma_scale == pytest.approx(math.sqrt(fit.variance_factor))
    assert not fit.fits
    assert any("variance factor (mean NIS / dof) is 3." in r for r in fit.reasons), fit.reasons
    kinds = [w.kind for w in fit_warnings(fit)]
    assert EstimateWarningKind.INCONSISTENT in kinds
    assert EstimateWarningKind.MODEL_MISMATCH in kinds
    # a uniformly wrong σ has no structure over time
    wf = np.asarray(fit.window_factors)
    assert wf.max() / wf.min() < OPTIONS.fit_max_window_ratio


def test_unmodelled_ramp_on_the_random_walk_is_a_large_excursion() -> None:
    # a ramp of 60 σ of the random walk over the flight: b(T) − b(0) = r·T = 60·q√T
    ramp = 60.0 * Q_B * math.sqrt(N) / N
    fit = fit_of(synthetic(3, ramp_mps3=ramp))
    exc = fit.excursions["b_mps2"]
    assert 40.0 < exc < 70.0, exc
    assert not fit.fits
    (reason,) = [r for r in fit.reasons if "b_mps2" in r]
    assert "σ of its own random walk" in reason and "µg" in reason
    mism = [w for w in fit_warnings(fit) if w.kind is EstimateWarningKind.MODEL_MISMATCH]
    assert any("b_mps2" in w.message for w in mism)
    # the states absorbed it: the innovations alone would not have said so
    assert fit.variance_factor < OPTIONS.fit_variance_factor_tolerance


def test_a_large_gated_share_does_not_fit_a_few_outliers_do() -> None:
    many = fit_of(synthetic(4, outliers=0.03))
    assert 0.01 < many.gated_fraction < 0.02, many.gated_fraction
    assert not many.fits
    assert any("innovation gate rejected" in r for r in many.reasons)
    few = fit_of(synthetic(4, outliers=0.002))
    assert 0.0 < few.gated_fraction < 0.002
    assert few.fits, few.reasons


def test_a_noisy_stretch_is_structure_even_when_the_mean_is_within_tolerance() -> None:
    scale = np.ones(N)
    scale[3000:3600] = math.sqrt(3.0)  # one window with 3× the noise variance
    fit = fit_of(synthetic(5, noise_scale=scale))
    wf = np.asarray(fit.window_factors)
    assert fit.variance_factor < fit.tolerance
    assert 2.4 < wf[5] < 3.4 and np.argmax(wf) == 5, wf
    assert not fit.fits
    assert any("changes over the flight" in r and "from 3000 s" in r for r in fit.reasons)
    (inc,) = [w for w in fit_warnings(fit) if w.kind is EstimateWarningKind.INCONSISTENT]
    assert "window from 3000 s" in inc.message


def test_excursion_of_a_ramp_is_exact() -> None:
    t = np.arange(1001, dtype=np.float64)
    q, r = 0.1, 0.02
    e = excursion(r * t, q**2 * t, t)
    assert e.sigma == pytest.approx(r * math.sqrt(1000.0) / q)  # the whole flight
    assert e.span_s == 1000.0 and e.t_start_s == 0.0 and e.change == pytest.approx(20.0)
    # a step of size s between two epochs: |s| / (q·√1)
    x = np.where(t >= 500, 0.3, 0.0)
    assert excursion(x, q**2 * t, t).sigma == pytest.approx(0.3 / q)


def test_lag_ladder_and_windows() -> None:
    lags = lag_ladder(1000)
    assert lags[0] == 1 and lags[-1] == 999 and np.all(np.diff(lags) > 0)
    assert lags.size < 2 * math.log2(1000) + 3
    t = np.arange(1001, dtype=np.float64)  # 1000 s: one full window and 400 s (kept)
    assert window_index(t, 600.0).max() == 1
    assert window_index(t[:801], 600.0).max() == 0  # 800 s: the 200 s rest joins
    assert window_index(t[:100], 600.0).max() == 0


def test_only_hidden_random_walks_are_tested(correct: Synthetic) -> None:
    assert set(random_walk_states(correct.setup)) == {2}
    # a measured random walk (its innovations test it) and a noise-free state are not
    H = correct.setup.H.copy()
    H[:, 0, 2] = 1e-3
    assert not random_walk_states(replace(correct.setup, H=H))
    Qd = correct.setup.Qd.copy()
    Qd[:, 2, 2] = 0.0
    assert 2 not in random_walk_states(replace(correct.setup, Qd=Qd))


def test_warnings_only_above_tolerance_or_with_structure() -> None:
    th = {"max_window_ratio": 2.0}
    quiet = ModelFit(1.04, 1.5, 1.02, window_s=600.0, window_factors=(1.03, 1.05), thresholds=th)
    assert not fit_warnings(quiet)
    high = replace(quiet, variance_factor=1.8, sigma_scale=math.sqrt(1.8))
    (w,) = fit_warnings(high)
    assert w.kind is EstimateWarningKind.INCONSISTENT and "1.8" in w.message and "1.34" in w.message
    local = replace(quiet, window_factors=(1.0, 1.7, 1.0))
    (w,) = fit_warnings(local)
    assert w.kind is EstimateWarningKind.INCONSISTENT and "window from 600 s" in w.message
    vertical = replace(quiet, by_component={"dpos_n_m": 1.02, "dpos_d_m": 2.76})
    (w,) = fit_warnings(vertical)
    assert w.kind is EstimateWarningKind.INCONSISTENT and "dpos_d_m 2.76" in w.message
    assert "dpos_n_m" not in w.message
    bad = replace(quiet, fits=False, reasons=("a", "b"))
    assert [w.kind for w in fit_warnings(bad)] == [EstimateWarningKind.MODEL_MISMATCH] * 2
