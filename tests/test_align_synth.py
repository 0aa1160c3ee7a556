"""Synthetic flights for the align tests: an exact kinematic trajectory with turns and climbs.

The truth is analytic in a plane tangent to the Earth at the origin (straight legs and
constant-rate turns, a gentle altitude wave), mapped exactly to WGS-84, so it can be
evaluated at any instant. INS and GNSS streams sample it on their own clocks, with known
injected INS errors, reference noise, rejected epochs, an outage and optional INS gaps.
The tests at the bottom check the builder itself.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation

from align.geodesy import C_en_from_latlon, ecef_from_llh, ecef_from_ned_vec, llh_from_ecef
from align.timesys import gps_ns_from_utc_fields, leaps_between_gps, utc_ns_from_gps_ns
from ingest import ClockKind, ClockLink, FlightLog, Role, SourceInfo, Stream
from navbase.units import DEG_TO_RAD, G0_MPS2

T_START_GPS_NS = gps_ns_from_utc_fields(2024, 5, 17, 9, 30, 0)


@dataclass(frozen=True)
class Track:
    """Straight legs and turns at constant speed; segments (duration s, turn rate rad/s)."""

    speed_mps: float = 120.0
    lat0_deg: float = 50.0
    lon0_deg: float = 10.0
    h0_m: float = 3000.0
    heading0_rad: float = 0.3
    segments: tuple[tuple[float, float], ...] = (
        (40.0, 0.0),
        (60.0, 0.05),  # 172° turn right
        (50.0, 0.0),
        (30.0, -0.06),
        (40.0, 0.0),
        (63.0, 0.05),
        (60.0, 0.0),
        (45.0, -0.07),
    ) * 6
    climb_amp_m: float = 60.0
    climb_period_s: float = 200.0

    def _tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        t0 = [0.0]
        psi0 = [self.heading0_rad]
        p0 = [np.zeros(2)]
        for dur, w in self.segments:
            psi, p = psi0[-1], p0[-1]
            p0.append(p + self._disp(dur, w, psi))
            psi0.append(psi + w * dur)
            t0.append(t0[-1] + dur)
        return np.array(t0), np.array(psi0), np.array(p0), np.array([w for _, w in self.segments])

    def _disp(self, t: np.ndarray | float, w: float, psi: np.ndarray | float) -> np.ndarray:
        v = self.speed_mps
        t = np.asarray(t, float)
        if w == 0.0:
            return np.stack([v * t * np.cos(psi), v * t * np.sin(psi)], axis=-1)
        return np.stack(
            [
                v / w * (np.sin(psi + w * t) - np.sin(psi)),
                -v / w * (np.cos(psi + w * t) - np.cos(psi)),
            ],
            axis=-1,
        )

    @property
    def duration_s(self) -> float:
        return float(sum(d for d, _ in self.segments))

    def at(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """Truth at times ``t`` (s since start; the last segment continues past its end)."""
        t0, psi0, p0, w = self._tables()
        k = np.clip(np.searchsorted(t0, t, side="right") - 1, 0, len(w) - 1)
        n = t.shape[0]
        pn = np.zeros((n, 2))
        wk = w[k]
        dt = t - t0[k]
        for wv in np.unique(wk):
            m = wk == wv
            pn[m] = p0[k[m]] + self._disp(dt[m], float(wv), psi0[k[m]])
        psi = psi0[k] + wk * dt
        v = self.speed_mps
        om = 2 * np.pi / self.climb_period_s
        down = -self.climb_amp_m * np.sin(om * t)
        vd = -self.climb_amp_m * om * np.cos(om * t)
        p_local = np.stack([pn[:, 0], pn[:, 1], down], axis=1)
        v_local = np.stack([v * np.cos(psi), v * np.sin(psi), vd], axis=1)
        llh0 = np.array([[self.lat0_deg * DEG_TO_RAD, self.lon0_deg * DEG_TO_RAD, self.h0_m]])
        C0 = C_en_from_latlon(llh0[:, 0], llh0[:, 1])
        x = ecef_from_llh(llh0) + ecef_from_ned_vec(np.repeat(C0, n, 0), p_local)
        llh = llh_from_ecef(x)
        C = C_en_from_latlon(llh[:, 0], llh[:, 1])
        v_n = np.einsum("nji,nj->ni", C, ecef_from_ned_vec(np.repeat(C0, n, 0), v_local))
        yaw = np.arctan2(v_n[:, 1], v_n[:, 0])
        # roll follows the turn rate with 2-s ramps (the path's turn rate steps, roll does not)
        knots_t = np.repeat(t0[1:-1], 2) + np.tile([-1.0, 1.0], len(t0) - 2)
        knots_w = np.stack([w[:-1], w[1:]], axis=1).ravel()
        w_smooth = np.interp(t, knots_t, knots_w) if len(w) > 1 else wk
        roll = np.arctan(v * w_smooth / G0_MPS2)
        pitch = np.arctan2(-v_n[:, 2], np.hypot(v_n[:, 0], v_n[:, 1]))
        rate_n = np.zeros((n, 3))
        rate_n[:, 2] = wk
        rot = Rotation.from_euler("ZYX", np.stack([yaw, pitch, roll], axis=1))
        rate_b = rot.inv().apply(rate_n)
        return {"llh": llh, "x_e": x, "vel_n": v_n, "rot": rot, "rate_b": rate_b}  # type: ignore[dict-item]


@dataclass
class Scenario:
    """Knobs of a synthetic flight (times in s, lengths in m)."""

    track: Track = field(default_factory=Track)
    duration_s: float = 900.0
    ins_rate_hz: float = 50.0
    gnss_rate_hz: float = 10.0
    offset_s: float = 3.217
    drift_ppm: float = 12.0
    sigma_h_m: float = 0.5
    sigma_v_m: float = 1.0
    sigma_vel_mps: float = 0.05
    outage: tuple[float, float] | None = (300.0, 330.0)
    ins_gap: tuple[float, float] | None = None
    bad_fix_every: int = 0  # every k-th epoch gets fix type 1
    lever_arm_b_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    dpos0_ned_m: tuple[float, float, float] = (3.0, -2.0, 1.5)
    dvel0_ned_mps: tuple[float, float, float] = (0.02, -0.03, 0.01)
    ins_clock: ClockKind = ClockKind.UTC
    seed: int = 1
    noise: bool = True
    euler_only: bool = False


@dataclass
class SynthFlight:
    log: FlightLog  # INS + GNSS on separate clocks (or as asked)
    scenario: Scenario
    t_mid_gps_ns: int
    truth_dpos_ned_m: np.ndarray  # at the GNSS epochs (before noise)
    truth_dvel_ned_mps: np.ndarray
    gnss_t_gps_ns: np.ndarray

    def truth_at(self, t_gps_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Injected INS errors (dpos NED m, dvel NED m/s) at reference epochs ``t_gps_ns``."""
        idx = np.searchsorted(self.gnss_t_gps_ns, t_gps_ns)
        assert np.array_equal(self.gnss_t_gps_ns[idx], t_gps_ns)
        return self.truth_dpos_ned_m[idx], self.truth_dvel_ned_mps[idx]

    def true_t_ref_ns(self, t_ins_gps_ns: np.ndarray) -> np.ndarray:
        """The injected relation applied to INS timestamps (after leap conversion)."""
        sc = self.scenario
        x = (t_ins_gps_ns - self.t_mid_gps_ns) / 1e9
        out: np.ndarray = t_ins_gps_ns + np.round(
            (sc.offset_s + sc.drift_ppm * 1e-6 * x) * 1e9
        ).astype(np.int64)
        return out


