"""ULog ingest benchmark: navcert's reader against pyulog's own, measured in the same run.

The file is a real PX4 log read in place (``$NAVCERT_REAL_LOGS/ulog/
pyulog_sample_px4_events_sitl.ulg``, default ``../shared/real_logs``), read ``--repeat``
times. Baselines: pyulog decoding every topic (``ULog(path)``: what a user of pyulog does)
and pyulog decoding the same topics navcert uses (navcert decodes through pyulog, so this
is the floor; the difference is navcert's conversion to canonical streams). Prints seconds
per read and the ratios. ``--messages`` is accepted for benchmarks/ingest.py and ignored.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pyulog import ULog

from ingest import read_log
from ingest.px4.ulog import GNSS_TOPICS, IMU_TOPICS, INS_TOPICS

REPO = Path(__file__).resolve().parents[1]
LOGS = Path(os.environ.get("NAVCERT_REAL_LOGS", REPO.parent / "shared" / "real_logs"))


def _time(fn: Callable[[], object], repeat: int) -> float:
    t0 = time.perf_counter()
    for _ in range(repeat):
        fn()
    return (time.perf_counter() - t0) / repeat


def main() -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--messages", type=int, default=0)
    args = ap.parse_args()
    path = LOGS / "ulog" / "pyulog_sample_px4_events_sitl.ulg"
    if not path.is_file():
        print(f"skipped: {path} is absent (set NAVCERT_REAL_LOGS)")
        return 0
    topics = [*INS_TOPICS, *GNSS_TOPICS, *IMU_TOPICS]
    read_log(path)  # warm-up: imports (scipy, pandas paths) are not timed
    full = _time(lambda: ULog(str(path)), args.repeat)
    same = _time(lambda: ULog(str(path), topics, True), args.repeat)
    ours = _time(lambda: read_log(path), args.repeat)
    n = sum(len(d.data["timestamp"]) for d in ULog(str(path)).data_list)
    print(f"{path.name}: {path.stat().st_size / 1e6:.2f} MB, {n:,} messages in all topics")
    print(f"  pyulog, every topic        {full * 1e3:8.1f} ms/read")
    print(f"  pyulog, navcert's topics   {same * 1e3:8.1f} ms/read")
    print(f"  navcert read_log           {ours * 1e3:8.1f} ms/read")
    print(f"  ratio vs pyulog (every topic): {full / ours:.2f}x faster")
    print(f"  ratio vs pyulog (same topics): {same / ours:.2f}x (conversion overhead included)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
