"""``align`` on the simulator's flights against the simulator's truth (clock and INS errors)."""

from __future__ import annotations

import numpy as np
import pytest

from align import AlignedPair, AlignOptions, AlignWarningKind, align
from sim import SimConfig, SimFlight, simulate

LEVER = (1.5, 0.3, -1.2)


@pytest.fixture(scope="module")
def flight() -> SimFlight:
    cfg = SimConfig(
        profile="racetrack",
        duration_s=1200.0,
        leg_s=240.0,
        seed=5,
        imu_rate_hz=50.0,
        ins_rate_hz=50.0,
        gnss_rate_hz=10.0,
        clock_offset_s=-6.37,
        clock_drift_ppm=12.0,
        gnss_outages_s=((500.0, 540.0),),
        lever_arm_b_m=LEVER,
    )
    return simulate(cfg)


def _truth_rows(pair: AlignedPair, flight: SimFlight) -> tuple[np.ndarray, np.ndarray]:
    e = flight.truth.errors
    _, ia, ib = np.intersect1d(pair.t_gps_ns, e["t_gps_ns"].to_numpy(), return_indices=True)
    assert ia.shape[0] > 0.95 * len(pair)
    return ia, ib


def _check_differences(pair: AlignedPair, flight: SimFlight, time_err_s: float) -> None:
    """Differences − truth errors = reference noise (stated σ), biased at most by the timing."""
    e = flight.truth.errors
    ia, ib = _truth_rows(pair, flight)
    v = pair.valid[ia]
    cfg = flight.config
    sig = np.array([cfg.gnss_sigma_h_m, cfg.gnss_sigma_h_m, cfg.gnss_sigma_v_m])
    dp = pair.dpos_ned_m[ia][v] - e[["dpos_n_m", "dpos_e_m", "dpos_d_m"]].to_numpy()[ib][v]
    dv = pair.dvel_ned_mps[ia][v] - e[["dvel_n_mps", "dvel_e_mps", "dvel_d_mps"]].to_numpy()[ib][v]
    n = dp.shape[0]
    # a timing error τ shifts positions by v·τ along track (alternating on a racetrack)
    assert np.all(np.abs(dp.mean(axis=0)) < 4 * sig / np.sqrt(n) + cfg.speed_mps * time_err_s / 4)
    assert np.allclose(dp.std(axis=0), sig, rtol=0.06)
    assert np.all(np.abs(dv.mean(axis=0)) < 4 * cfg.gnss_sigma_vel_mps / np.sqrt(n) + 2e-3)
    assert np.allclose(dv.std(axis=0), cfg.gnss_sigma_vel_mps, rtol=0.06)


def test_split_recorders_clock_estimated_against_truth(flight: SimFlight) -> None:
    log = flight.ins_log.merged_with(flight.gnss_log)
    pair = align(log, AlignOptions(lever_arm_b_m=LEVER))
    c = pair.clock
    assert c.method == "estimated" and c.ambiguity < 0.5
    assert log.ins is not None
    truth_ns = flight.truth.clock.true_gps_ns(log.ins.t_ns)
    err_ms = (pair.ins_full["t_gps_ns"].to_numpy() - truth_ns) / 1e6
    assert np.max(np.abs(err_ms)) < 2.0, f"clock error {np.max(np.abs(err_ms)):.3f} ms"
    assert abs(c.drift_ppm - flight.truth.clock.drift_ppm) < 5.0
    assert abs(c.offset_s - flight.truth.clock.offset_s) < 0.01  # t_mid conventions differ
    _check_differences(pair, flight, np.max(np.abs(err_ms)) / 1e3)
    gaps = [g for g in pair.gaps if g.reason == "reference outage"]
    assert len(gaps) == 1 and 39.5 < (gaps[0].t_end_gps_ns - gaps[0].t_start_gps_ns) / 1e9 < 40.6
    assert any(w.kind == AlignWarningKind.OUTAGE for w in pair.warnings)


def test_one_recorder_relation_from_its_gps_stamps(flight: SimFlight) -> None:
    log = flight.combined_log
    pair = align(log, AlignOptions(lever_arm_b_m=LEVER))
    assert pair.clock.method in ("link", "shared_clock")
    assert log.ins is not None
    truth_ns = flight.truth.clock.true_gps_ns(log.ins.t_ns)
    err_ms = (pair.ins_full["t_gps_ns"].to_numpy() - truth_ns) / 1e6
    assert np.max(np.abs(err_ms)) < 0.01
    assert not any("motion says" in w.message for w in pair.warnings)
    _check_differences(pair, flight, 1e-5)
