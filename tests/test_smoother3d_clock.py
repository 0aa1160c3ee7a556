"""The ``3d`` smoother's residual clock states (``estimate.ins3d_clock``).

Linear synthetic pairs (``estimate.ins3d_synth``, same model generates and estimates) check the
statistics; simulator flights recorded by two boxes (``sim`` → ``align`` → ``estimate``) check
the physics, including the sign of the clock rows. Truth: the linear pair's injected residual;
the simulator's clock (offset −6.4 s, drift 8 ppm) and ``flight.truth.injected`` biases.
Tolerances 3σ of the reported σ, as everywhere in the estimate tests.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import align
from align.pair import AlignedPair
from estimate import Estimate, SmootherOptions, estimate_3d, run
from estimate.ins3d import build_setup, prepare_inputs
from estimate.ins3d_clock import CLOCK_STATE_NAMES, PPM
from estimate.ins3d_synth import linear_pair
from ingest import FlightLog
from sim import SimConfig, simulate

BIASES = [f"{kind}_bias_{ax}" for kind in ("gyro", "accel") for ax in "xyz"]
CLOCK = ("clock_offset_residual", "clock_drift_residual")
SIM_OFFSET_S, SIM_DRIFT_PPM = -6.4, 8.0


def _linear(seed: int, **kw: object) -> tuple[AlignedPair, dict[str, float]]:
    f = linear_pair(
        "racetrack",
        duration_s=900,
        rate_hz=2,
        seed=seed,
        leg_s=150,
        clock_sigma_offset_s=0.01,
        clock_sigma_drift_ppm=20.0,
        **kw,  # type: ignore[arg-type]
    )
    T = f.truth
    truth = {nm: float(T[col].iloc[0]) for nm, col in zip(CLOCK, CLOCK_STATE_NAMES, strict=True)}
    for nm in BIASES:
        truth[nm] = float(T[nm + ("_radps" if nm.startswith("gyro") else "_mps2")].mean())
    return f.pair, truth


def _z(est: Estimate, truth: dict[str, float], names: list[str]) -> np.ndarray:
    """(estimate − truth) / σ for ``names``."""
    return np.array([(est.sources[n].value - truth[n]) / est.sources[n].sigma for n in names])


def test_clock_rows_are_velocity_and_acceleration_times_the_basis() -> None:
    pair, _ = _linear(0)
    opts = SmootherOptions()
    inp = prepare_inputs(pair, opts)
    setup = build_setup(inp, opts)
    assert inp.clock is not None and setup.state_names[-2:] == CLOCK_STATE_NAMES
    dt = inp.t_s - inp.clock.t_mid_s
    assert abs(dt[0] + 450.0) < 1e-9  # t_mid is the pair's middle epoch
    np.testing.assert_allclose(setup.H[:, 0:3, 16], inp.vel_ned_mps)
    np.testing.assert_allclose(setup.H[:, 0:3, 17], inp.vel_ned_mps * dt[:, None])
    acc = np.gradient(inp.vel_ned_mps, inp.t_s, axis=0)
    np.testing.assert_allclose(setup.H[:, 3:6, 16], acc)
    np.testing.assert_allclose(setup.H[:, 3:6, 17], acc * dt[:, None])
    # align's stated σ (10 ms, 20 ppm), never below the floors (50 ms, 5 ppm)
    floors = (opts.clock_offset_sigma0_floor_s, opts.clock_drift_sigma0_floor_s_per_s)
    np.testing.assert_allclose(floors, (0.05, 5 * PPM))
    np.testing.assert_allclose(np.diag(setup.P0)[16:], [0.05**2, (20 * PPM) ** 2])
    unfloored = SmootherOptions(
        clock_offset_sigma0_floor_s=0.0, clock_drift_sigma0_floor_s_per_s=0.0
    )
    P0 = build_setup(prepare_inputs(pair, unfloored), unfloored).P0
    np.testing.assert_allclose(np.diag(P0)[16:], [0.01**2, (20 * PPM) ** 2])
    # without clock states the setup is the 16-state one
    assert build_setup(prepare_inputs(pair, opts, with_clock=False), opts).P0.shape == (16, 16)


def test_one_recorder_pairs_carry_no_clock_states() -> None:
    pair, _ = _linear(1)
    for method in ("shared_clock", "given"):
        p = dataclasses.replace(pair, clock=dataclasses.replace(pair.clock, method=method))
        est = estimate_3d(p)
        assert not set(CLOCK) & set(est.sources)
        assert not any(c.startswith("clock_") for c in est.states.columns)
    p = dataclasses.replace(pair, clock=dataclasses.replace(pair.clock, sigma_drift_ppm=0.0))
    est = estimate_3d(p)  # a drift held exactly: only the offset is estimated
    assert "clock_offset_residual" in est.sources and "clock_drift_residual" not in est.sources


def test_linear_pairs_recover_the_clock_and_unbiased_biases() -> None:
    """Six seeds, residuals drawn from the priors: every clock residual within 3σ; the bias
    errors normalised by their σ have mean within 3σ of 0 (σ of a 6-sample mean ≈ 0.41) and a
    chi-square sum inside its 99.9 % band."""
    zs_clock, zs_bias = [], []
    for seed in range(6):
        pair, truth = _linear(seed)
        est = estimate_3d(pair)
        zs_clock.append(_z(est, truth, list(CLOCK)))
        zs_bias.append(_z(est, truth, BIASES))
        ref = est.derived["clock_drift_refined"]
        assert abs(ref.value - truth["clock_drift_residual"]) <= 3 * ref.sigma  # align said 0
        assert est.sources["clock_drift_residual"].unit == "s/s"
    zc, zb = np.array(zs_clock), np.array(zs_bias)
    assert np.all(np.abs(zc) < 3.0), zc
    assert np.all(np.abs(zb.mean(axis=0)) < 3.0 / np.sqrt(len(zb))), zb.mean(axis=0)
    from scipy.stats import chi2

    q = float((zb**2).sum())
    assert chi2.ppf(0.0005, zb.size) < q < chi2.ppf(0.9995, zb.size), q


def test_a_large_injected_clock_error_is_recovered_and_ignoring_it_hurts() -> None:
    residual = (0.03, 40.0 * PPM)  # 3σ and 2σ of the stated priors
    pair, truth = _linear(3, clock_residual=residual)
    est = estimate_3d(pair)
    z = _z(est, truth, [*CLOCK, *BIASES])
    assert np.all(np.abs(z) < 3.0), dict(zip([*CLOCK, *BIASES], z.round(2), strict=True))
    off = estimate_3d(pair, clock_states=False)
    z_off = _z(off, truth, BIASES)
    assert np.abs(z_off).max() > np.abs(z[2:]).max()


# --- simulator: two recorders ------------------------------------------------------------------


@pytest.fixture(scope="module")
def two_boxes() -> tuple[FlightLog, dict[str, np.ndarray]]:
    flight = simulate(
        SimConfig(
            profile="racetrack",
            duration_s=900,
            seed=2,
            ins_rate_hz=10,
            gnss_rate_hz=5,
            clock_offset_s=SIM_OFFSET_S,
            clock_drift_ppm=SIM_DRIFT_PPM,
        )
    )
    inj = flight.truth.injected
    truth = {
        "gyro_bias": np.asarray(inj["gyro_bias_mean_b_radps"]),
        "accel_bias": np.asarray(inj["accel_bias_mean_b_mps2"]),
    }
    return flight.ins_log.merged_with(flight.gnss_log), truth


def _bias_z(est: Estimate, truth: dict[str, np.ndarray]) -> np.ndarray:
    return np.array(
        [
            (est.sources[f"{k}_{ax}"].value - truth[k][i]) / est.sources[f"{k}_{ax}"].sigma
            for k in ("gyro_bias", "accel_bias")
            for i, ax in enumerate("xyz")
        ]
    )


def _refined_z(est: Estimate) -> tuple[float, float]:
    o, d = est.derived["clock_offset_refined"], est.derived["clock_drift_refined"]
    return (o.value - SIM_OFFSET_S) / o.sigma, (d.value - SIM_DRIFT_PPM * PPM) / d.sigma


def _displaced(
    log: FlightLog, pair: AlignedPair, d_offset_s: float, d_drift_ppm: float
) -> AlignedPair:
    """The pair align would give had its estimate been off by (d_offset_s, d_drift_ppm), with
    the σ it stated: formed with the displaced relation, then labelled "estimated" again."""
    c = pair.clock
    given = align.AlignOptions(
        given_offset_s=c.offset_s + d_offset_s, given_drift_ppm=c.drift_ppm + d_drift_ppm
    )
    p = align.align(log, given)
    return dataclasses.replace(
        p,
        clock=dataclasses.replace(
            p.clock,
            method="estimated",
            sigma_offset_s=c.sigma_offset_s,
            sigma_drift_ppm=c.sigma_drift_ppm,
        ),
    )


def test_two_recorder_flight_biases_within_3_sigma(
    two_boxes: tuple[FlightLog, dict[str, np.ndarray]],
) -> None:
    log, truth = two_boxes
    pair = align.align(log, align.AlignOptions())
    assert pair.clock.method == "estimated"
    est = run(pair, model="3d").headline
    z = _bias_z(est, truth)
    assert np.all(np.abs(z) < 3.0), dict(zip(BIASES, z.round(2), strict=True))
    zo, zd = _refined_z(est)
    assert abs(zo) < 3.0 and abs(zd) < 3.0, (zo, zd)
    # the same flight without the clock states: align's clock happens to be good here
    # (drift 0.2σ off), so both fit; the states only widen the σ (never narrow them)
    off = estimate_3d(pair, clock_states=False)
    for name in BIASES:
        assert est.sources[name].sigma >= off.sources[name].sigma * (1 - 1e-9)


@pytest.mark.parametrize("k_sigma", [2.0, -2.0])
def test_a_clock_drift_off_by_2_sigma_is_absorbed(
    two_boxes: tuple[FlightLog, dict[str, np.ndarray]], k_sigma: float
) -> None:
    """align's drift 2 of its own σ off (the e2e bin+mcap case was 1.8σ): with the clock states
    the biases stay within 3σ; without, the error is larger and beyond 3σ (the xfail)."""
    log, truth = two_boxes
    pair = align.align(log, align.AlignOptions())
    p = _displaced(log, pair, 0.0, k_sigma * pair.clock.sigma_drift_ppm)
    z = _bias_z(estimate_3d(p), truth)
    z_off = _bias_z(estimate_3d(p, clock_states=False), truth)
    assert np.all(np.abs(z) < 3.0), dict(zip(BIASES, z.round(2), strict=True))
    assert np.abs(z_off).max() > max(3.0, np.abs(z).max()), z_off.round(2)


def test_sign_a_too_small_offset_gives_a_positive_residual(
    two_boxes: tuple[FlightLog, dict[str, np.ndarray]],
) -> None:
    """align's offset 20 ms too small (stated σ 50 ms): the residual comes out +20 ms (the INS
    position leads), and the refined offset lands on the simulator's clock."""
    log, _ = two_boxes
    pair = align.align(log, align.AlignOptions())
    p = _displaced(log, pair, -0.02, 0.0)
    p = dataclasses.replace(p, clock=dataclasses.replace(p.clock, sigma_offset_s=0.05))
    est = estimate_3d(p)
    r = est.sources["clock_offset_residual"]
    assert abs(r.value - (SIM_OFFSET_S - (pair.clock.offset_s - 0.02))) < 3 * r.sigma
    assert r.value > 10 * r.sigma
    zo, zd = _refined_z(est)
    assert abs(zo) < 3.0 and abs(zd) < 3.0, (zo, zd)


