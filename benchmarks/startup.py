"""Start-up cost of the command line: import time of ``navcert --help``, ``inspect``, a refusal.

Runs each command in a fresh interpreter with ``python -X importtime`` and prints the total
import time (the sum of the top-level imports' cumulative times, every import the command
made, also those made after start-up), the wall time, and which heavy libraries were
imported. ``--against REV`` measures the same commands on git revision REV (extracted with
``git archive`` into a temporary folder, run with this venv) in the same run, for a
before/after table. Median of ``--repeat`` runs (default 3).

    .venv/bin/python benchmarks/startup.py                 # this tree
    .venv/bin/python benchmarks/startup.py --against main  # and main, side by side
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("matplotlib", "reportlab", "scipy", "pandas", "numba", "duckdb", "dask", "jinja2")
SMALL_LOG = "sample_logs/an148_20min/flight.bin"


def commands(tmp: Path) -> dict[str, list[str]]:
    """Label -> navcert arguments (paths relative to the tree measured)."""
    (tmp / "junk.bin").write_bytes(b"not a flight log" * 64)
    return {
        "navcert --help": ["--help"],
        "navcert inspect (20-min .bin)": ["inspect", SMALL_LOG],
        "navcert export --help": ["export", "--help"],
        "navcert process (refusal)": [
            "process",
            "--ins",
            str(tmp / "junk.bin"),
            "--out",
            str(tmp / "o"),
        ],
        "navcert config show": ["config", "show"],
    }


def measure(tree: Path, args: list[str]) -> tuple[float, float, list[str]]:
    """(import time [s], wall time [s], heavy libraries imported) of one run."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "navcert", *args],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    wall = time.perf_counter() - t0
    total_us = 0
    heavy: set[str] = set()
    for line in proc.stderr.splitlines():
        if not line.startswith("import time:") or "|" not in line:
            continue
        _, cum, name = (p for p in line[len("import time:") :].split("|"))
        if not cum.strip().isdigit():
            continue
        if not name.startswith("  "):  # a top-level import: its cumulative time counts
            total_us += int(cum)
        top = name.strip().split(".")[0]
        if top in HEAVY:
            heavy.add(top)
    return total_us / 1e6, wall, sorted(heavy)


def run(tree: Path, repeat: int, tmp: Path) -> dict[str, tuple[float, float, list[str]]]:
    out = {}
    for label, args in commands(tmp).items():
        runs = [measure(tree, args) for _ in range(repeat)]
        out[label] = (
            statistics.median(r[0] for r in runs),
            statistics.median(r[1] for r in runs),
            runs[-1][2],
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--against", metavar="REV", help="also measure git revision REV")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        trees = {"this tree": REPO}
        if a.against:
            base = tmp / "base"
            base.mkdir()
            archive = subprocess.run(
                ["git", "-C", str(REPO), "archive", a.against], capture_output=True, check=True
            ).stdout
            subprocess.run(["tar", "-x", "-C", str(base)], input=archive, check=True)
            trees = {a.against: base, **trees}
        results = {name: run(tree, a.repeat, tmp) for name, tree in trees.items()}
    labels = list(next(iter(results.values())))
    print(f"{'command':<32}" + "".join(f"{n:>28}" for n in results))
    print(f"{'':<32}" + "".join(f"{'import s / wall s':>28}" for _ in results))
    for label in labels:
        cells = "".join(f"{r[label][0]:>17.2f} / {r[label][1]:>6.2f}" for r in results.values())
        print(f"{label:<32}{cells}")
    for name, r in results.items():
        print(f"\nheavy libraries imported ({name}):")
        for label in labels:
            print(f"  {label:<30} {', '.join(r[label][2]) or '—'}")


if __name__ == "__main__":
    main()
