"""Model fit and quantisation on SIMULATED flights (``sim`` → ingest → ``align`` → ``estimate``).

- A straight northbound cruise written as a MAVLink ``.tlog`` (GPS_RAW_INT: cm/s speed and
  cdeg course, 0.04 m/s across track at 230 m/s): its variance factor with the quantisation
  term in the σ is closer to 1 than without it (both measured here, on the same file), and the
  matched model raises no inconsistency warning and fits.
- A racetrack flown by an INS whose vertical channel is a slow, critically damped 2nd-order
  baro loop, processed with the 3rd-order τ = 100 s loop (the issue's mismatch): the model does
  not fit (the accelerometer-bias random walks swing tens of σ to mimic the loop); with the
  INS's own loop gains the same flight fits.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from align import align
from align.pair import AlignedPair
from estimate import Estimate, SmootherOptions, estimate_3d, run
from estimate.result import EstimateWarningKind
from ingest import FlightLog
from ingest.registry import load_flight
from navbase.units import DEG_TO_RAD
from sim import SimConfig, simulate
from sim.write import write_flight

REPO = Path(__file__).resolve().parents[1]
SPEED_MPS = 230.0


def without_resolution(log: FlightLog) -> FlightLog:
    """The same log as if every field were a float (no quantisation known)."""
    assert log.ins is not None and log.gnss is not None
    return replace(log, ins=replace(log.ins, resolution={}), gnss=replace(log.gnss, resolution={}))


@pytest.fixture(scope="module")
def straight_tlog(tmp_path_factory: pytest.TempPathFactory) -> FlightLog:
    """30-minute straight northbound cruise, GNSS 5 Hz, written as a .tlog and read back."""
    cfg = SimConfig(profile="straight", duration_s=1800.0, seed=1, speed_mps=SPEED_MPS)
    out = tmp_path_factory.mktemp("straight_tlog")
    (path,) = write_flight(simulate(cfg), out, ("tlog",), imu=False, truth=False)
    return load_flight(path)


@pytest.fixture(scope="module")
def straight_pairs(straight_tlog: FlightLog) -> tuple[AlignedPair, AlignedPair]:
    """(with the quantisation term, without it)."""
    return align(straight_tlog), align(without_resolution(straight_tlog))


def test_tlog_streams_know_their_resolution(straight_tlog: FlightLog) -> None:
    assert straight_tlog.gnss is not None and straight_tlog.ins is not None
    res = straight_tlog.gnss.resolution
    assert res["lat_deg"] == 1e-7 and res["alt_m"] == 1e-3
    assert res["ground_speed_mps"] == 0.01 and res["course_deg"] == 0.01
    # the INS velocity comes from LOCAL_POSITION_NED floats: only its position is quantised
    assert set(straight_tlog.ins.resolution) == {"lat_deg", "lon_deg", "alt_m"}


def test_course_quantisation_is_in_the_cross_track_sigma(
    straight_pairs: tuple[AlignedPair, AlignedPair],
) -> None:
    with_q, without = straight_pairs
    ok = with_q.valid
    added = with_q.sigma_vel_ned_mps[ok] ** 2 - without.sigma_vel_ned_mps[ok] ** 2
    cross = (SPEED_MPS * 0.01 * DEG_TO_RAD) ** 2 / 12.0  # northbound: east is across track
    along = 0.01**2 / 12.0
    assert np.median(added[:, 1]) == pytest.approx(cross, rel=0.02)
    assert np.median(added[:, 0]) == pytest.approx(along, rel=0.05)
    assert np.all(added[:, 2] == 0.0)  # GPS_RAW_INT has no vertical velocity
    d_pos = with_q.sigma_pos_ned_m[ok] ** 2 - without.sigma_pos_ned_m[ok] ** 2
    # 1e-7° of latitude is 1.1 cm, from both streams: 2·(1.1 cm)²/12
    assert np.median(d_pos[:, 0]) == pytest.approx(2 * 0.0111**2 / 12.0, rel=0.02)


@pytest.fixture(scope="module")
def straight_estimates(
    straight_pairs: tuple[AlignedPair, AlignedPair],
) -> tuple[Estimate, Estimate]:
    with_q, without = straight_pairs
    return estimate_3d(with_q), estimate_3d(without)


def test_quantisation_moves_the_variance_factor_toward_one(
    straight_estimates: tuple[Estimate, Estimate],
) -> None:
    with_q, without = (e.fit for e in straight_estimates)
    assert with_q is not None and without is not None
    assert without.variance_factor > with_q.variance_factor
    assert abs(with_q.variance_factor - 1.0) < abs(without.variance_factor - 1.0)
    # the east (cross-track) velocity carries the course quantisation: 5 % of 0.05² m²/s²
    e_with, e_without = with_q.by_component["dvel_e_mps"], without.by_component["dvel_e_mps"]
    assert e_without - e_with > 0.03, (e_without, e_with)
    assert abs(e_with - 1.0) < abs(e_without - 1.0)


def test_matched_straight_flight_fits_without_an_inconsistency_warning(
    straight_pairs: tuple[AlignedPair, AlignedPair],
    straight_estimates: tuple[Estimate, Estimate],
) -> None:
    est = straight_estimates[0]
    fit = est.fit
    assert fit is not None and fit.fits, fit
    assert fit.variance_factor < fit.tolerance
    assert fit.gated_fraction == 0.0
    assert max(fit.excursions.values()) < 5.0, fit.excursions
    kinds = {w.kind for w in est.warnings}
    assert EstimateWarningKind.INCONSISTENT not in kinds
    assert EstimateWarningKind.MODEL_MISMATCH not in kinds
    channel = run(straight_pairs[0], model="channel").headline
    assert channel.fit is not None and channel.fit.fits, channel.fit
    assert all(w.kind is not EstimateWarningKind.INCONSISTENT for w in channel.warnings)


def test_sample_tlog_has_no_inconsistency_warning_and_quantisation_helps() -> None:
    log = load_flight(REPO / "sample_logs" / "an148_20min" / "flight.tlog")
    res = run(align(log))
    for est in res.by_model.values():
        assert est.fit is not None and est.fit.fits, (est.model, est.fit)
        assert all(w.kind is not EstimateWarningKind.INCONSISTENT for w in est.warnings)
    bare = estimate_3d(align(without_resolution(log))).fit
    fit = res.by_model["3d"].fit
    assert fit is not None and bare is not None
    assert abs(fit.variance_factor - 1.0) < abs(bare.variance_factor - 1.0)


@pytest.fixture(scope="module")
def slow_loop_racetrack() -> tuple[SimConfig, AlignedPair]:
    """45-minute racetrack; the INS's vertical: 2nd-order baro loop ω0 = 0.01 rad/s, ζ = 1."""
    cfg = SimConfig(
        profile="racetrack",
        duration_s=2700.0,
        seed=3,
        gnss_rate_hz=2.0,
        leg_s=480.0,
        vertical_loop_order=2,
        vertical_omega0_radps=0.01,
        vertical_zeta=1.0,
    )
    return cfg, align(simulate(cfg).combined_log)


