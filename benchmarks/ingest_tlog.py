"""Benchmark: ingest a 1,000,000-message .tlog vs pymavlink's recv_match loop (same run).

Generates the log with navcert's writer (HIGHRES_IMU 400 Hz, INS 25 Hz as
GLOBAL_POSITION_INT + ATTITUDE + LOCAL_POSITION_NED, GPS_RAW_INT 5 Hz, HEARTBEAT and
SYSTEM_TIME 1 Hz: about 482 messages/s, a ~35 min flight), then times

* ``ingest.read_log`` (scan every header, decode the used messages, check their CRCs), and
* the baseline: pymavlink ``mavlogfile.recv_match()`` over every message (decodes all),

printing messages/s (untraced runs), peak Python memory (a second, tracemalloc-traced run;
numpy buffers included) and the speed ratio.

    .venv/bin/python benchmarks/ingest_tlog.py [--messages 1000000] [--baseline-messages N]
"""

from __future__ import annotations

import argparse
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

import _path  # noqa: F401  (first: the packages, not the benchmarks of the same names)
import numpy as np
import pandas as pd

from ingest import ClockKind, ClockLink, FlightLog, Role, SourceInfo, Stream, read_log, write_log

IMU_HZ, INS_HZ, GNSS_HZ = 400, 25, 5
MSGS_PER_S = IMU_HZ + 3 * INS_HZ + GNSS_HZ + 2  # + HEARTBEAT + SYSTEM_TIME
T0_NS = 60_000_000_000
BASELINE_MEMORY_MESSAGES = 20_000
UTC0_NS = 1_750_000_000_000_000_000


def synthetic(n_messages: int, seed: int = 0) -> FlightLog:
    """A straight-and-level flight with noisy IMU, sized to about ``n_messages`` messages."""
    rng = np.random.default_rng(seed)
    seconds = n_messages / MSGS_PER_S

    def times(hz: int) -> np.ndarray:
        return T0_NS + np.arange(int(seconds * hz), dtype=np.int64) * (1_000_000_000 // hz)

    t_imu, t_ins, t_g = times(IMU_HZ), times(INS_HZ), times(GNSS_HZ)
    imu = pd.DataFrame(
        {
            "t_ns": t_imu,
            **{f"gyro_b_{a}_radps": 1e-3 * rng.standard_normal(len(t_imu)) for a in "xyz"},
            **{f"accel_b_{a}_mps2": 0.05 * rng.standard_normal(len(t_imu)) for a in "xy"},
            "accel_b_z_mps2": -9.80665 + 0.05 * rng.standard_normal(len(t_imu)),
        }
    )

    def track(t: np.ndarray) -> dict[str, np.ndarray]:
        s = (t - T0_NS) / 1e9
        return {
            "t_ns": t,
            "lat_deg": 45.0 + 200.0 * s / 111_320.0,
            "lon_deg": np.full(len(t), 7.0),
            "alt_m": np.full(len(t), 3000.0),
            "vel_n_mps": np.full(len(t), 200.0),
            "vel_e_mps": np.zeros(len(t)),
        }

    ins = pd.DataFrame(
        {
            **track(t_ins),
            "vel_d_mps": np.zeros(len(t_ins)),
            "roll_rad": 0.01 * rng.standard_normal(len(t_ins)),
            "pitch_rad": 0.01 * rng.standard_normal(len(t_ins)),
            "yaw_rad": np.zeros(len(t_ins)),
        }
    )
    gnss = pd.DataFrame(
        {
            **track(t_g),
            "fix_type": np.full(len(t_g), 3, dtype=np.int64),
            "sigma_h_m": np.full(len(t_g), 1.0),
            "sigma_v_m": np.full(len(t_g), 2.0),
            "sigma_vel_mps": np.full(len(t_g), 0.1),
        }
    )
    gnss["t_ns"] = gnss["t_ns"] - T0_NS + UTC0_NS
    boot = "bench:boot"
    lb = times(1)
    link = ClockLink(boot, ClockKind.BOOT, "utc", ClockKind.UTC, lb, lb - T0_NS + UTC0_NS, "bench")
    return FlightLog(
        ins=Stream(Role.INS, ins, ClockKind.BOOT, boot, "bench"),
        gnss=Stream(Role.GNSS, gnss, ClockKind.UTC, "utc", "bench"),
        imu=Stream(Role.IMU, imu, ClockKind.BOOT, boot, "bench"),
        sources=(SourceInfo("bench", "tlog", 0, seconds, {}),),
        clock_links=(link,),
    )


def timed(fn: Callable[[], Any]) -> tuple[Any, float]:
    """(result, wall seconds) of ``fn()``, without tracing (tracemalloc slows Python code)."""
    t = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t


def peak_mib(fn: Callable[[], Any]) -> float:
    """Peak traced Python memory (MiB, numpy buffers included) during a second run of ``fn``."""
    tracemalloc.start()
    fn()
    peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    return peak


def pymavlink_loop(path: Path, limit: int | None) -> int:
    """The baseline: pymavlink's tlog reader, recv_match() until the end (or ``limit``)."""
    from pymavlink import mavutil

    f = mavutil.mavlogfile(str(path))  # the tlog reader class itself, not mavlink_connection
    n = 0
    while limit is None or n < limit:
        if f.recv_match() is None:
            break
        n += 1
    f.close()
    return n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--messages", type=int, default=1_000_000)
    ap.add_argument(
        "--baseline-messages",
        type=int,
        default=None,
        help="stop the pymavlink loop after this many messages (rate is per message)",
    )
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.tlog"
        log = synthetic(args.messages)
        _, t_write = timed(lambda: write_log(log, path, "tlog"))
        m_write = peak_mib(lambda: write_log(log, path, "tlog"))
        back, t_read = timed(lambda: read_log(path))
        m_read = peak_mib(lambda: read_log(path))
        n_msgs = sum(back.sources[0].messages.values())
        n_base, t_base = timed(lambda: pymavlink_loop(path, args.baseline_messages))
        # the loop streams, so its peak is reached early: trace a prefix only
        m_base = peak_mib(lambda: pymavlink_loop(path, BASELINE_MEMORY_MESSAGES))
        size_mb = path.stat().st_size / 2**20
        print(f"file: {n_msgs:,} messages, {size_mb:.1f} MiB ({back.sources[0].duration_s:.0f} s)")
        print(
            f"write  navcert           {t_write:8.2f} s  {n_msgs / t_write:12,.0f} msg/s  "
            f"peak {m_write:7.1f} MiB"
        )
        print(
            f"read   navcert read_log  {t_read:8.2f} s  {n_msgs / t_read:12,.0f} msg/s  "
            f"peak {m_read:7.1f} MiB"
        )
        print(
            f"read   pymavlink loop    {t_base:8.2f} s  {n_base / t_base:12,.0f} msg/s  "
            f"peak {m_base:7.2f} MiB  ({n_base:,} messages; peak over the first "
            f"{BASELINE_MEMORY_MESSAGES:,})"
        )
        print(f"speed-up vs pymavlink recv_match: {(n_msgs / t_read) / (n_base / t_base):.1f}x")
        counts = {r: len(s) for r in Role if (s := back.stream(r)) is not None}
        print(f"streams read back: {counts}; warnings: {[str(w) for w in back.warnings]}")


if __name__ == "__main__":
    main()
