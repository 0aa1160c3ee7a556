"""Physics of the simulator against closed-form INS error theory (MODEL.md §3), with tolerances.

IMU rates are lowered (10–50 Hz) where the physics does not depend on them; the INS
mechanization is exact by construction at any rate.
"""

from __future__ import annotations

import numpy as np
import pytest

from navbase import earth
from navbase.units import DEG_PER_H_TO_RAD_PER_S, UG_TO_MPS2
from sim import SimConfig, simulate

LAT0 = np.deg2rad(50.0)
CRUISE_M = 10_600.0


def _schuler() -> tuple[float, float, float]:
    """(R [m], g [m/s²], ω_s [rad/s]) at 50° N and cruise height, as the INS sees them."""
    r_m, r_n = earth.radii_m(np.array(LAT0))
    radius = float(np.sqrt(r_m * r_n)) + CRUISE_M
    g = float(earth.gravity_second_order_mps2(np.array(LAT0), np.array(CRUISE_M)))
    return radius, g, float(np.sqrt(g / radius))


def _quiet(**kw: object) -> SimConfig:
    """Straight northbound cruise with only the errors given in ``kw``."""
    base = SimConfig(profile="straight", imu_rate_hz=10, ins_rate_hz=10, gnss_rate_hz=1)
    return SimConfig(**{**base.without_errors().to_dict(), **kw})  # type: ignore[arg-type]


def _t_s(df: object) -> np.ndarray:
    t = df["t_gps_ns"].to_numpy()  # type: ignore[index]
    return np.asarray((t - t[0]) / 1e9)


@pytest.mark.parametrize(
    ("profile", "rate", "hours"), [("an148", 20.0, 2.0), ("racetrack", 50.0, 2.0)]
)
def test_zero_errors_reproduce_truth_over_two_hours(
    profile: str, rate: float, hours: float
) -> None:
    """Integrating the exact truth increments gives the trajectory back (round-off only)."""
    cfg = SimConfig(
        profile=profile, duration_s=hours * 3600, imu_rate_hz=rate, ins_rate_hz=10, seed=4
    ).without_errors()
    e = simulate(cfg).truth.errors
    assert np.abs(e[["dpos_n_m", "dpos_e_m", "dpos_d_m"]].to_numpy()).max() < 1e-3
    assert np.abs(e[["dvel_n_mps", "dvel_e_mps", "dvel_d_mps"]].to_numpy()).max() < 1e-6
    assert np.abs(e[["tilt_n_rad", "tilt_e_rad", "tilt_d_rad"]].to_numpy()).max() < 1e-10


def test_accel_bias_schuler_period_amplitude_and_tilt() -> None:
    """25 µg north bias: period 84.4 min, position swing b/ω_s²·(1 − cos), tilt b/g·(1 − cos)."""
    b = 25.0 * UG_TO_MPS2
    e = simulate(_quiet(duration_s=2 * 3600, accel_bias_ug=(25.0, 0.0, 0.0))).truth.errors
    t = _t_s(e)
    _, g, w_s = _schuler()
    period_min = 2 * np.pi / w_s / 60
    assert period_min == pytest.approx(84.4, abs=0.3)
    # velocity error ≈ (b/ω_s) sin(ω_s t): zero crossings every half period
    dv = e["dvel_n_mps"].to_numpy()
    mid = t > 600
    sign = np.sign(dv[mid])
    cross = t[mid][1:][np.diff(sign) != 0]
    assert len(cross) == 2
    assert cross[0] / 60 == pytest.approx(period_min / 2, rel=0.005)
    assert (cross[1] - cross[0]) / 60 == pytest.approx(period_min / 2, rel=0.005)
    # first maximum of the position error: 2 b/ω_s² at half a period (Foucault reduces it a bit)
    dpos = e["dpos_n_m"].to_numpy()
    assert dpos.max() == pytest.approx(2 * b / w_s**2, rel=0.03)
    assert b / w_s**2 == pytest.approx(160.0, rel=0.01)
    # tilt: −φ_E = α, α = b (1 − cos ω_s t)/g
    alpha = -e["tilt_e_rad"].to_numpy()
    i = int(np.argmin(np.abs(t - 1800.0)))
    assert alpha[i] == pytest.approx(b * (1 - np.cos(w_s * t[i])) / g, rel=0.03)
    assert alpha.max() == pytest.approx(2 * b / g, rel=0.03)
    one_period = t <= 2 * np.pi / w_s
    assert np.mean(alpha[one_period]) == pytest.approx(b / g, rel=0.03)  # tilt ≈ b/g


