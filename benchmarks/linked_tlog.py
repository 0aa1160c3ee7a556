"""Benchmark: a 60-min straight northbound ``.tlog`` with linked clocks, clean and damaged.

Run: ``.venv/bin/python benchmarks/linked_tlog.py [--minutes 60] [--out DIR]``. The flight:
``sim`` profile ``straight`` (230 m/s, 10 600 m, 50° N), IMU 50 Hz, INS 10 Hz, reference 5 Hz,
written as one tlog with the ``linked`` clock layout (INS on ``time_boot_ms``, its crystal 20 ppm
fast; SYSTEM_TIME 1 Hz to the autopilot's UTC, 20 ms ahead of the receiver's; GPS_RAW_INT in the
receiver's UTC). Damaged copies (``sim.damage``): cut at 70 %, 5 bursts of 64 random bytes,
the boot clock set back 30 s at mid-file.

Printed, for each copy: the baseline measured in the same run (``align`` with
``AlignOptions(nominal_clock=False)``: the motion alone, as before the nominal relation; on
this flight a refusal), then ``process_flight`` (model ``3d``): the clock method, the drifts
and their determined combinations against the simulator's truth (error / σ), the drifts' σ
against the issue's 0.035 °/h, the warnings naming the damage, and the time taken. Finally a
``navcert batch`` of the four, and what the catalog holds.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np
import pandas as pd

from align import AlignmentError, AlignOptions, align
from ingest import read_log
from navbase.earth import earth_rate_ned_radps, transport_rate_ned_radps
from navbase.units import DEG_TO_RAD, NS_PER_S, RAD_PER_S_TO_DEG_PER_H
from navcert import BatchOptions, ProcessOptions, process_flight, query, run_batch
from sim import (
    SimConfig,
    boot_clock_jump,
    corrupt_bursts,
    simulate,
    truncate,
    write_flight,
)

MAX_SIGMA_DEG_PER_H = 0.035
NAMES = (
    "gyro_drift_n",
    "gyro_drift_e",
    "gyro_drift_n_minus_heading_rate",
    "gyro_drift_e_minus_heading_rate",
)


def truth(d: Path, t_gps_s: np.ndarray) -> dict[str, float]:
    """Flight means [°/h] over the estimate's epochs (see tests/test_process_linked.py)."""
    err = pd.read_parquet(d / "truth_errors.parquet")
    traj = pd.read_parquet(d / "truth_trajectory.parquet")
    rows = np.isin(err["t_gps_ns"].to_numpy(), np.round(t_gps_s * NS_PER_S).astype(np.int64))
    e, tr = err[rows], traj[rows]
    vel = tr[["vel_n_mps", "vel_e_mps", "vel_d_mps"]].to_numpy()
    lat = tr["lat_deg"].to_numpy() * DEG_TO_RAD
    w = earth_rate_ned_radps(lat) + transport_rate_ned_radps(lat, tr["alt_m"].to_numpy(), vel)
    psi, dn, de = (
        e[c].to_numpy() for c in ("tilt_d_rad", "gyro_drift_n_radps", "gyro_drift_e_radps")
    )
    k = RAD_PER_S_TO_DEG_PER_H
    return {
        NAMES[0]: float(dn.mean()) * k,
        NAMES[1]: float(de.mean()) * k,
        NAMES[2]: float(np.mean(dn + w[:, 1] * psi)) * k,
        NAMES[3]: float(np.mean(de - w[:, 0] * psi)) * k,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    out_root = args.out or Path(tempfile.mkdtemp(prefix="navcert_linked_"))
    root, reports = out_root / "archive", out_root / "reports"
    t0 = time.perf_counter()
    cfg = SimConfig(
        profile="straight",
        duration_s=args.minutes * 60,
        seed=7,
        imu_rate_hz=50,
        ins_rate_hz=10,
        gnss_rate_hz=5,
        start_heading_deg=0.0,
        clock_drift_ppm=20.0,
    )
    flight = simulate(cfg)
    write_flight(
        flight,
        root / "clean",
        ("tlog",),
        imu=False,
        tlog_clock="linked",
        system_time_error_s=0.02,
    )
    data = (root / "clean" / "flight.tlog").read_bytes()
    copies = {
        "cut": truncate(data, 0.7),
        "bursts": corrupt_bursts(data, 5, 64, seed=3),
        "jump": boot_clock_jump(data, 0.5, -30.0),
    }
    for name, blob in copies.items():
        (root / name).mkdir(parents=True, exist_ok=True)
        (root / name / "flight.tlog").write_bytes(blob)
    print(
        f"{args.minutes:.0f}-min straight northbound linked tlog in {root} "
        f"({len(data) / 1e6:.1f} MB), simulated and written in {time.perf_counter() - t0:.1f} s"
    )
    for name in ("clean", *copies):
        path = root / name / "flight.tlog"
        print(f"\n== {name}")
        try:
            align(read_log(path), AlignOptions(nominal_clock=False))
            print("  baseline (motion only): aligned")
        except AlignmentError as err:
            print(f"  baseline (motion only): refused: {str(err).split(': ', 1)[1][:110]}…")
        t1 = time.perf_counter()
        out = reports / name
        outcome = process_flight(path, None, out, options=ProcessOptions(model="3d", pdf=False))
        rep = outcome.report
        a = rep["alignment"]
        print(
            f"  report in {time.perf_counter() - t1:.1f} s, overall {outcome.overall}; clock "
            f"{a['method']} {a['ins_to_reference_offset_s']:+.3f} ± {a['sigma_s']:.3f} s"
        )
        t_s = pd.read_parquet(out / "estimate.parquet")["t_gps_s"].to_numpy()
        tr = truth(root / "clean", t_s)
        found = {**rep["estimates"], **rep["derived"]}
        for n in NAMES:
            e = found[n]
            z = (e["value"] - tr[n]) / e["sigma"]
            flag = "" if abs(z) < 3 else "  BEYOND 3σ"
            bound = f" (≤ {MAX_SIGMA_DEG_PER_H})" if n in NAMES[:2] else ""
            print(
                f"  {n:34s} {e['value']:+.4f} ± {e['sigma']:.4f}{bound} °/h, truth "
                f"{tr[n]:+.4f}, error/σ {z:+.2f}{flag}"
            )
        off = rep["derived"].get("clock_offset_refined")
        if off:
            print(
                f"  clock offset refined {off['value']:+.4f} ± {off['sigma']:.4f} s (truth −0.020)"
            )
        kinds = sorted({f"{w['stage']}:{w['kind']}" for w in rep["warnings"]})
        print(f"  warnings: {', '.join(kinds)}")
    t2 = time.perf_counter()
    results = out_root / "results"
    s = run_batch(root, results, BatchOptions(workers=2, model="3d", pdf=False, progress=False))
    _, rows = query(results, "SELECT flight_id, status, overall FROM flights ORDER BY flight_id")
    print(
        f"\nbatch: {s.found} flights found, {len(s.processed)} processed, {len(s.failed)} "
        f"failed, in {time.perf_counter() - t2:.1f} s; catalog: {rows}"
    )


if __name__ == "__main__":
    main()
