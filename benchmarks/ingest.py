"""Ingest benchmark: 1,000,000-message .bin, .tlog and ROS 2 bag against the plain libraries.

Runs the three per-format benchmarks in turn, each in its own process (so that one format's
peak memory does not hide another's), and prints their figures: messages/second and peak
memory of navcert's reader beside the plain library baseline measured in the same run
(pymavlink ``recv_match`` loop for .bin and .tlog; rosbags ``AnyReader`` + ``deserialize``
for the ROS 2 bag; pyulog for a real PX4 ULog). Targets: .bin ≥ 10× pymavlink, .tlog ≥ 3×,
ROS ≥ the rosbags baseline.

Run: ``.venv/bin/python benchmarks/ingest.py [--messages N]`` (default 1,000,000; the
pymavlink baselines take a couple of minutes at that size).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
PARTS = ("ingest_dataflash.py", "ingest_tlog.py", "ingest_ros.py", "ingest_ulog.py")


def main() -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--messages", type=int, default=1_000_000)
    args = ap.parse_args()
    status = 0
    for part in PARTS:
        print(f"\n=== {part} ({args.messages:,} messages) ===", flush=True)
        rc = subprocess.call([sys.executable, str(HERE / part), "--messages", str(args.messages)])
        status = status or rc
    return status


if __name__ == "__main__":
    sys.exit(main())
