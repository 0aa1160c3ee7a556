"""The residual clock states' prior cannot be over-confident (``estimate.ins3d_clock``): align's
stated σ, never below ``SmootherOptions.clock_offset_sigma0_floor_s`` /
``clock_drift_sigma0_floor_s_per_s``.

The issue's case: align's motion match said 21.8 ± 0.27 ppm of a 20.0 ppm clock (6.7σ off);
with that σ as the prior the residual state cannot move far enough. Here a two-recorder
racetrack (20 min, 300 s legs, INS 10 Hz, reference 5 Hz, seeded) is aligned on exactly that
relation (given, then labelled estimated with σ 0.27 ppm, as align would have stated it).
Truth: the simulator's 20 ppm clock. Tolerance 3σ of the refined drift's σ.
"""

from __future__ import annotations

import dataclasses

import pytest

import align
from align.pair import AlignedPair, ClockRelation
from estimate import SmootherOptions, estimate_3d
from estimate.ins3d_clock import PPM, clock_states
from estimate.ins3d_synth import linear_pair
from sim import SimConfig, simulate

DRIFT_PPM = 20.0
SAID_PPM, SAID_SIGMA_PPM = 21.8, 0.27
NO_FLOOR = SmootherOptions(clock_offset_sigma0_floor_s=0.0, clock_drift_sigma0_floor_s_per_s=0.0)


@pytest.fixture(scope="module")
def overconfident() -> AlignedPair:
    f = simulate(
        SimConfig(
            profile="racetrack",
            duration_s=1200,
            seed=2,
            imu_rate_hz=50,
            ins_rate_hz=10,
            gnss_rate_hz=5,
            leg_s=300,
            clock_offset_s=-6.4,
            clock_drift_ppm=DRIFT_PPM,
        )
    )
    log = f.ins_log.merged_with(f.gnss_log)
    est = align.align(log).clock
    assert est.method == "estimated"
    said = align.AlignOptions(given_offset_s=est.offset_s, given_drift_ppm=SAID_PPM)
    p = align.align(log, said)
    clock = dataclasses.replace(
        p.clock,
        method="estimated",
        sigma_offset_s=est.sigma_offset_s,
        sigma_drift_ppm=SAID_SIGMA_PPM,
    )
    return dataclasses.replace(p, clock=clock)


def _z(pair: AlignedPair, options: SmootherOptions) -> tuple[float, float, float]:
    d = estimate_3d(pair, options).derived["clock_drift_refined"]
    return (d.value / PPM - DRIFT_PPM) / (d.sigma / PPM), d.value / PPM, d.sigma / PPM


def test_a_floored_prior_lets_the_data_recover_the_drift(overconfident: AlignedPair) -> None:
    z_before, v_before, _ = _z(overconfident, NO_FLOOR)
    assert abs(z_before) > 3.0, (v_before, z_before)  # the issue: pinned near align's 21.8
    z, value, sigma = _z(overconfident, SmootherOptions())
    assert abs(z) < 3.0, (value, sigma)
    assert sigma < 0.5 * SmootherOptions().clock_drift_sigma0_floor_s_per_s / PPM  # data decide
    # wide enough: a 20× wider prior moves the answer by less than a fifth of its σ
    wide = SmootherOptions(clock_drift_sigma0_floor_s_per_s=100 * PPM)
    _, value_wide, _ = _z(overconfident, wide)
    assert abs(value - value_wide) < 0.2 * sigma, (value, value_wide, sigma)


def _pair(method: str, sigma_offset_s: float, sigma_drift_ppm: float) -> AlignedPair:
    p = linear_pair("racetrack", duration_s=120, rate_hz=1, seed=0, leg_s=60).pair
    c = ClockRelation(0.0, sigma_offset_s, 0.0, sigma_drift_ppm, int(p.t_gps_ns[60]), method)
    return dataclasses.replace(p, clock=c)


@pytest.mark.parametrize("method", ["estimated", "nominal_link", "nominal_link_verified"])
def test_uncertain_relations_get_floored_priors(method: str) -> None:
    cs, _ = clock_states(_pair(method, 0.001, 0.27), 0)
    assert cs is not None and cs.terms == (0, 1)
    assert cs.sigma0 == pytest.approx((0.05, 5 * PPM)) and cs.stated == pytest.approx(
        (0.001, 0.27 * PPM)
    )
    cs, _ = clock_states(_pair(method, 0.2, 40.0), 0)  # wider than the floors: as stated
    assert cs is not None and cs.sigma0 == pytest.approx((0.2, 40 * PPM))
    cs, _ = clock_states(_pair(method, 0.2, 0.0), 0)  # a drift the user gave (σ 0) is held
    assert cs is not None and cs.terms == (0,)


@pytest.mark.parametrize("method", ["shared_clock", "link", "given"])
def test_known_relations_get_no_clock_states(method: str) -> None:
    assert clock_states(_pair(method, 0.01, 1.0), 0) == (None, [])
