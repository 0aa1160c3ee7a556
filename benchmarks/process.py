"""Benchmark ``navcert process`` end to end (on demand; not part of the test suite).

Cases, each in a fresh process (so peak RSS is its own, and imports are counted); the full
run is the command line itself (``python -m navcert process``, start and exit included):
  1. the committed 20-minute sample (``sample_logs/an148_20min/flight.bin``), target < 10 s;
  2. an148-style flights of ``--hours`` (default 0.5, 1, 3; add 10 for the long check)
     made as issue 15 makes its flight: ``navcert simulate --profile an148 --duration 3h
     --formats dataflash --seed 5`` (DataFlash, raw IMU included; ``--no-imu`` leaves it out).
For each, the full run (HTML + JSON + Parquet, PDF too unless ``--no-pdf``) is timed beside
baselines measured in the same run: the stages called one after the other in one process,
as a library user calls them (no forked front, no preload: the estimate stage pays its lazy
imports, and numba's import and kernel loading where the C kernels are not built; the raw IMU
read), writing ``report.json`` only (no figures,
HTML or PDF), and pymavlink reading the same file (``DFReader_binary.recv_match``
over every message, the yardstick of issue 15: target full run < 1/5 of it, peak RSS < 1 GB at
3 h, < 2 GB at 10 h). Prints stage timings, wall time, peak RSS (of the largest process, and of
all the run's processes together: the pipeline forks children) and the ratios.

    .venv/bin/python benchmarks/process.py [--hours 0.5,1,3,10] [--no-pdf] [--skip-long]
        [--rounds N]

``--rounds N`` repeats each flight's full run and pymavlink read N times, interleaved (this
machine's speed drifts by tens of per cent from minute to minute: a ratio is only fair
between runs made side by side), and prints every round's ratio, their median and how many
rounds met the target. On Linux each ratio is printed with the CPU steal time of the machine
during the run and during the read (the share of its CPU time the hypervisor gave to other
guests: a virtual machine's speed drifts with it, and a run on two cores loses more to it than a
one-core read).
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
# this folder holds align.py etc. (other benchmarks): never let them shadow the packages
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]
sys.path.insert(0, str(REPO))
SAMPLE = REPO / "sample_logs" / "an148_20min" / "flight.bin"


def _json_only(ins: str, out: str) -> dict[str, Any]:
    """Baseline: ingest → align → estimate → report.json only, the stages called in turn in
    this process (the library path: no forked front, no preload, the raw IMU read)."""
    from align import AlignOptions, align
    from estimate import run
    from ingest import load_flight
    from report import (
        atomic_write_dir,
        build_report,
        inputs_from_sources,
        load_criteria,
        report_json_bytes,
    )

    t: dict[str, float] = {}
    t0 = time.perf_counter()
    crit = load_criteria()
    log = load_flight(ins)
    t["ingest"] = time.perf_counter() - t0
    pair = align(log, AlignOptions())
    t["align"] = time.perf_counter() - t0 - sum(t.values())
    est = run(pair)
    t["estimate"] = time.perf_counter() - t0 - sum(t.values())
    r = build_report(
        pair, est.headline, est.by_model, crit, inputs=inputs_from_sources(log.sources)
    )
    atomic_write_dir(out, {"report.json": report_json_bytes(r)})
    t["report"] = time.perf_counter() - t0 - sum(t.values())
    return t


class _TreeMemory:
    """Polls (every 20 ms, in a thread; Linux ``/proc``) the summed proportional set size of a
    process and all its descendants: with the pipeline's forked children (ingest, the channel
    model, figures) that is the memory the run holds, where ``wait4``'s peak is the largest
    single process. ``peak_mib`` is NaN where ``/proc`` has no ``smaps_rollup``."""

    def __init__(self, pid: int) -> None:
        self.pid, self.peak_mib, self._stop = pid, math.nan, threading.Event()
        self._thread = threading.Thread(target=self._poll, daemon=True)
        self._thread.start()

    def _tree(self) -> list[int]:
        todo, seen = [self.pid], []
        while todo:
            p = todo.pop()
            seen.append(p)
            try:
                for task in os.listdir(f"/proc/{p}/task"):
                    with open(f"/proc/{p}/task/{task}/children") as f:
                        todo += [int(c) for c in f.read().split()]
            except OSError:
                continue
        return seen

    @staticmethod
    def _pss_kib(pid: int) -> int:
        try:
            with open(f"/proc/{pid}/smaps_rollup") as f:
                return next((int(x.split()[1]) for x in f if x.startswith("Pss:")), 0)
        except OSError:
            return 0

    def _poll(self) -> None:
        if not os.path.exists(f"/proc/{os.getpid()}/smaps_rollup"):
            return
        peak = 0
        while not self._stop.is_set():
            peak = max(peak, sum(self._pss_kib(p) for p in self._tree()))
            self.peak_mib = peak / 1024.0
            self._stop.wait(0.02)

    def stop(self) -> float:
        self._stop.set()
        self._thread.join()
        return self.peak_mib


def _cli(
    ins: Path, out: Path, pdf: bool, tree_memory: bool = True
) -> tuple[dict[str, float], float, float, float]:
    """``navcert process`` exactly as a user runs it (``python -m navcert``: interpreter start,
    imports and exit included): its stage timings (its ``time:`` line), wall time [s], peak
    RSS [MiB] of its largest process (``wait4``: the process and the children it waited for)
    and the peak of all its processes together [MiB] (:class:`_TreeMemory`; NaN without
    ``tree_memory``: its polling of ``/proc/<pid>/smaps_rollup``, which walks every mapping
    of every process, takes CPU from the run it measures, so timed runs go without it)."""
    cmd = [sys.executable, "-m", "navcert", "process", "--ins", str(ins), "--out", str(out), "-q"]
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        [*cmd, *([] if pdf else ["--no-pdf"])],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    tree = _TreeMemory(proc.pid) if tree_memory else None
    assert proc.stderr is not None
    err = proc.stderr.read()
    tree_mib = tree.stop() if tree is not None else math.nan
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode not in (0, 1, 2) or "time:" not in err:
        raise SystemExit(f"navcert process {ins} failed ({proc.returncode}): {err.strip()}")
    line = next(x for x in err.splitlines() if x.startswith("time:"))
    stages = {
        k: float(v.removesuffix(" s"))
        for k, v in (part.strip().split(" ", 1) for part in line[5:].split(","))
    }
    return stages, wall, usage.ru_maxrss / 1024.0, tree_mib


def _pymavlink(ins: str) -> dict[str, float]:
    """The yardstick: pymavlink reading every message of the file (opened directly: its
    ``mavlink_connection`` starts a process for paths containing ``/bin/``)."""
    from pymavlink.DFReader import DFReader_binary

    t0 = time.perf_counter()
    reader = DFReader_binary(ins)
    n = 0
    while reader.recv_match() is not None:
        n += 1
    return {"messages": float(n), "read": time.perf_counter() - t0}


def _cpu_ticks() -> tuple[int, int] | None:
    """(steal, all) CPU ticks of the machine so far (Linux ``/proc/stat``; None elsewhere)."""
    try:
        fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:9]
        ticks = [int(x) for x in fields]
    except (OSError, ValueError):
        return None
    return (ticks[7], sum(ticks)) if len(ticks) == 8 else None


def _steal(before: tuple[int, int] | None) -> str:
    """The share of the machine's CPU time its hypervisor gave to others since ``before``
    (steal time): a virtual machine's speed drifts with it, and a run on two cores loses more
    to it than a one-core read. Empty where it cannot be read."""
    after = _cpu_ticks()
    if before is None or after is None or after[1] <= before[1]:
        return ""
    return f"{(after[0] - before[0]) / (after[1] - before[1]):.0%}"


def _steals(run: str, read: str) -> str:
    """`` (CPU steal <during the run> / <during the read>)``, or empty."""
    return f" (CPU steal {run} / {read})" if run and read else ""


def _peak_rss_mib() -> float:
    """This process's peak RSS (VmHWM: reset by exec, unlike ru_maxrss which a spawned child
    inherits from the parent it was forked from)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _case(kind: str, ins: str, out: str, q: Any) -> None:
    t0 = time.perf_counter()
    timings = _pymavlink(ins) if kind == "pymavlink" else _json_only(ins, out)
    wall = time.perf_counter() - t0
    q.put((timings, wall, _peak_rss_mib()))


