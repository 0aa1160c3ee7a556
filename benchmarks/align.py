"""Benchmark: align a 3-hour flight (INS 50 Hz, reference 10 Hz) end to end.

Run: ``.venv/bin/python benchmarks/align.py [--hours 3]``. The flight is synthesised directly
as FlightLog arrays: racetrack legs (480 s) with 180° turns at 1.5 °/s, 230 m/s, 10 600 m,
an INS on a UTC recorder clock 4.2 s off with 7 ppm drift, a reference on GPS time with an
outage. The reference is exact (no noise) and the INS has no error, so every difference
should be zero: what is left is the method's own error.

Printed: time and peak memory (tracemalloc) of ``align()``, the clock error, the largest
position/velocity difference; beside a naive baseline measured in the same run (clock given,
lat/lon/alt and Euler angles interpolated with ``np.interp`` component-wise, one
``pymap3d.geodetic2ned`` call per epoch), with the ratios.
"""

from __future__ import annotations

import argparse
import sys
import time
import tracemalloc
from pathlib import Path

# this script is itself named align.py: keep its folder off the path so that ``align`` is the
# package, and put the repository on it
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
sys.path.insert(0, str(_HERE.parent))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pymap3d  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from align import AlignOptions, align, gps_ns_from_utc_fields, utc_ns_from_gps_ns  # noqa: E402  # noqa: E402
from align.geodesy import (  # noqa: E402
    C_en_from_latlon,
    ecef_from_llh,
    ecef_from_ned_vec,
    llh_from_ecef,
)
from ingest import ClockKind, FlightLog, Role, SourceInfo, Stream  # noqa: E402
from navbase.units import DEG_TO_RAD, G0_MPS2  # noqa: E402

V, LEG_S, RATE = 230.0, 480.0, 1.5 * DEG_TO_RAD
OFFSET_S, DRIFT_PPM = 4.2, 7.0


