"""The vertical channel of the 3-D model (``estimate.ins3d_model`` / ``estimate.vertical``):
gains and poles, the batched likelihood against a plain implementation, the block-averaged
problem, option checks, and identification on linear pairs that the estimator's own model
generated with a known loop (exact model: what is left is statistics). Simulator flights are in
``tests/test_vertical_sim.py``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from estimate import EstimationError, SmootherOptions, estimate_3d
from estimate.ins3d import build_setup, prepare_inputs
from estimate.ins3d_dynamics import fixed_channel
from estimate.ins3d_model import (
    BARO,
    N_STATES,
    VerticalChannel,
    add_vertical,
    loop_gains,
    loop_poles,
    second_order_parameters,
    vertical_noise_density,
)
from estimate.ins3d_synth import linear_pair
from estimate.kalman_stats import log_likelihood
from estimate.vertical import identify, resolve_vertical
from estimate.vertical_data import block_size, decimate
from estimate.vertical_fit import quadratic, tr_step
from navbase.units import UG_TO_MPS2


def test_gains_and_poles_of_the_loop_families() -> None:
    tau = 80.0
    ch = VerticalChannel.third_order(tau)
    assert ch.gains == pytest.approx((3 / tau, 3 / tau**2, 1 / tau**3))
    assert ch.integrator
    np.testing.assert_allclose(loop_poles(ch.gains, True), -1.0 / tau, atol=1e-4 / tau)
    w, z = 0.02, 0.707
    ch2 = VerticalChannel.second_order(w, z)
    assert ch2.gains == pytest.approx((2 * z * w, w * w, 0.0)) and not ch2.integrator
    p = np.sort_complex(loop_poles(ch2.gains, False))
    np.testing.assert_allclose(p, w * (-z + np.array([-1j, 1j]) * math.sqrt(1 - z * z)))
    assert second_order_parameters(ch2.gains) == pytest.approx((w, z))
    # (s + p)(s² + 2ζω0 s + ω0²): p = 0 is the second-order loop, ζ = 1 and p = ω0 the triple pole
    assert loop_gains(w, z, 0.0) == pytest.approx(ch2.gains)
    assert loop_gains(1 / tau, 1.0, 1 / tau) == pytest.approx(ch.gains)
    assert VerticalChannel().is_free() and not ch2.is_free()
    assert VerticalChannel.third_order(None).is_free()


def test_vertical_terms_of_F_and_Q() -> None:
    """Signs: δṙ_D −= k1 δr_D, δv̇_D += −k2 δr_D + a, ȧ = −k3 δr_D; the integrator only in 3rd
    order; GNSS-height noise enters through (k1, k2, k3); decoupled: nothing reaches δv_D."""
    F0 = np.zeros((2, N_STATES, N_STATES))
    F0[:, 5, 12:15] = 0.3  # stands for C_nb's third row driving δv_D
    F0[:, 2, 5] = 1.0
    k1, k2, k3 = 0.03, 3e-4, 1e-6
    F = add_vertical(F0.copy(), VerticalChannel(k1, k2, k3, integrator=True))
    assert F[0, 2, 2] == -k1 and F[0, 5, 2] == -k2 and F[0, 5, BARO] == 1.0
    assert F[0, BARO, 2] == -k3
    F2 = add_vertical(F0.copy(), VerticalChannel(k1, k2, 0.0))
    assert F2[0, 5, BARO] == 0.0 and F2[0, BARO, 2] == 0.0
    half = add_vertical(F0.copy(), VerticalChannel(k1, k2, 0.0), np.array([0.5, 0.0]))
    assert half[0, 2, 2] == -0.5 * k1 and half[1, 2, 2] == 0.0
    dec = add_vertical(F0.copy(), VerticalChannel(decoupled=True))
    assert not dec[:, 5].any() and dec[0, 2, 5] == 1.0
    q = vertical_noise_density(VerticalChannel(k1, k2, k3, integrator=True, aid_psd_m2_s=0.1))
    g = np.zeros(N_STATES)
    g[[2, 5, BARO]] = (k1, k2, k3)
    np.testing.assert_allclose(q, 0.1 * np.outer(g, g))
    qd = vertical_noise_density(
        VerticalChannel(decoupled=True, decoupled_accel_noise_mps2_per_sqrt_hz=1e-3)
    )
    assert qd[5, 5] == pytest.approx(1e-6) and np.count_nonzero(qd) == 1


def _plain_log_likelihood(
    Phi: np.ndarray, Qd: np.ndarray, x0: np.ndarray, P0: np.ndarray, z: np.ndarray,
    H: np.ndarray, R: np.ndarray,
) -> float:  # fmt: skip
    """The textbook filter, one model, the simple covariance update."""
    x, P, ll = x0.copy(), P0.copy(), 0.0
    for i in range(z.shape[0]):
        if i:
            x, P = Phi[i] @ x, Phi[i] @ P @ Phi[i].T + Qd[i]
        ok = np.isfinite(z[i])
        if not ok.any():
            continue
        Hi = H[i, ok]
        S = Hi @ P @ Hi.T + np.diag(R[i, ok])
        nu = z[i, ok] - Hi @ x
        ll -= 0.5 * (nu @ np.linalg.solve(S, nu) + np.linalg.slogdet(2 * np.pi * S)[1])
        K = P @ Hi.T @ np.linalg.inv(S)
        x, P = x + K @ nu, P - K @ S @ K.T
    return ll


@pytest.mark.parametrize("engine", ["compiled", "numpy"])
def test_batched_log_likelihood_equals_the_plain_filter(engine: str) -> None:
    rng = np.random.default_rng(3)
    n, k, m = 60, 4, 2
    H = np.broadcast_to(np.eye(m, k), (n, m, k)).copy()
    z = rng.normal(size=(n, m))
    z[7, 1] = np.nan
    z[20] = np.nan
    R = np.full((n, m), 0.3)
    x0, P0 = np.zeros(k), np.eye(k)
    Phis, Qds = [], []
    for a in (0.01, 0.05, 0.2):
        Phi = np.broadcast_to(np.eye(k) + a * np.eye(k, k, 1), (n, k, k)).copy()
        Phis.append(Phi)
        Qds.append(np.broadcast_to(a * np.eye(k), (n, k, k)).copy())
    ll = log_likelihood(np.stack(Phis), np.stack(Qds), x0, P0, z, H, R, engine)
    want = [_plain_log_likelihood(P, Q, x0, P0, z, H, R) for P, Q in zip(Phis, Qds, strict=True)]
    np.testing.assert_allclose(ll, want, rtol=1e-10)


def test_compiled_log_likelihood_equals_the_numpy_one_on_a_16_state_flight() -> None:
    """The identification's own problem (the decimated 3-D model of a simulated flight, every
    candidate of the first grid): the compiled kernel gives the NumPy reference's values to
    rounding, and the same refusal when an innovation covariance is not positive definite."""
    from estimate.vertical import _channel, _grid
    from estimate.vertical_data import candidate_transitions

    opts = SmootherOptions(vertical_identify_epochs=150)
    dec = decimate(prepare_inputs(_second_order_pair(0.02, 0.7, 4, 20.0), opts), opts)  # type: ignore[arg-type]
    chans = [_channel(o, th, 0.0) for o, th in _grid(opts)]
    Phi, Qd = candidate_transitions(dec, opts, chans)
    args = (Phi, Qd, dec.x0, dec.P0, dec.z, dec.H, dec.R)
    fast, ref = log_likelihood(*args, "compiled"), log_likelihood(*args, "numpy")
    np.testing.assert_allclose(fast, ref, rtol=1e-9)
    bad_R = -np.abs(dec.R) * 1e6
    for engine in ("compiled", "numpy"):
        with pytest.raises(EstimationError, match="lost positive definiteness"):
            log_likelihood(Phi[:2], Qd[:2], dec.x0, dec.P0, dec.z, dec.H, bad_R, engine)


def test_trust_region_step_and_quadratic_fit() -> None:
    H = np.array([[-4.0, 1.0], [1.0, -2.0]])
    g = np.array([1.0, -0.5])
    f = lambda t: float(g @ t + 0.5 * t @ H @ t)  # noqa: E731
    h = 0.05
    pts = [np.zeros(2), [h, 0], [-h, 0], [0, h], [0, -h], [h, h]]
    _, g_fit, H_fit = quadratic(np.array([f(np.asarray(p)) for p in pts]), 2, np.full(2, h))
    np.testing.assert_allclose(g_fit, g, atol=1e-12)
    np.testing.assert_allclose(H_fit, H, atol=1e-9)
    s = tr_step(g, H, 10.0)
    np.testing.assert_allclose(s, -np.linalg.solve(H, g))
    short = tr_step(g, H, 0.05)
    assert np.linalg.norm(short) == pytest.approx(0.05, rel=1e-6)
    assert f(short) > 0.0
    up = tr_step(np.array([0.0, 1.0]), np.diag([-1.0, 1.0]), 0.3)  # indefinite: climbs anyway
    assert np.linalg.norm(up) == pytest.approx(0.3, rel=1e-6) and up[1] > 0.0


def _second_order_pair(w: float, z: float, seed: int, minutes: float = 30.0) -> object:
    gen = SmootherOptions(vertical="loop", vertical_gains=(2 * z * w, w * w, 0.0))
    return linear_pair(
        "racetrack", duration_s=minutes * 60, rate_hz=2.0, seed=seed, leg_s=300.0, options=gen
    ).pair


def test_block_averaged_problem() -> None:
    pair = _second_order_pair(0.02, 0.7, 1, minutes=20.0)
    opts = SmootherOptions(vertical_identify_epochs=100, vertical_identify_max_block_s=30.0)
    inp = prepare_inputs(pair, opts)  # type: ignore[arg-type]
    m = block_size(inp, opts)
    assert m == math.ceil((inp.t_s.size - 1) / 100)
    assert block_size(inp, dataclasses.replace(opts, vertical_identify_max_block_s=3.0)) == 6
    dec = decimate(inp, opts)
    assert dec.n_epochs == 1 + math.ceil((inp.t_s.size - 1) / m)
    assert np.all(np.isnan(dec.z[0]))  # the first epoch sets the initial state
    np.testing.assert_allclose(dec.z[1], np.nanmean(inp.z[1 : 1 + m], axis=0))
    np.testing.assert_allclose(dec.R[1], np.mean(inp.sigma[1 : 1 + m] ** 2, axis=0) / m)
    assert dec.t_s[1] == pytest.approx(np.mean(inp.t_s[1 : 1 + m]))
    np.testing.assert_allclose(np.sum(dec.iv.dt_s), dec.t_s[-1] - dec.t_s[0])


def test_options_are_checked_and_gains_given_take_the_cheap_path() -> None:
    pair = _second_order_pair(0.02, 0.7, 2, minutes=10.0)
    inp = prepare_inputs(pair, SmootherOptions())  # type: ignore[arg-type]
    with pytest.raises(EstimationError, match="unknown vertical model"):
        resolve_vertical(inp, SmootherOptions(vertical="barometric"))
    with pytest.raises(EstimationError, match="vertical_gains"):
        resolve_vertical(inp, SmootherOptions(vertical="loop", vertical_gains=(0.1, -1.0, 0.0)))
    given = resolve_vertical(inp, SmootherOptions(vertical_gains=(0.028, 4e-4, 0.0)))
    assert given.record.decided_by == "config" and given.record.order == 2
    assert given.channel == VerticalChannel(0.028, 4e-4, 0.0)
    assert given.record.omega0_radps == pytest.approx(0.02)
    old = resolve_vertical(inp, SmootherOptions(vertical="loop"))
    assert old.channel == VerticalChannel.third_order(100.0) and old.record.order == 3
    free = resolve_vertical(inp, SmootherOptions(vertical="free"))
    assert free.channel.is_free() and free.record.kind == "free"
    baro = resolve_vertical(inp, SmootherOptions(vertical="baro"))
    assert baro.channel.decoupled and baro.record.kind == "baro"
    aided = fixed_channel(
        SmootherOptions(vertical="gnss_height", vertical_gains=(0.03, 3e-4, 1e-6)), inp
    )
    assert aided.integrator and aided.aid_psd_m2_s == pytest.approx(0.5**2 * 0.5)  # σ 0.5 m, 2 Hz
    # build_setup without a channel: the options' fixed model (the a-priori one for "identify")
    s_default = build_setup(inp, SmootherOptions())
    s_loop = build_setup(inp, SmootherOptions(vertical="loop"))
    np.testing.assert_array_equal(s_default.Phi, s_loop.Phi)


@pytest.mark.parametrize(("w", "z", "seed"), [(0.02, 0.707, 11), (0.01, 1.0, 12), (0.05, 0.4, 13)])
def test_identification_recovers_a_second_order_loop_within_3_sigma(
    w: float, z: float, seed: int
) -> None:
    """30-minute linear racetracks generated by the model with a second-order loop."""
    pair = _second_order_pair(w, z, seed)
    opts = SmootherOptions()
    ch = identify(prepare_inputs(pair, opts), opts)  # type: ignore[arg-type]
    rec = ch.record
    assert rec.identifiable and rec.order == 2 and rec.decided_by == "identified", rec
    assert abs(rec.omega0_radps - w) < 3.0 * rec.sigma_omega0_radps, rec
    assert abs(rec.zeta - z) < 3.0 * rec.sigma_zeta, rec
    assert rec.sigma_omega0_radps < 0.2 * w and rec.sigma_zeta < 0.2 * z
    assert rec.candidates["order 2"] == 0.0 and rec.candidates["free"] < -10.0
    assert ch.gain_sigma["accel_bias_z"] > 0.0


def test_identified_run_fills_the_record_and_widens_accel_bias_z() -> None:
    pair = _second_order_pair(0.02, 0.707, 14)
    gains = (2 * 0.707 * 0.02, 0.02**2, 0.0)
    ident = estimate_3d(pair)  # type: ignore[arg-type]
    given = estimate_3d(pair, SmootherOptions(vertical_gains=gains))  # type: ignore[arg-type]
    assert ident.vertical is not None and given.vertical is not None
    assert ident.vertical.decided_by == "identified" and given.vertical.decided_by == "config"
    bz_i, bz_g = ident.sources["accel_bias_z"], given.sources["accel_bias_z"]
    extra = ident.vertical.accel_bias_z_gain_sigma_mps2
    assert 0.0 < extra < 5.0 * UG_TO_MPS2
    assert bz_i.sigma > bz_g.sigma
    assert ident.observability["accel_bias_z"] == bz_i.observability
    for name, s in given.sources.items():  # the same flight: agree within the identified σ
        assert abs(ident.sources[name].value - s.value) < ident.sources[name].sigma, name


def test_a_flight_too_short_to_identify_decouples_the_vertical() -> None:
    """5 minutes of a slow loop: the vertical data cannot fix it; accel_bias_z is then left to
    the horizontal channels (weakly observable) and the warning says so."""
    pair = _second_order_pair(0.005, 1.0, 15, minutes=5.0)
    est = estimate_3d(pair)  # type: ignore[arg-type]
    assert est.vertical is not None
    assert est.vertical.kind == "decoupled" and not est.vertical.identifiable
    assert any("not identified" in w.message for w in est.warnings)
    assert est.sources["accel_bias_z"].observability > 0.8