def test_a_vertical_loop_the_model_does_not_assume_does_not_fit(
    slow_loop_racetrack: tuple[SimConfig, AlignedPair],
) -> None:
    cfg, pair = slow_loop_racetrack
    wrong = estimate_3d(pair, SmootherOptions(vertical="loop", baro_time_constant_s=100.0))
    right = estimate_3d(pair, SmootherOptions(vertical="loop", vertical_gains=cfg.vertical_gains))
    assert wrong.fit is not None and right.fit is not None
    # the 3rd-order model's integrator cannot hold the 2nd-order loop's steady height error:
    # the body accelerometer-bias random walks swing to mimic it
    assert wrong.fit.excursions["accel_bias_z_mps2"] > 30.0, wrong.fit.excursions
    assert not wrong.fit.fits
    assert any("accel_bias_z_mps2" in r and "random walk" in r for r in wrong.fit.reasons)
    mism = [w for w in wrong.warnings if w.kind is EstimateWarningKind.MODEL_MISMATCH]
    assert any("accel_bias_z_mps2" in w.message for w in mism)
    assert wrong.fit.sigma_scale == max(1.0, math.sqrt(wrong.fit.variance_factor))
    # the same flight with the INS's own loop: it fits, nothing swings
    assert right.fit.fits, right.fit.reasons
    assert max(right.fit.excursions.values()) < 5.0, right.fit.excursions
    assert all(w.kind is not EstimateWarningKind.MODEL_MISMATCH for w in right.warnings)
