"""Benchmark the simulator: a 90-min and a 3-h An-148 flight at 100 Hz, simulated and written.

Run from the repository root (on demand, not in CI)::

    .venv/bin/python benchmarks/simulate.py [--hours 3] [--formats dataflash,tlog] [--all]

Prints wall (and CPU) times and ratios against baselines measured in the same run: a bare
Python loop with the same number of iterations (the strapdown loop's floor on this machine)
and writing the same streams to Parquet (the I/O floor). Targets: 90 min ≲ 10 s simulated;
3 h simulated and written (DataFlash, every stream at full rate) < 60 s.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim import FLIGHT_FORMATS as FORMATS
from sim import SimConfig, n_imu_steps, simulate, write_flight


def bare_loop_s(n: int) -> float:
    """Time of a Python loop of n iterations doing ~20 float operations (baseline)."""
    t0 = time.perf_counter()
    x, y, z = 1.0, 2.0, 3.0
    for _ in range(n):
        x = x * 0.999999 + y * 1e-6
        y = y * 0.999999 - z * 1e-6
        z = z * 0.999999 + x * 1e-6
        x, y, z = x + 1e-9 * y, y + 1e-9 * z, z - 1e-9 * x
    return time.perf_counter() - t0


def _size_mb(p: Path) -> float:
    if p.is_dir():
        return sum(f.stat().st_size for f in p.rglob("*") if f.is_file()) / 1e6
    return p.stat().st_size / 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=3.0)
    ap.add_argument("--formats", default="dataflash,tlog")
    ap.add_argument("--all", action="store_true", help="write every format (slow: ROS, MCAP)")
    args = ap.parse_args()
    formats = FORMATS if args.all else tuple(args.formats.split(","))

    short = SimConfig(profile="an148", duration_s=5400.0, seed=1)
    n_short = n_imu_steps(short)
    base_short = bare_loop_s(n_short)
    t0, c0 = time.perf_counter(), time.process_time()
    simulate(short)
    t_short, c_short = time.perf_counter() - t0, time.process_time() - c0
    print(f"90 min at 100 Hz ({n_short:,} steps): simulate {t_short:.2f} s wall, "
          f"{c_short:.2f} s CPU  (target ≲ 10 s)")  # fmt: skip
    print(f"  bare loop baseline {base_short:.2f} s, ratio {t_short / base_short:.1f}")

    cfg = SimConfig(profile="an148", duration_s=args.hours * 3600.0, seed=1)
    n = n_imu_steps(cfg)
    t0, c0 = time.perf_counter(), time.process_time()
    flight = simulate(cfg)
    t_sim, c_sim = time.perf_counter() - t0, time.process_time() - c0
    base = bare_loop_s(n)
    per_step_us = t_sim / n * 1e6
    ratio = t_sim / base
    print(f"{args.hours:g} h at 100 Hz ({n:,} steps): simulate {t_sim:.2f} s, "
          f"{per_step_us:.2f} µs/step ({c_sim:.2f} s CPU); bare loop {base:.2f} s, "
          f"ratio {ratio:.1f}")  # fmt: skip

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        t0 = time.perf_counter()
        for name, s in (("ins", flight.combined_log.ins), ("imu", flight.combined_log.imu),
                        ("gnss", flight.combined_log.gnss)):  # fmt: skip
            assert s is not None
            s.data.to_parquet(out / f"{name}.parquet")
        t_pq = time.perf_counter() - t0
        print(f"  baseline: streams to Parquet {t_pq:.2f} s")
        t_first = None
        for fmt in formats:
            t0 = time.perf_counter()
            (path,) = write_flight(flight, out / fmt, (fmt,), truth=False)
            dt = time.perf_counter() - t0
            t_first = dt if t_first is None else t_first
            print(f"  write {fmt:9s} {dt:7.2f} s  {_size_mb(path):8.1f} MB  "
                  f"ratio to Parquet {dt / t_pq:5.1f}")  # fmt: skip
        t0 = time.perf_counter()
        flight.truth.write(out)
        t_truth = time.perf_counter() - t0
        print(f"  truth files {t_truth:.2f} s")
        if t_first is not None:
            total = t_sim + t_first + t_truth
            print(f"simulate + write {formats[0]} + truth: {total:.1f} s  (target < 60 s)")


if __name__ == "__main__":
    main()