def test_streamed_transitions_equal_the_stored_ones_with_and_without_clock_states() -> None:
    """The streamed setup's chunks, 18 states (the clock states: identity, no noise) and 16
    (the series writing straight into the chunk's arrays), equal build_setup's Φ and Q_d
    epoch for epoch, from epoch 0 (identity, no noise) and from a later epoch."""
    from estimate.ins3d import streamed_setup
    from estimate.ins3d_dynamics import fixed_channel

    pair, _ = _linear(0)
    opts = SmootherOptions()
    for with_clock, k in ((True, 18), (False, 16)):
        inp = prepare_inputs(pair, opts, with_clock=with_clock)
        ch = fixed_channel(opts, inp)
        stored, streamed = build_setup(inp, opts, ch), streamed_setup(inp, opts, ch)
        assert stored.Phi.shape[1] == k and streamed.transitions is not None
        n = inp.t_s.size
        for lo, hi in ((0, n), (0, 1), (37, 301)):
            Phi, Qd = streamed.transitions(lo, hi)
            np.testing.assert_array_equal(Phi, stored.Phi[lo:hi], err_msg=f"{k} {lo}:{hi}")
            np.testing.assert_array_equal(Qd, stored.Qd[lo:hi], err_msg=f"{k} {lo}:{hi}")