def _ins_errors(sc: Scenario, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Injected INS errors (NED) at true times ``t`` (s): constant + ramp, consistent."""
    v0 = np.array(sc.dvel0_ned_mps)
    p0 = np.array(sc.dpos0_ned_m)
    dvel = np.broadcast_to(v0, (t.shape[0], 3)).copy()
    dpos = p0 + t[:, None] * v0
    return dpos, dvel


def _offset_llh(x_e: np.ndarray, llh: np.ndarray, d_n: np.ndarray) -> np.ndarray:
    C = C_en_from_latlon(llh[:, 0], llh[:, 1])
    return llh_from_ecef(x_e + ecef_from_ned_vec(C, d_n))


def make_flight(sc: Scenario, start_gps_ns: int = T_START_GPS_NS) -> SynthFlight:
    """Build INS and GNSS streams for ``sc`` (see module docstring).

    The INS samples are regular on its clock (after conversion to GPS time). On a UTC clock,
    samples inside an inserted leap second (23:59:60, which POSIX cannot stamp) are left out,
    as a recorder whose POSIX clock repeats that second would have them dropped by ingest.
    """
    rng = np.random.default_rng(sc.seed)
    tr = sc.track
    T0 = start_gps_ns
    # --- INS: regular on its own clock --------------------------------------------------------
    n_ins = int(sc.duration_s * sc.ins_rate_hz) + 1
    t_ins_gps = T0 + np.round(np.arange(n_ins) / sc.ins_rate_hz * 1e9).astype(np.int64)
    t_mid = int(t_ins_gps[0] + (t_ins_gps[-1] - t_ins_gps[0]) // 2)
    x = (t_ins_gps - t_mid) / 1e9
    t_true_ns = t_ins_gps + np.round((sc.offset_s + sc.drift_ppm * 1e-6 * x) * 1e9).astype(np.int64)
    tt = (t_true_ns - T0) / 1e9 + 20.0  # 20 s into the track
    s = tr.at(tt)
    dpos, dvel = _ins_errors(sc, tt)
    llh = _offset_llh(s["x_e"], s["llh"], dpos)
    vel = s["vel_n"] + dvel
    rot: Rotation = s["rot"]  # type: ignore[assignment]
    q = rot.as_quat(scalar_first=True)
    eul = rot.as_euler("ZYX")
    ins_df = pd.DataFrame(
        {
            "lat_deg": llh[:, 0] / DEG_TO_RAD,
            "lon_deg": llh[:, 1] / DEG_TO_RAD,
            "alt_m": llh[:, 2],
            "vel_n_mps": vel[:, 0],
            "vel_e_mps": vel[:, 1],
            "vel_d_mps": vel[:, 2],
            "roll_rad": eul[:, 2],
            "pitch_rad": eul[:, 1],
            "yaw_rad": eul[:, 0],
            "rate_b_x_radps": s["rate_b"][:, 0],
            "rate_b_y_radps": s["rate_b"][:, 1],
            "rate_b_z_radps": s["rate_b"][:, 2],
        }
    )
    if not sc.euler_only:
        for i, c in enumerate(("q_nb_w", "q_nb_x", "q_nb_y", "q_nb_z")):
            ins_df[c] = q[:, i]
    links: tuple[ClockLink, ...] = ()
    if sc.ins_clock == ClockKind.UTC:
        t_own = utc_ns_from_gps_ns(t_ins_gps)
        clock_id = "ins.bin:utc"
        in_leap = np.zeros(n_ins, bool)
        for leap in leaps_between_gps(int(t_ins_gps[0]), int(t_ins_gps[-1]) + 1_000_000_000):
            in_leap |= (t_ins_gps >= leap - 1_000_000_000) & (t_ins_gps < leap)
    elif sc.ins_clock == ClockKind.GPS:
        t_own, clock_id = t_ins_gps, "ins.bin:gps"
    else:  # BOOT with no link: only the motion can place it
        t_own = t_ins_gps - T0 + 7_000_000_000
        clock_id = "ins.bin:boot"
    ins_df.insert(0, "t_ns", t_own.astype(np.int64))
    if sc.ins_clock == ClockKind.UTC and in_leap.any():
        ins_df = ins_df.loc[~in_leap].reset_index(drop=True)
        tt = tt[~in_leap]
    if sc.ins_gap is not None:
        a, b = sc.ins_gap
        keep = ~((tt - 20.0 >= a) & (tt - 20.0 < b))
        ins_df = ins_df.loc[keep].reset_index(drop=True)
    ins = Stream(Role.INS, ins_df, sc.ins_clock, clock_id, "SYNTH_INS")
    # --- GNSS: regular on GPS time -------------------------------------------------------------
    n_g = int(sc.duration_s * sc.gnss_rate_hz)
    t_g = T0 + 500_000_000 + np.round(np.arange(n_g) / sc.gnss_rate_hz * 1e9).astype(np.int64)
    tg = (t_g - T0) / 1e9 + 20.0
    g = tr.at(tg)
    rot_g: Rotation = g["rot"]  # type: ignore[assignment]
    lever = np.array(sc.lever_arm_b_m)
    C_nb = rot_g.as_matrix()
    ant_n = np.einsum("nij,j->ni", C_nb, lever)
    ant_v = np.einsum("nij,nj->ni", C_nb, np.cross(g["rate_b"], lever))
    noise_p = np.zeros((n_g, 3))
    noise_v = np.zeros((n_g, 3))
    if sc.noise:
        noise_p = rng.normal(size=(n_g, 3)) * [sc.sigma_h_m, sc.sigma_h_m, sc.sigma_v_m]
        noise_v = rng.normal(size=(n_g, 3)) * sc.sigma_vel_mps
    llh_g = _offset_llh(g["x_e"], g["llh"], ant_n + noise_p)
    vel_g = g["vel_n"] + ant_v + noise_v
    fix = np.full(n_g, 3)
    if sc.bad_fix_every:
        fix[:: sc.bad_fix_every] = 1
    gdf = pd.DataFrame(
        {
            "t_ns": t_g,
            "lat_deg": llh_g[:, 0] / DEG_TO_RAD,
            "lon_deg": llh_g[:, 1] / DEG_TO_RAD,
            "alt_m": llh_g[:, 2],
            "fix_type": fix,
            "vel_n_mps": vel_g[:, 0],
            "vel_e_mps": vel_g[:, 1],
            "vel_d_mps": vel_g[:, 2],
            "sigma_h_m": sc.sigma_h_m,
            "sigma_v_m": sc.sigma_v_m,
            "sigma_vel_mps": sc.sigma_vel_mps,
            "num_sats": 12,
        }
    )
    dpos_g, dvel_g = _ins_errors(sc, tg)
    if sc.outage is not None:
        a, b = sc.outage
        keep = ~((tg - 20.0 >= a) & (tg - 20.0 < b))
        gdf = gdf.loc[keep].reset_index(drop=True)
        dpos_g, dvel_g, t_g = dpos_g[keep], dvel_g[keep], t_g[keep]
    gnss = Stream(Role.GNSS, gdf, ClockKind.GPS, "ref.ubx:gps", "SYNTH_GNSS")
    src = (
        SourceInfo("ins.bin", "synthetic", 0, sc.duration_s, {"SYNTH_INS": len(ins_df)}),
        SourceInfo("ref.ubx", "synthetic", 0, sc.duration_s, {"SYNTH_GNSS": len(gdf)}),
    )
    log = FlightLog(ins=ins, gnss=gnss, imu=None, sources=src, clock_links=links)
    return SynthFlight(log, sc, t_mid, dpos_g, dvel_g, t_g)


# ---- checks of the builder itself ----------------------------------------------------------


def test_track_velocity_is_derivative_of_position() -> None:
    tr = Track()
    t = np.linspace(1.0, 700.0, 300)
    h = 1e-3
    a, b = tr.at(t - h), tr.at(t + h)
    v_num = np.einsum(
        "nji,nj->ni",
        C_en_from_latlon(tr.at(t)["llh"][:, 0], tr.at(t)["llh"][:, 1]),
        (b["x_e"] - a["x_e"]) / (2 * h),
    )
    assert np.max(np.abs(v_num - tr.at(t)["vel_n"])) < 1e-4


def test_flight_streams_have_the_stated_shape() -> None:
    f = make_flight(Scenario(duration_s=120.0, outage=None))
    assert f.log.ins is not None and f.log.gnss is not None
    assert len(f.log.ins) == 120 * 50 + 1
    assert len(f.log.gnss) == 1200
    assert np.all(np.diff(f.log.ins.t_ns) > 0)
