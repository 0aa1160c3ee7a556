"""Batch throughput: 8 short simulated flights processed with 1 and with 2 workers.

Run: ``.venv/bin/python benchmarks/batch.py [--minutes 20]``. Prints flights/hour for each
worker count and the speed-up (target ≥ 1.7× with 2 workers on a 2-core machine). Both runs
start from an empty results folder, so nothing is skipped.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

# benchmarks/ingest.py, align.py and estimate.py would shadow the packages of the same name
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
sys.path.insert(0, str(_HERE.parent))

from navcert import BatchOptions, run_batch  # noqa: E402
from sim import SimConfig, simulate, write_flight  # noqa: E402

FORMATS = ["dataflash", "tlog", "mcap", "ros1"]


def make_archive(root: Path, minutes: float) -> None:
    for i in range(8):
        fmt = FORMATS[i % len(FORMATS)]
        flight = simulate(
            SimConfig(
                profile="racetrack",
                duration_s=60.0 * minutes,
                seed=100 + i,
                imu_rate_hz=50.0,
                ins_rate_hz=10.0,
                gnss_rate_hz=5.0,
            )
        )
        write_flight(flight, root, [fmt], stem=f"F{i}", imu=False, truth=False)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--minutes", type=float, default=20.0, help="flight length (min)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        t0 = time.perf_counter()
        make_archive(root / "archive", args.minutes)
        print(
            f"archive of 8 × {args.minutes:g}-min flights made in {time.perf_counter() - t0:.1f} s"
        )
        rates = {}
        for workers in (1, 2):
            out = root / f"results{workers}"
            shutil.rmtree(out, ignore_errors=True)
            t0 = time.perf_counter()
            summary = run_batch(root / "archive", out, BatchOptions(workers=workers, pdf=True))
            wall = time.perf_counter() - t0
            ok = len(summary.processed)
            rates[workers] = ok / wall * 3600.0
            print(
                f"{workers} worker(s): {ok} flights in {wall:.1f} s = "
                f"{rates[workers]:.0f} flights/h ({len(summary.failed)} failed)"
            )
        print(f"speed-up with 2 workers: {rates[2] / rates[1]:.2f}x (target ≥ 1.7x)")


if __name__ == "__main__":
    main()
