"""The fast paths of ``navcert plan``'s prediction give the σ of the reference paths.

- the no-data covariance propagation for ``radial_error_rate`` (compiled
  ``estimate.kalman_stats.propagate_covariance``) against the plain Python loop it replaced;
- the discretisation's compiled sparse series (``estimate.discretise_jit``) against the batched
  NumPy products;
- the smoother gains the compiled RTS pass keeps (``smoothed_mean``'s compiled cross terms)
  against the NumPy engine, which recomputes them: every predicted σ the same to 1e-9 relative.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from estimate.ins3d import build_setup, intervals, prepare_inputs
from estimate.ins3d_dynamics import add_vertical, base_system_matrices, fixed_channel, noise
from estimate.ins3d_model import BA, BG, discretise
from estimate.kalman import KalmanSetup
from estimate.kalman_stats import propagate_covariance
from estimate.options import SmootherOptions
from plan.decide import prior_position_cov
from plan.format import parse_plan
from plan.prediction import predict
from plan.trajectory import nominal_pair
from report.criteria import load_criteria

OPTIONS = SmootherOptions(vertical="loop")
PLAN = {
    "reference": {"rate_hz": 1},
    "leg": [
        {"type": "straight", "duration": "4 min"},
        {"type": "racetrack", "laps": 1, "leg": "3 min"},
        {"type": "climb", "altitude_change": "500 m", "duration": "2 min"},
    ],
}


def _setup() -> KalmanSetup:
    pair = nominal_pair(parse_plan(PLAN, "<test>"))
    inp = prepare_inputs(pair, OPTIONS, with_clock=False)
    return build_setup(inp, OPTIONS, fixed_channel(OPTIONS, inp))


def _loop(setup: KalmanSetup, P0: np.ndarray) -> np.ndarray:
    """The Python loop ``plan.decide.prior_position_cov`` used before (the reference)."""
    P = P0.copy()
    out = np.empty((setup.Phi.shape[0], 2, 2))
    out[0] = P[0:2, 0:2]
    for i in range(1, setup.Phi.shape[0]):
        P = setup.Phi[i] @ P @ setup.Phi[i].T + setup.Qd[i]
        out[i] = P[0:2, 0:2]
    return out


def test_prior_position_cov_equals_the_python_loop() -> None:
    setup = _setup()
    crit = load_criteria(None)
    fast = prior_position_cov(setup, OPTIONS, dict(crit.ins_sigmas_si))
    p0 = np.diag(setup.P0).copy()
    p0[BG] = crit.ins_sigmas_si["gyro_drift"] ** 2
    p0[BA] = crit.ins_sigmas_si["accel_bias"] ** 2
    ref = _loop(setup, np.diag(p0))
    assert fast.shape == ref.shape == (setup.Phi.shape[0], 2, 2)
    np.testing.assert_allclose(fast, ref, rtol=1e-9, atol=0.0)
    assert fast[-1, 0, 0] > 100.0 * fast[0, 0, 0]  # it does grow: a real propagation


def test_propagate_refuses_a_strided_block() -> None:
    setup = _setup()
    with pytest.raises(Exception, match="contiguous"):
        propagate_covariance(setup.Phi, setup.Qd, setup.P0, slice(0, 4, 2))


def test_compiled_discretisation_equals_numpy_series() -> None:
    pair = nominal_pair(parse_plan(PLAN, "<test>"))
    inp = prepare_inputs(pair, OPTIONS, with_clock=False)
    iv = intervals(inp)
    F = add_vertical(base_system_matrices(iv), fixed_channel(OPTIONS, inp), None)
    dt = iv.dt_s.copy()
    dt[::7] = 3.7  # some intervals long enough to be composed by squaring
    diag = noise(OPTIONS)
    full = diag + 1e-3 * np.sqrt(np.outer(np.diag(diag), np.diag(diag)))  # correlated noises
    mixed = np.broadcast_to(diag, (dt.size, *diag.shape)).copy()
    mixed[1::3] = full  # per epoch, some diagonal and some not (the series' two paths)
    scaled = diag[None] * np.linspace(0.5, 2, dt.size)[:, None, None]
    for Q in (diag, full, scaled, mixed):
        a = discretise(F, Q, dt, compiled=True)
        b = discretise(F, Q, dt, compiled=False)
        for x, y in zip(a, b, strict=True):
            scale = np.max(np.abs(y), axis=(1, 2))[:, None, None]
            assert np.max(np.abs(x - y) / scale) < 1e-13


def test_predicted_sigma_same_with_kept_gains_as_numpy_engine() -> None:
    crit = load_criteria(None)
    pair = nominal_pair(parse_plan(PLAN, "<test>"))
    fast = predict(pair, OPTIONS, crit, dict(crit.ins_sigmas_si), 0.9)
    ref = predict(
        pair, replace(OPTIONS, kalman_engine="numpy"), crit, dict(crit.ins_sigmas_si), 0.9
    )
    assert fast.estimate.sources.keys() == ref.estimate.sources.keys()
    for name, e in ref.estimates.items():
        assert fast.estimates[name].sigma == pytest.approx(e.sigma, rel=1e-9), name
    for a, b in zip(fast.criteria, ref.criteria, strict=True):
        if np.isfinite(b.sigma):
            assert a.sigma == pytest.approx(b.sigma, rel=1e-9), a.criterion
        assert a.decidable_probability == pytest.approx(b.decidable_probability, abs=1e-9)
    for key, s in ref.sigma_t.items():
        np.testing.assert_allclose(fast.sigma_t[key], s, rtol=1e-9, err_msg=key)


def test_lean_run_keeps_the_filtered_block_and_the_same_smoothed_covariance() -> None:
    from estimate.kalman import filter_smooth

    setup = _setup()
    full = filter_smooth(setup, keep_filtered=True)
    lean = filter_smooth(setup, keep_filtered=False, filtered_block=slice(6, 15))
    assert full.P_filt is not None and lean.P_filt is None and lean.P_filt_block is not None
    np.testing.assert_array_equal(lean.P_filt_block, full.P_filt[:, 6:15, 6:15])
    np.testing.assert_allclose(lean.P_smooth, full.P_smooth, rtol=1e-9, atol=1e-30)
    assert full.gain is not None and lean.gain is not None
    np.testing.assert_allclose(lean.gain, full.gain, rtol=1e-9, atol=1e-15)
