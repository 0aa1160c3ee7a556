"""Benchmark: navcert's DataFlash reader against pymavlink's plain ``recv_match`` loop.

Generates a ~1,000,000-message .bin with navcert's writer (IMU at 100 Hz, INS at 10 Hz as
XKF1+XKQ+POS+NCF1, GNSS at 5 Hz as GPS+GPA: mostly IMU, as real logs are), then measures in
the same run:

* navcert ``read_log``: wall time, messages/s, peak traced memory (tracemalloc; numpy
  allocations included), next to the file size and the size of the streams it returns;
* navcert's record index alone (no streams kept): its peak memory is bounded by the scan
  chunk, whatever the file size;
* both again with the NumPy scanner only (``NAVCERT_NO_WALK=1``: what a log the compiled walk of
  ``ingest.ardupilot.walk`` gives up on, or a machine without it, costs);
* pymavlink ``DFReader_binary`` + ``recv_match()`` over every message (the baseline), with
  its messages/s and peak traced memory;

and prints the ratio. Run: ``.venv/bin/python benchmarks/ingest_dataflash.py [--messages N]
[--pymavlink-limit N]`` (a limit stops the baseline after N messages; its rate then
leaves out pymavlink's indexing time, which favours pymavlink).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import tempfile
import time
import tracemalloc
from collections.abc import Iterator
from pathlib import Path

import _path  # noqa: F401  (first: the packages, not the benchmarks of the same names)
import numpy as np
import pandas as pd
from pymavlink.DFReader import DFReader_binary

from ingest import ClockKind, FlightLog, Role, Stream, read_log, write_log
from ingest.ardupilot.scan import open_buffer, scan
from ingest.ardupilot.walk import NO_WALK_ENV, available

IMU_HZ, INS_HZ, GNSS_HZ = 100, 10, 5
MSGS_PER_S = IMU_HZ + 4 * INS_HZ + 2 * GNSS_HZ  # IMU; XKF1+XKQ+POS+NCF1; GPS+GPA


def make_log(n_messages: int, seed: int = 0) -> FlightLog:
    """A synthetic flight whose DataFlash file holds about ``n_messages`` data messages."""
    rng = np.random.default_rng(seed)
    dur_s = n_messages / MSGS_PER_S

    def times(hz: int) -> np.ndarray:
        return 1_000_000_000 + np.arange(int(dur_s * hz)) * (1_000_000_000 // hz)

    t_imu, t_ins, t_gnss = times(IMU_HZ), times(INS_HZ), times(GNSS_HZ)
    imu = pd.DataFrame({"t_ns": t_imu})
    for a in "xyz":
        imu[f"gyro_b_{a}_radps"] = rng.normal(0, 0.1, len(t_imu))
        imu[f"accel_b_{a}_mps2"] = rng.normal(0, 1, len(t_imu))
    n = len(t_ins)
    ins = pd.DataFrame(
        {
            "t_ns": t_ins,
            "lat_deg": 50 + np.cumsum(rng.normal(0, 1e-6, n)),
            "lon_deg": 8 + np.cumsum(rng.normal(0, 1e-6, n)),
            "alt_m": 3000 + rng.normal(0, 1, n),
            "vel_n_mps": rng.normal(150, 5, n),
            "vel_e_mps": rng.normal(0, 5, n),
            "vel_d_mps": rng.normal(0, 1, n),
            "roll_rad": rng.normal(0, 0.1, n),
            "pitch_rad": rng.normal(0, 0.05, n),
            "yaw_rad": rng.uniform(-np.pi, np.pi, n),
        }
    )
    for a in "xyz":
        ins[f"fsp_b_{a}_mps2"] = rng.normal(0, 1, n)
        ins[f"rate_b_{a}_radps"] = rng.normal(0, 0.01, n)
    m = len(t_gnss)
    gnss = pd.DataFrame(
        {
            "t_ns": t_gnss,
            "lat_deg": 50 + rng.normal(0, 1e-5, m),
            "lon_deg": 8 + rng.normal(0, 1e-5, m),
            "alt_m": 3000 + rng.normal(0, 2, m),
            "fix_type": np.full(m, 3),
            "sigma_h_m": np.full(m, 1.5),
            "t_gps_ns": t_gnss + 1_400_000_000_000_000_000,
        }
    )
    b = ClockKind.BOOT
    return FlightLog(
        Stream(Role.INS, ins, b, "bench", "bench"),
        Stream(Role.GNSS, gnss, b, "bench", "bench"),
        Stream(Role.IMU, imu, b, "bench", "bench"),
        (),
    )


def bench_navcert(path: Path) -> tuple[float, int, int, int]:
    """(seconds, messages in the file, peak traced bytes, bytes of the streams returned)."""
    tracemalloc.start()
    t0 = time.perf_counter()
    log = read_log(path)
    dt = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    kept = sum(int(s.data.memory_usage(deep=True).sum()) for s in (log.ins, log.gnss, log.imu) if s)
    return dt, sum(log.sources[0].messages.values()), peak, kept


def bench_index_only(path: Path) -> tuple[float, int]:
    """(seconds, peak traced bytes) of indexing the file while keeping no message's offsets."""
    tracemalloc.start()
    t0 = time.perf_counter()
    buf, _ = open_buffer(path)
    scan(path, buf, set())
    dt = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return dt, peak


