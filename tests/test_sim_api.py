"""The simulator's public face: streams, GNSS statistics, clock truth, determinism, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ingest import AltitudeDatum, ClockKind, NavcertError
from ingest.flightlog import GNSS_REQUIRED, IMU_REQUIRED, INS_OPTIONAL, INS_REQUIRED
from navbase import earth
from sim import SimConfig, SimConfigError, SimFlight, simulate
from sim.clock import UTC_TO_GPS_NS

SHORT = SimConfig(profile="racetrack", duration_s=900, imu_rate_hz=20, ins_rate_hz=10, seed=7)


@pytest.fixture(scope="module")
def flight() -> SimFlight:
    return simulate(SimConfig(**{**SHORT.to_dict(), "gnss_rate_hz": 10.0}))  # type: ignore[arg-type]


def test_streams_have_the_canonical_columns_and_clocks(flight: SimFlight) -> None:
    ins, imu = flight.ins_log.ins, flight.ins_log.imu
    gnss = flight.gnss_log.gnss
    assert ins is not None and imu is not None and gnss is not None
    assert set(INS_REQUIRED) <= set(ins.data.columns)
    assert {c for c in INS_OPTIONAL if c != "t_gps_ns"} <= set(ins.data.columns)
    assert set(IMU_REQUIRED) <= set(imu.data.columns)
    assert set(GNSS_REQUIRED) <= set(gnss.data.columns)
    assert ins.clock is ClockKind.UTC and gnss.clock is ClockKind.GPS
    assert ins.alt_datum is AltitudeDatum.ELLIPSOID
    assert ins.rate_hz == pytest.approx(10.0, rel=1e-3)
    assert imu.rate_hz == pytest.approx(20.0, rel=1e-3)
    assert gnss.rate_hz == pytest.approx(10.0, rel=1e-6)
    assert len(ins) == 9001 and len(imu) == 18000
    assert np.all(np.diff(ins.t_ns) > 0) and ins.t_ns.dtype == np.int64
    q = ins.data[["q_nb_w", "q_nb_x", "q_nb_y", "q_nb_z"]].to_numpy()
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)


def test_combined_log_has_gnss_on_the_ins_clock_with_a_link(flight: SimFlight) -> None:
    comb = flight.combined_log
    assert comb.ins is not None and comb.gnss is not None and comb.imu is not None
    assert comb.gnss.clock_id == comb.ins.clock_id
    (link,) = comb.clock_links
    assert link.from_id == comb.ins.clock_id and link.to_clock is ClockKind.GPS
    assert np.array_equal(link.t_from_ns, comb.gnss.t_ns)
    assert np.array_equal(link.t_to_ns, comb.gnss.data["t_gps_ns"].to_numpy())
    ref = flight.gnss_log.gnss
    assert ref is not None
    assert np.array_equal(ref.t_ns, link.t_to_ns)


def test_clock_truth_is_the_stated_relation(flight: SimFlight) -> None:
    clk = flight.truth.clock
    comb = flight.combined_log
    assert comb.gnss is not None
    t_ins = comb.gnss.t_ns
    t_ref = comb.gnss.data["t_gps_ns"].to_numpy()
    gps_of_ins = (t_ins + UTC_TO_GPS_NS - clk.t_mid_gps_ns) / 1e9
    pred = gps_of_ins + clk.offset_s + clk.drift_ppm * 1e-6 * gps_of_ins
    assert np.max(np.abs(pred - (t_ref - clk.t_mid_gps_ns) / 1e9)) < 2e-9
    assert np.array_equal(clk.true_gps_ns(t_ins), t_ref)
    # UTC → GPS: 18 leap seconds; the offset is what must be added at mid-flight
    assert UTC_TO_GPS_NS == (18 - 315_964_800) * 1_000_000_000
    assert clk.offset_s == SHORT.clock_offset_s and clk.drift_ppm == SHORT.clock_drift_ppm


def test_gnss_noise_matches_the_reported_accuracy() -> None:
    cfg = SimConfig(profile="straight", duration_s=3600, imu_rate_hz=10, ins_rate_hz=10,
                    gnss_rate_hz=10, seed=11)  # fmt: skip
    f = simulate(cfg)
    gnss = f.gnss_log.gnss
    assert gnss is not None
    traj = f.truth.trajectory.set_index("t_gps_ns").loc[gnss.data["t_gps_ns"]]
    d = earth.curvilinear_offset_ned_m(
        np.radians(gnss.data["lat_deg"].to_numpy()),
        np.radians(gnss.data["lon_deg"].to_numpy()),
        gnss.data["alt_m"].to_numpy(),
        np.radians(traj["lat_deg"].to_numpy()),
        np.radians(traj["lon_deg"].to_numpy()),
        traj["alt_m"].to_numpy(),
    )
    n = d.shape[0]
    assert n == 36001
    tol = 4.0 / np.sqrt(2 * n)  # 4σ of a sample standard deviation
    sig = d.std(axis=0) / np.array([cfg.gnss_sigma_h_m, cfg.gnss_sigma_h_m, cfg.gnss_sigma_v_m])
    assert np.all(np.abs(sig - 1) < tol)
    assert np.all(np.abs(d.mean(axis=0)) < 4 * np.array([0.5, 0.5, 1.0]) / np.sqrt(n))
    dv = gnss.data[["vel_n_mps", "vel_e_mps", "vel_d_mps"]].to_numpy()
    dv = dv - traj[["vel_n_mps", "vel_e_mps", "vel_d_mps"]].to_numpy()
    assert np.all(np.abs(dv.std(axis=0) / cfg.gnss_sigma_vel_mps - 1) < tol)
    assert (gnss.data["sigma_h_m"] == cfg.gnss_sigma_h_m).all()
    # lag-1 autocorrelation ≈ 0: white noise
    r = np.corrcoef(d[1:, 0], d[:-1, 0])[0, 1]
    assert abs(r) < 4 / np.sqrt(n)


def test_outages_remove_reference_epochs() -> None:
    cfg = SimConfig(**{**SHORT.to_dict(), "gnss_outages_s": ((100.0, 160.0),)})  # type: ignore[arg-type]
    gnss = simulate(cfg).gnss_log.gnss
    assert gnss is not None
    t = (gnss.t_ns - gnss.t_ns[0]) / 1e9
    assert not np.any((t >= 100.0) & (t < 160.0))
    assert len(gnss) == 900 * 5 + 1 - 60 * 5
    full = simulate(SHORT).gnss_log.gnss
    assert full is not None
    kept = full.data[full.data["t_gps_ns"].isin(gnss.data["t_gps_ns"])].reset_index(drop=True)
    assert kept.equals(gnss.data.reset_index(drop=True))  # the other epochs are unchanged


def test_determinism_per_seed(flight: SimFlight) -> None:
    again = simulate(flight.config)
    for a, b in (
        (flight.ins_log.ins, again.ins_log.ins),
        (flight.gnss_log.gnss, again.gnss_log.gnss),
    ):
        assert a is not None and b is not None
        assert a.data.equals(b.data)
    assert flight.truth.errors.equals(again.truth.errors)
    other = simulate(SimConfig(**{**flight.config.to_dict(), "seed": 8}))  # type: ignore[arg-type]
    assert other.ins_log.ins is not None and flight.ins_log.ins is not None
    assert not other.ins_log.ins.data.equals(flight.ins_log.ins.data)


def test_injected_truth_is_json_with_units(flight: SimFlight, tmp_path: object) -> None:
    inj = flight.truth.injected
    json.dumps(inj)
    g = np.array(inj["gyro_bias_b_radps"])
    assert np.allclose(np.array(inj["gyro_bias_b_deg_per_h"]) * np.pi / 180 / 3600, g)
    e = flight.truth.errors
    assert e["gyro_bias_x_radps"].iloc[0] == pytest.approx(g[0])
    paths = flight.truth.write(tmp_path)  # type: ignore[arg-type]
    assert [p.name for p in paths] == [
        "truth.json", "truth_errors.parquet", "truth_trajectory.parquet",
    ]  # fmt: skip
    doc = json.loads(paths[0].read_text())
    assert doc["clock"]["offset_s"] == flight.truth.clock.offset_s


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"profile": "loop"}, "profile"),
        ({"ins_rate_hz": 30.0}, "ins_rate_hz"),
        ({"duration_s": -1.0}, "duration_s"),
        ({"mode": "tight"}, "mode"),
        ({"gnss_outages_s": ((50.0, 10.0),)}, "gnss_outages_s"),
    ],
)
def test_bad_settings_raise_a_navcert_error_naming_the_field(
    change: dict[str, object], field: str
) -> None:
    with pytest.raises(SimConfigError, match=field) as info:
        SimConfig(**{**SHORT.to_dict(), **change})  # type: ignore[arg-type]
    assert isinstance(info.value, NavcertError)


def test_short_an148_flight_is_rejected_with_a_clear_message() -> None:
    with pytest.raises(SimConfigError, match="duration_s"):
        simulate(SimConfig(profile="an148", duration_s=300))