def _heading(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Heading (rad) and turn rate (rad/s) of a racetrack: leg, 180° turn, leg, 180° turn."""
    turn_s = np.pi / RATE
    period = 2 * (LEG_S + turn_s)
    ph = np.mod(t, period)
    n = np.floor(t / period)
    psi = (
        np.select(
            [ph < LEG_S, ph < LEG_S + turn_s, ph < 2 * LEG_S + turn_s],
            [0.0, (ph - LEG_S) * RATE, np.pi],
            np.pi + (ph - 2 * LEG_S - turn_s) * RATE,
        )
        + n * 2 * np.pi
    )
    rate = np.where((ph >= LEG_S) & (ph < LEG_S + turn_s), RATE, 0.0)
    rate = np.where(ph >= 2 * LEG_S + turn_s, RATE, rate)
    return psi, rate


def _disp(t: np.ndarray) -> np.ndarray:
    """Exact local-plane displacement (N, E) of the racetrack at times ``t``."""
    turn_s = np.pi / RATE
    period = 2 * (LEG_S + turn_s)
    r = V / RATE
    ph = np.mod(t, period)
    out = np.zeros((t.shape[0], 2))
    a = ph < LEG_S
    out[a, 0] = V * ph[a]
    b = (ph >= LEG_S) & (ph < LEG_S + turn_s)
    th = (ph[b] - LEG_S) * RATE
    out[b] = np.stack([V * LEG_S + r * np.sin(th), r * (1 - np.cos(th))], 1)
    c = (ph >= LEG_S + turn_s) & (ph < 2 * LEG_S + turn_s)
    out[c] = np.stack([V * LEG_S - V * (ph[c] - LEG_S - turn_s), np.full(int(c.sum()), 2 * r)], 1)
    d = ph >= 2 * LEG_S + turn_s
    th = (ph[d] - 2 * LEG_S - turn_s) * RATE
    out[d] = np.stack([-r * np.sin(th), r * (1 + np.cos(th))], 1)
    return out


def truth(t: np.ndarray) -> dict[str, np.ndarray]:
    psi, rate = _heading(t)
    p = _disp(t)
    n = t.shape[0]
    llh0 = np.array([[50 * DEG_TO_RAD, 30 * DEG_TO_RAD, 10_600.0]])
    C0 = np.repeat(C_en_from_latlon(llh0[:, 0], llh0[:, 1]), n, 0)
    x = ecef_from_llh(llh0) + ecef_from_ned_vec(C0, np.stack([p[:, 0], p[:, 1], np.zeros(n)], 1))
    llh = llh_from_ecef(x)
    v_loc = np.stack([V * np.cos(psi), V * np.sin(psi), np.zeros(n)], 1)
    C = C_en_from_latlon(llh[:, 0], llh[:, 1])
    v_n = np.einsum("nji,nj->ni", C, ecef_from_ned_vec(C0, v_loc))
    yaw = np.arctan2(v_n[:, 1], v_n[:, 0])
    roll = np.arctan(V * rate / G0_MPS2)
    pitch = np.arctan2(-v_n[:, 2], np.hypot(v_n[:, 0], v_n[:, 1]))
    return {"llh": llh, "vel": v_n, "euler": np.stack([yaw, pitch, roll], 1)}


def make_log(hours: float) -> tuple[FlightLog, int]:
    t0 = gps_ns_from_utc_fields(2025, 3, 4, 8, 0, 0)
    dur = hours * 3600.0
    t_ins = t0 + np.round(np.arange(0, dur, 0.02) * 1e9).astype(np.int64)  # INS clock as GPS
    mid = int(t_ins[0] + (t_ins[-1] - t_ins[0]) // 2)
    true_ns = t_ins + np.round((OFFSET_S + DRIFT_PPM * 1e-6 * (t_ins - mid) / 1e9) * 1e9).astype(
        np.int64
    )
    s = truth((true_ns - t0) / 1e9)
    q = Rotation.from_euler("ZYX", s["euler"]).as_quat(scalar_first=True)
    ins = pd.DataFrame(
        {
            "t_ns": utc_ns_from_gps_ns(t_ins),
            "lat_deg": s["llh"][:, 0] / DEG_TO_RAD,
            "lon_deg": s["llh"][:, 1] / DEG_TO_RAD,
            "alt_m": s["llh"][:, 2],
            "vel_n_mps": s["vel"][:, 0],
            "vel_e_mps": s["vel"][:, 1],
            "vel_d_mps": s["vel"][:, 2],
            "roll_rad": s["euler"][:, 2],
            "pitch_rad": s["euler"][:, 1],
            "yaw_rad": s["euler"][:, 0],
            "q_nb_w": q[:, 0],
            "q_nb_x": q[:, 1],
            "q_nb_y": q[:, 2],
            "q_nb_z": q[:, 3],
        }
    )
    t_g = t0 + 30 * 10**9 + np.round(np.arange(0, dur - 60, 0.1) * 1e9).astype(np.int64)
    rel = (t_g - t0) / 1e9
    keep = ~((rel > 3000) & (rel < 3060))  # a 60 s outage
    t_g = t_g[keep]
    g = truth((t_g - t0) / 1e9)
    gnss = pd.DataFrame(
        {
            "t_ns": t_g,
            "lat_deg": g["llh"][:, 0] / DEG_TO_RAD,
            "lon_deg": g["llh"][:, 1] / DEG_TO_RAD,
            "alt_m": g["llh"][:, 2],
            "fix_type": 3,
            "vel_n_mps": g["vel"][:, 0],
            "vel_e_mps": g["vel"][:, 1],
            "vel_d_mps": g["vel"][:, 2],
            "sigma_h_m": 0.5,
            "sigma_v_m": 1.0,
            "sigma_vel_mps": 0.05,
        }
    )
    src = (SourceInfo("ins", "synthetic", 0, dur, {}), SourceInfo("ref", "synthetic", 0, dur, {}))
    log = FlightLog(
        Stream(Role.INS, ins, ClockKind.UTC, "ins:utc", "INS"),
        Stream(Role.GNSS, gnss, ClockKind.GPS, "ref:gps", "GNSS"),
        None,
        src,
    )
    return log, mid


def naive(log: FlightLog, offset_s: float) -> np.ndarray:
    """Baseline: np.interp on lat/lon/alt, one pymap3d.geodetic2ned call per epoch."""
    assert log.ins is not None and log.gnss is not None
    ti = (log.ins.t_ns + 18 * 10**9 - 315_964_800 * 10**9 + round(offset_s * 1e9)) / 1e9
    tg = log.gnss.t_ns / 1e9
    d, g = log.ins.data, log.gnss.data
    lat = np.interp(tg, ti, d["lat_deg"])
    lon = np.interp(tg, ti, d["lon_deg"])
    alt = np.interp(tg, ti, d["alt_m"])
    _yaw = np.interp(tg, ti, d["yaw_rad"])  # Euler angles component-wise (wraps at ±180°)
    glat, glon, galt = g["lat_deg"].to_numpy(), g["lon_deg"].to_numpy(), g["alt_m"].to_numpy()
    out = np.empty((tg.shape[0], 3))
    for i in range(tg.shape[0]):
        out[i] = pymap3d.geodetic2ned(lat[i], lon[i], alt[i], glat[i], glon[i], galt[i])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=3.0)
    args = ap.parse_args()
    t = time.perf_counter()
    log, mid = make_log(args.hours)
    assert log.ins is not None and log.gnss is not None
    print(
        f"flight: {args.hours:g} h, INS {len(log.ins)} samples (50 Hz), reference "
        f"{len(log.gnss)} epochs (10 Hz); synthesised in {time.perf_counter() - t:.1f} s"
    )

    runs = []
    for _ in range(3):  # best of 3: the machine may be shared
        t = time.perf_counter()
        pair = align(log, AlignOptions())
        runs.append(time.perf_counter() - t)
    t_align = min(runs)
    tracemalloc.start()
    align(log, AlignOptions())
    peak_align = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    c = pair.clock
    ins_gps = pair.ins_full["t_gps_ns"].to_numpy()
    nominal = log.ins.t_ns + 18 * 10**9 - 315_964_800 * 10**9
    true = nominal + np.round((OFFSET_S + DRIFT_PPM * 1e-6 * (nominal - mid) / 1e9) * 1e9)
    clock_err_ms = float(np.max(np.abs(ins_gps - true))) / 1e6
    v = pair.valid
    dpos = float(np.max(np.abs(pair.dpos_ned_m[v])))
    dvel = float(np.max(np.abs(pair.dvel_ned_mps[v])))

    runs_b = []
    for _ in range(3):
        t = time.perf_counter()
        base = naive(log, OFFSET_S)
        runs_b.append(time.perf_counter() - t)
    t_naive = min(runs_b)
    tracemalloc.start()
    naive(log, OFFSET_S)
    peak_naive = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    inside = np.isfinite(base).all(axis=1)
    dpos_naive = float(np.max(np.abs(base[inside])))

    print(
        f"align():  {t_align:6.2f} s best of 3, median {sorted(runs)[1]:.2f} s (target < 2 s); "
        f"peak {peak_align / 2**20:.1f} MiB"
    )
    print(
        f"          clock {c.method}: offset {c.offset_s:+.4f} s ± {c.sigma_offset_s * 1e3:.3f} "
        f"ms, drift {c.drift_ppm:+.2f} ± {c.sigma_drift_ppm:.2f} ppm (true {OFFSET_S:+.4f} s, "
        f"{DRIFT_PPM:+.2f} ppm); worst INS-sample clock error {clock_err_ms:.3f} ms"
    )
    print(
        f"          largest |dpos| {dpos * 1e3:.3f} mm, |dvel| {dvel * 1e3:.1f} mm/s over "
        f"{int(v.sum())} valid epochs, {len(pair.gaps)} gap(s); exact data, so 0 but for the "
        "linear velocity interpolation at the synthetic turn-rate steps (≤ Δt·Δa/4 = 34 mm/s)"
    )
    print(
        f"baseline: {t_naive:6.2f} s best of 3; peak {peak_naive / 2**20:.1f} MiB (clock given, "
        f"no estimation, no attitude); largest |dpos| {dpos_naive * 1e3:.1f} mm (linear "
        "lat/lon/alt in the turns)"
    )
    print(
        f"ratios:   time align/baseline {t_align / t_naive:.2f}x, memory align/baseline "
        f"{peak_align / peak_naive:.1f}x, largest position error baseline/align "
        f"{dpos_naive / max(dpos, 1e-9):.0f}x"
    )


if __name__ == "__main__":
    main()