def _run(kind: str, ins: Path, out: Path) -> tuple[dict[str, float], float, float]:
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_case, args=(kind, str(ins), str(out), q))
    p.start()
    try:
        res = q.get(timeout=1800)
    except Exception as err:
        p.kill()
        raise SystemExit(f"benchmark case {kind} on {ins} failed (exit code {p.exitcode})") from err
    p.join()
    return res  # type: ignore[no-any-return]


def _simulate(dir_: Path, hours: float, imu: bool) -> Path:
    """The flight of issue 15, made by the command line exactly as the issue gives it
    (``navcert simulate --profile an148 --duration {hours}h --formats dataflash --seed 5``,
    raw IMU included unless ``imu`` is False), in its own process: this one stays small."""
    t0 = time.perf_counter()
    cmd = [sys.executable, "-m", "navcert", "simulate", "--profile", "an148", "--duration"]
    cmd += [f"{hours:g}h", "--formats", "dataflash", "--seed", "5", "--out", str(dir_)]
    done = subprocess.run(
        [*cmd, *([] if imu else ["--no-imu"])], cwd=REPO, capture_output=True, text=True
    )
    if done.returncode != 0:
        raise SystemExit(f"simulating the {hours:g}-hour flight failed: {done.stderr.strip()}")
    size = (dir_ / "flight.bin").stat().st_size / 1e6
    print(f"  (simulated and wrote the {hours:g}-hour flight, {size:.0f} MB, in "
          f"{time.perf_counter() - t0:.1f} s)")  # fmt: skip
    return dir_ / "flight.bin"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--skip-long", action="store_true", help="only the 20-minute sample")
    ap.add_argument("--hours", default="0.5,1,3", help="simulated flight lengths [h]")
    ap.add_argument("--no-pdf", action="store_true", help="full runs without the PDF")
    ap.add_argument(
        "--no-imu", action="store_true", help="flights without the raw IMU stream (smaller files)"
    )
    ap.add_argument(
        "--rounds",
        type=int,
        default=1,
        help="full runs and pymavlink reads per flight, interleaved (median ratio printed)",
    )
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="navcert-bench-"))
    cases: list[tuple[str, Path | float, float]] = [("20-minute sample", SAMPLE, 10.0)]
    if not args.skip_long:
        cases += [(f"{h:g}-hour flight", h, math.inf) for h in map(float, args.hours.split(","))]
    try:
        for name, ins_or_h, target in cases:
            ins = (
                ins_or_h
                if isinstance(ins_or_h, Path)
                else _simulate(tmp / name, ins_or_h, not args.no_imu)
            )
            print(f"\n{name}: {ins}", flush=True)
            base_t, base_wall, base_rss = _run("json", ins, tmp / f"{name}-json")
            # memory in a run of its own; the time in runs without the memory monitor
            _, _, full_rss, full_tree = _cli(ins, tmp / f"{name}-mem", pdf=not args.no_pdf)
            t0 = _cpu_ticks()
            full_t, full_wall, _, _ = _cli(
                ins, tmp / f"{name}-full", pdf=not args.no_pdf, tree_memory=False
            )
            steal_full, t0 = _steal(t0), _cpu_ticks()
            pm_t, _, pm_rss = _run("pymavlink", ins, tmp / f"{name}-pm")
            steal_pm = _steal(t0)
            stages = ", ".join(f"{k} {v:.2f} s" for k, v in full_t.items())
            print(
                f"  navcert process {full_wall:5.2f} s  ({stages}); peak RSS {full_rss:7.0f} "
                f"MiB, all its processes {full_tree:7.0f} MiB (PSS, another run)"
            )
            b_stages = ", ".join(f"{k} {v:.2f} s" for k, v in base_t.items())
            print(f"  baseline JSON {base_wall:7.2f} s  peak RSS {base_rss:7.0f} MiB  ({b_stages})")
            print(
                f"  pymavlink     {pm_t['read']:7.2f} s  peak RSS {pm_rss:7.0f} MiB  "
                f"({pm_t['messages']:.0f} messages)"
            )
            verdict = f"; target {target:.0f} s: {'met' if full_wall < target else 'MISSED'}"
            print(
                f"  full / baseline = {full_wall / base_wall:.2f}; full / pymavlink read = "
                f"{full_wall / pm_t['read']:.2f} (issue 15 target < 0.2)"
                + (verdict if math.isfinite(target) else "")
                + _steals(steal_full, steal_pm),
                flush=True,
            )
            ratios = [full_wall / pm_t["read"]]
            rounds = args.rounds if math.isinf(target) else 1  # (the sample has its own target)
            for k in range(2, rounds + 1):
                t0 = _cpu_ticks()
                _, wall, _, _ = _cli(
                    ins, tmp / f"{name}-full-{k}", pdf=not args.no_pdf, tree_memory=False
                )
                steal_full, t0 = _steal(t0), _cpu_ticks()
                pm, _, _ = _run("pymavlink", ins, tmp / f"{name}-pm-{k}")
                steal_pm = _steal(t0)
                ratios.append(wall / pm["read"])
                print(
                    f"  round {k}: navcert process {wall:5.2f} s, pymavlink {pm['read']:5.2f} s, "
                    f"ratio {ratios[-1]:.3f}{_steals(steal_full, steal_pm)}",
                    flush=True,
                )
            if len(ratios) > 1:
                met = sum(r < 0.2 for r in ratios)
                print(
                    f"  {len(ratios)} rounds: ratio median {statistics.median(ratios):.3f}, "
                    f"min {min(ratios):.3f}, max {max(ratios):.3f}; below 0.2 in {met}",
                    flush=True,
                )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
