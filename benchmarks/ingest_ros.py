"""Benchmark: ingest a ~1,000,000-message ROS 2 bag (mostly IMU) vs a rosbags baseline.

Run on demand (not in CI)::

    .venv/bin/python benchmarks/ingest_ros.py [--messages 1000000] [--storage sqlite3|mcap]

Writes a bag with :func:`ingest.ros.write.bag2.write` (IMU at 100 Hz, INS at 2 Hz on three topics,
GNSS at 1 Hz on two topics), then, each in a fresh subprocess so that peak memory (max
RSS) is comparable, (a) ``ingest.read_log`` on it and (b) the baseline: rosbags'
``AnyReader`` iterating every message and deserialising it (``reader.deserialize``), doing
nothing else. Prints messages/s, wall time and peak RSS of both, and their ratios.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

IMU_HZ, INS_HZ, GNSS_HZ = 100, 2, 1


def synth(n_messages: int) -> object:
    """A FlightLog with about ``n_messages`` ROS messages once written."""
    from ingest import AltitudeDatum, ClockKind, FlightLog, Role, Stream
    from ingest.ros.convert import euler_to_quat_nb

    per_s = IMU_HZ + 3 * INS_HZ + 2 * GNSS_HZ
    dur_s = n_messages // per_s
    rng = np.random.default_rng(7)
    t0 = 1_700_000_000 * 10**9

    def times(hz: int) -> np.ndarray:
        return t0 + np.arange(dur_s * hz, dtype=np.int64) * (10**9 // hz)

    ti, tn, tg = times(IMU_HZ), times(INS_HZ), times(GNSS_HZ)
    imu = pd.DataFrame(
        {
            "t_ns": ti,
            **{f"gyro_b_{a}_radps": rng.normal(0, 0.01, len(ti)) for a in "xyz"},
            **{f"accel_b_{a}_mps2": rng.normal(0, 0.1, len(ti)) for a in "xyz"},
        }
    )
    n = len(tn)
    rpy = np.stack([rng.normal(0, 0.05, n), rng.normal(0, 0.05, n), rng.uniform(-3, 3, n)], 1)
    q = euler_to_quat_nb(rpy)
    ins = pd.DataFrame(
        {
            "t_ns": tn,
            "lat_deg": 45 + rng.normal(0, 1e-3, n),
            "lon_deg": 7 + rng.normal(0, 1e-3, n),
            "alt_m": 1000 + rng.normal(0, 5, n),
            **{f"vel_{c}_mps": rng.normal(0, 100, n) for c in "ned"},
            **{f"q_nb_{c}": q[:, i] for i, c in enumerate("wxyz")},
        }
    )
    m = len(tg)
    gnss = pd.DataFrame(
        {
            "t_ns": tg,
            "lat_deg": 45 + rng.normal(0, 1e-3, m),
            "lon_deg": 7 + rng.normal(0, 1e-3, m),
            "alt_m": 1000 + rng.normal(0, 5, m),
            "fix_type": np.full(m, 3, dtype=np.int64),
            **{f"vel_{c}_mps": rng.normal(0, 100, m) for c in "ned"},
            "sigma_h_m": np.full(m, 1.0),
            "sigma_v_m": np.full(m, 2.0),
            "sigma_vel_mps": np.full(m, 0.1),
        }
    )
    return FlightLog(
        Stream(Role.INS, ins, ClockKind.GPS, "bench:gps", "bench", AltitudeDatum.ELLIPSOID),
        Stream(Role.GNSS, gnss, ClockKind.GPS, "bench:gps", "bench", AltitudeDatum.ELLIPSOID),
        Stream(Role.IMU, imu, ClockKind.GPS, "bench:gps", "bench"),
        (),
    )


def _peak_rss_mib() -> float:
    """This process's peak resident memory (VmHWM; reset at exec, unlike ru_maxrss)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _child(mode: str, path: str, arg: str) -> None:
    """Run one step in this (fresh) process and print one JSON line of figures."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from ingest import read_log
    from ingest.ros.write import bag2 as ros2

    rss0 = _peak_rss_mib()
    t, c0 = time.perf_counter(), time.process_time()
    count = 0
    if mode == "write":
        log = synth(int(arg.split(":")[0]))
        rss0 = _peak_rss_mib()  # the synthetic FlightLog is not the writer's cost
        t, c0 = time.perf_counter(), time.process_time()
        ros2.write(log, Path(path), storage=arg.split(":")[1])  # type: ignore[arg-type]
        count = sum(len(s) for s in (log.ins, log.gnss, log.imu) if s is not None)
    elif mode == "navcert":
        got = read_log(Path(path))
        count = sum(got.sources[0].messages.values())
    else:
        with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
            for conn, _, raw in r.messages():
                r.deserialize(raw, conn.msgtype)
                count += 1
    figures = {
        "messages": count,
        "seconds": time.perf_counter() - t,
        "cpu_s": time.process_time() - c0,
        "rss_mib": _peak_rss_mib(),
        "rss_before_mib": rss0,
    }
    print(json.dumps(figures))


def _run(mode: str, path: Path, arg: str = "") -> dict[str, float]:
    out = subprocess.run(
        [sys.executable, __file__, "--child", mode, str(path), arg],
        check=True,
        capture_output=True,
        text=True,
    )
    result: dict[str, float] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--messages", type=int, default=1_000_000)
    ap.add_argument("--storage", choices=["sqlite3", "mcap"], default="sqlite3")
    ap.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        _child(*args.child)
        return
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench_bag"
        w = _run("write", path, f"{args.messages}:{args.storage}")
        size = sum(p.stat().st_size for p in path.iterdir()) / 2**20
        ours = _run("navcert", path)
        base = _run("baseline", path)
    n = ours["messages"]
    print(f"bag: {n:,.0f} messages, {size:.0f} MiB, storage {args.storage}")
    print(
        f"write (ingest.ros.write.bag2.write): {w['seconds']:.1f} s, "
        f"{n / w['seconds']:,.0f} msg/s, "
        f"{w['rss_mib'] - w['rss_before_mib']:.0f} MiB above the in-memory FlightLog"
    )
    print(f"{'':25s}{'msg/s':>10s}{'wall s':>8s}{'CPU s':>7s}{'peak RSS':>10s}{'imports':>10s}")
    for name, r in (("navcert read_log", ours), ("rosbags AnyReader+deser", base)):
        print(
            f"{name:25s}{r['messages'] / r['seconds']:10,.0f}{r['seconds']:8.1f}"
            f"{r['cpu_s']:7.1f}{r['rss_mib']:8.0f}Mi{r['rss_before_mib']:8.0f}Mi"
        )
    wall = (ours["messages"] / ours["seconds"]) / (base["messages"] / base["seconds"])
    cpu = (ours["messages"] / ours["cpu_s"]) / (base["messages"] / base["cpu_s"])
    print(
        f"ratio navcert/baseline: throughput {wall:.2f}x wall, {cpu:.2f}x CPU (target >= 1); "
        f"peak RSS {ours['rss_mib'] / base['rss_mib']:.2f}x"
    )


if __name__ == "__main__":
    main()