def test_gyro_drift_position_error_growth() -> None:
    """0.01 °/h east-axis drift: δS_N = −R ε (t − sin(ω_s t)/ω_s), ≈ 1.35 km after 1 h."""
    eps = 0.01 * DEG_PER_H_TO_RAD_PER_S
    e = simulate(_quiet(duration_s=3600, gyro_bias_deg_per_h=(0.0, 0.01, 0.0))).truth.errors
    t = _t_s(e)
    radius, _, w_s = _schuler()
    pred = -radius * eps * (t - np.sin(w_s * t) / w_s)
    assert pred[-1] == pytest.approx(-1353.0, rel=0.01)
    dn = e["dpos_n_m"].to_numpy()
    # Earth-rate coupling (Foucault, gyrocompassing) bends the single-channel law by ~1 %
    assert dn[-1] == pytest.approx(pred[-1], rel=0.03)
    late = t > 1200
    assert np.max(np.abs(dn[late] - pred[late]) / np.abs(pred[late])) < 0.05


def test_corrected_mode_steady_state_matches_the_loop() -> None:
    """Paper's loop, triple pole at −ω0: δS_ss = −ε g/ω0³ and tilt α_ss = 2ε/ω0 (MODEL.md §3)."""
    eps = 0.01 * DEG_PER_H_TO_RAD_PER_S
    w0 = 3e-3
    cfg = _quiet(
        duration_s=3600,
        gyro_bias_deg_per_h=(0.0, 0.01, 0.0),
        mode="corrected",
        omega0_radps=w0,
        gnss_rate_hz=1.0,
    )
    f = simulate(cfg)
    e = f.truth.errors
    _, g, _ = _schuler()
    tail = _t_s(e) > 2400  # 10/ω0 ≈ 55 min… the transient is ~ 3/ω0 = 17 min
    ds = e["dpos_n_m"].to_numpy()[tail]
    assert np.mean(ds) == pytest.approx(-eps * g / w0**3, rel=0.05)
    alpha = -e["tilt_e_rad"].to_numpy()[tail]
    assert np.mean(alpha) == pytest.approx(2 * eps / w0, rel=0.05)
    k1, k2, k3 = f.truth.injected["gains_k1_per_s_k2_per_m_k3_per_s"]  # type: ignore[misc]
    assert (k1, k3) == pytest.approx((2 * w0, w0))
    radius, g, _ = _schuler()
    assert k2 == pytest.approx(1.0 / radius - w0**2 / g, rel=1e-6)


def test_earth_model_errors_act_as_the_paper_says() -> None:
    """Δg acts as a vertical error (damped by baro); ΔR as an equivalent drift −V ΔR/R²."""
    dr = 1000.0
    e = simulate(_quiet(duration_s=3600, radius_error_m=dr)).truth.errors
    radius, _, w_s = _schuler()
    eq_drift = -230.0 * dr / radius**2  # rad/s, acts like an east-axis drift of this size
    t = _t_s(e)
    pred = -radius * eq_drift * (t - np.sin(w_s * t) / w_s)  # ≈ +158 m at 1 h
    # the wrong radius also scales the latitude integration itself: δS ≈ −S ΔR / R ≈ −130 m
    pred = pred - 230.0 * t * dr / radius
    assert pred[-1] == pytest.approx(28.0, abs=1.0)
    assert e["dpos_n_m"].to_numpy()[-1] == pytest.approx(pred[-1], abs=3.0)
    g_err = simulate(_quiet(duration_s=1200, gravity_error_mps2=1e-3)).truth.errors
    assert np.abs(g_err["dpos_d_m"].to_numpy()).max() < 50.0  # baro loop bounds it


def test_turns_are_coordinated_with_limited_roll_rate() -> None:
    cfg = SimConfig(profile="racetrack", duration_s=1500, imu_rate_hz=20, ins_rate_hz=20)
    traj = simulate(cfg.without_errors()).truth.trajectory
    roll = traj["roll_rad"].to_numpy()
    assert np.degrees(roll.max()) == pytest.approx(31.5, abs=0.5)
    roll_rate = np.degrees(np.diff(roll)) * 20
    assert np.abs(roll_rate).max() <= 5.0 + 1e-6
    assert np.abs(traj["fsp_b_y_mps2"].to_numpy()).max() < 0.05  # no side force
    yaw = np.unwrap(traj["yaw_rad"].to_numpy())
    turned = np.degrees(yaw[-1] - yaw[0])
    assert turned == pytest.approx(360.0, abs=0.5)  # two 180° turns in 25 min
    yaw_rate = np.degrees(np.diff(yaw)) * 20
    assert yaw_rate.max() == pytest.approx(1.5, rel=0.01)
    # level flight in the turns: the body z specific force carries g / cos φ
    i = int(np.argmax(roll))
    assert -traj["fsp_b_z_mps2"].iloc[i] == pytest.approx(9.81 / np.cos(roll[i]), rel=0.01)