@contextlib.contextmanager
def _numpy_scanner() -> Iterator[None]:
    """Every log read by the NumPy scanner (the compiled walk switched off) meanwhile."""
    old = os.environ.get(NO_WALK_ENV)
    os.environ[NO_WALK_ENV] = "1"
    try:
        yield
    finally:
        if old is None:
            del os.environ[NO_WALK_ENV]
        else:
            os.environ[NO_WALK_ENV] = old


def bench_pymavlink(path: Path, limit: int | None) -> tuple[float, float, int, int]:
    """(index seconds, loop seconds, messages read, peak traced bytes) of pymavlink's
    ``DFReader_binary`` (its constructor builds the index) + a ``recv_match()`` loop."""
    tracemalloc.start()
    with contextlib.redirect_stderr(io.StringIO()):
        t0 = time.perf_counter()
        reader = DFReader_binary(str(path), zero_time_base=True)
        t1 = time.perf_counter()
        count = 0
        while reader.recv_match() is not None:
            count += 1
            if limit is not None and count >= limit:
                break
        t2 = time.perf_counter()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return t1 - t0, t2 - t1, count, peak


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=1_000_000)
    ap.add_argument("--pymavlink-limit", type=int, default=None)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.bin"
        log = make_log(args.messages)
        t0 = time.perf_counter()
        write_log(log, path, "dataflash")
        t_write = time.perf_counter() - t0
        size = path.stat().st_size
        n_data = sum(len(s) for s in (log.ins, log.gnss, log.imu) if s) + 2 * len(log.ins or [])
        print(f"file: {size / 1e6:.1f} MB, written in {t_write:.2f} s")
        read_log(path)  # once untimed: the file's pages mapped and cached for every case
        dt, n_msgs, peak, kept = bench_navcert(path)
        rate = n_msgs / dt
        print(
            f"navcert  read_log : {n_msgs:>9,} messages in {dt:7.2f} s = {rate:12,.0f} msg/s; "
            f"peak traced {peak / 1e6:7.1f} MB (streams returned {kept / 1e6:.1f} MB, "
            f"file {size / 1e6:.1f} MB)"
        )
        assert n_msgs >= n_data
        idt, ipeak = bench_index_only(path)
        print(
            f"navcert  index only: {idt:7.2f} s, peak traced {ipeak / 1e6:7.1f} MB "
            f"(chunk-bounded: the part of the cost that does not grow with the streams kept)"
        )
        with _numpy_scanner():
            ndt, _, npeak, _ = bench_navcert(path)
            nidt, _ = bench_index_only(path)
        print(
            f"navcert  NumPy scanner only ({NO_WALK_ENV}=1): read_log {ndt:7.2f} s, peak traced "
            f"{npeak / 1e6:7.1f} MB; index only {nidt:7.2f} s"
            + ("" if available() else "  (the compiled walk is not built: both rows alike)")
        )
        print(f"ratio (read_log, compiled walk / NumPy scanner): {dt / ndt:.2f}")
        p_index, p_loop, pcount, ppeak = bench_pymavlink(path, args.pymavlink_limit)
        if args.pymavlink_limit is None:
            prate = pcount / (p_index + p_loop)
            basis = "index + loop over every message"
        else:  # a partial loop: leave the index out, which favours pymavlink
            prate = pcount / p_loop
            basis = f"loop over the first {pcount:,} messages, index time left out"
        print(
            f"pymavlink recv_match: {pcount:>9,} messages; index {p_index:.2f} s, loop "
            f"{p_loop:.2f} s = {prate:12,.0f} msg/s ({basis}); peak traced {ppeak / 1e6:.1f} MB"
        )
        print(f"ratio (navcert / pymavlink messages per second): {rate / prate:.1f}x")


if __name__ == "__main__":
    main()