def test_an148_profile_shape() -> None:
    """Default An-148 flight: ground, climb to 10.6 km, test pattern with turns, landing."""
    cfg = SimConfig(profile="an148", imu_rate_hz=10, ins_rate_hz=1, seed=2).without_errors()
    traj = simulate(cfg).truth.trajectory
    assert cfg.duration_s == 9000.0
    phases = traj["phase"].to_numpy()
    assert set(phases) == {"ground", "climb", "cruise", "turn", "descent"}
    speed = np.hypot(traj["vel_n_mps"].to_numpy(), traj["vel_e_mps"].to_numpy())
    alt = traj["alt_m"].to_numpy()
    assert speed[0] == 0.0 and speed[-1] == pytest.approx(0.0, abs=1e-9)
    assert alt[0] == cfg.ground_alt_m and alt[-1] == pytest.approx(cfg.ground_alt_m, abs=0.01)
    assert alt.max() == pytest.approx(cfg.cruise_alt_m, abs=1.0)
    assert speed.max() == pytest.approx(cfg.speed_mps, abs=1e-6)
    pitch = np.degrees(traj["pitch_rad"].to_numpy())
    assert pitch.max() < 12.0 and pitch.min() > -5.0
    yaw = np.degrees(np.unwrap(traj["yaw_rad"].to_numpy()))
    turns = np.abs(np.diff(yaw)).sum()
    assert turns > 4 * 180 + 4 * 90 + 2 * 45  # racetrack, box and dog-leg at least once


def test_corrected_mode_with_lever_arm_is_exact_without_errors() -> None:
    cfg = SimConfig(
        profile="racetrack", duration_s=1200, imu_rate_hz=20, ins_rate_hz=10, gnss_rate_hz=5,
        mode="corrected", omega0_radps=2e-3, lever_arm_b_m=(5.0, -1.0, -2.0),
    ).without_errors()  # fmt: skip
    e = simulate(cfg).truth.errors
    assert np.abs(e[["dpos_n_m", "dpos_e_m", "dpos_d_m"]].to_numpy()).max() < 1e-4
    assert np.abs(e[["tilt_n_rad", "tilt_e_rad", "tilt_d_rad"]].to_numpy()).max() < 1e-10


def test_truth_imu_holds_earth_rate_gravity_and_transport_rate() -> None:
    """Stationary: rate_b = C_bn ω_ie, f_b = C_bn (0, 0, −g). Level cruise north: + transport."""
    from navbase import rotation

    cfg = SimConfig(profile="an148", duration_s=900, imu_rate_hz=20, ins_rate_hz=20)
    traj = simulate(cfg.without_errors()).truth.trajectory
    still = traj.iloc[5:1000]  # ground alignment: the first 60 s … (stationary, level, north)
    lat = np.radians(still["lat_deg"].to_numpy())
    alt = still["alt_m"].to_numpy()
    q = still[["q_nb_w", "q_nb_x", "q_nb_y", "q_nb_z"]].to_numpy()
    w_b = rotation.rotate(rotation.conjugate(q), earth.earth_rate_ned_radps(lat))
    rate = still[["rate_b_x_radps", "rate_b_y_radps", "rate_b_z_radps"]].to_numpy()
    assert np.abs(rate - w_b).max() < 1e-12
    g_n = np.zeros((len(lat), 3))
    g_n[:, 2] = -earth.gravity_second_order_mps2(lat, alt)
    fsp = still[["fsp_b_x_mps2", "fsp_b_y_mps2", "fsp_b_z_mps2"]].to_numpy()
    assert np.abs(fsp - rotation.rotate(rotation.conjugate(q), g_n)).max() < 1e-9

    cruise = simulate(_quiet(duration_s=120, imu_rate_hz=20, ins_rate_hz=20)).truth.trajectory
    prev, row = cruise.iloc[999], cruise.iloc[1000]  # row's rate: the step from prev to row
    lat1, alt1 = np.radians(prev["lat_deg"]), prev["alt_m"]
    r_m, _ = earth.radii_m(np.array(lat1))
    w_n = earth.earth_rate_ned_radps(np.array(lat1)) + np.array([0.0, -230.0 / (r_m + alt1), 0.0])
    q1 = prev[["q_nb_w", "q_nb_x", "q_nb_y", "q_nb_z"]].to_numpy(np.float64)
    expect = rotation.rotate(rotation.conjugate(q1), w_n)
    got = row[["rate_b_x_radps", "rate_b_y_radps", "rate_b_z_radps"]].to_numpy(np.float64)
    assert np.abs(got - expect).max() < 1e-11
