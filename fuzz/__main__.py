"""Long fuzz runs: ``python -m fuzz [--mutants N] [--formats F,..] [--jobs J] ...``.

Writes the seeds (:mod:`fuzz.seeds`) into a work folder, derives ``N`` mutants per format
(:func:`fuzz.mutators.mutants`), reads each in a child process (:func:`fuzz.runner.run_mutant`,
timeout and address-space limit), and prints a table per format: mutants, OK, clean error,
crash, hang, OOM, the largest peak memory and the largest ratio of peak memory to input
size; then every crash/hang/OOM signature with one reproducer. ``--save DIR`` keeps the
reproducers (the first mutant of each signature) there. Exit status 1 when anything crashed,
hung or ran out of memory.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections import Counter, defaultdict
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from fuzz.mutators import MUTATORS, Mutant, mutants
from fuzz.runner import MEM_BUDGET_BYTES, TIMEOUT_S, Outcome, Result, run_mutant
from fuzz.seeds import write_seeds

BAD = (Outcome.CRASH, Outcome.HANG, Outcome.OOM)


def _one(m: Mutant, work: Path, timeout: float, budget: int) -> tuple[Mutant, Result]:
    import shutil

    suffix = "" if m.seed.path.is_dir() else m.seed.path.suffix
    out = work / f"m{m.index}_{m.seed.fmt}{suffix}"
    m.write(out)
    try:
        return m, run_mutant(out, timeout_s=timeout, mem_budget_bytes=budget)
    finally:
        shutil.rmtree(out) if out.is_dir() else out.unlink(missing_ok=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m fuzz", description=(__doc__ or "").split("\n")[0])
    ap.add_argument("--mutants", type=int, default=1000, help="per format")
    ap.add_argument("--formats", default=",".join(MUTATORS))
    ap.add_argument("--jobs", type=int, default=1, help="children at a time")
    ap.add_argument("--seed", type=int, default=0, help="random seed of the mutants")
    ap.add_argument("--timeout", type=float, default=TIMEOUT_S, help="s per mutant")
    ap.add_argument("--mem-budget-mib", type=int, default=MEM_BUDGET_BYTES >> 20)
    ap.add_argument("--save", type=Path, default=None, help="keep reproducers here")
    ap.add_argument("--json", type=Path, default=None, help="write the table as JSON")
    args = ap.parse_args(argv)
    formats = tuple(f for f in args.formats.split(",") if f)
    import ingest.registry as reg

    for fmt in formats:  # import every reader before forking
        reg._reader(fmt)
    table: dict[str, Counter[str]] = {}
    peaks: dict[str, tuple[int, float]] = {}
    sigs: dict[tuple[str, str, str], list[Mutant]] = defaultdict(list)
    t0 = time.time()
    with tempfile.TemporaryDirectory(prefix="navcert-fuzz-") as tmp:
        work = Path(tmp)
        seeds = write_seeds(work / "seeds", formats)
        for fmt in formats:
            mine = [s for s in seeds if s.fmt == fmt]
            count: Counter[str] = Counter()
            peak, ratio = 0, 0.0
            with ThreadPoolExecutor(args.jobs) as pool:
                runs = pool.map(
                    lambda m: _one(m, work, args.timeout, args.mem_budget_mib << 20),
                    mutants(mine, args.mutants, args.seed),
                )
                for m, r in runs:
                    count[r.outcome] += 1
                    peak = max(peak, r.peak_rss_bytes)
                    ratio = max(ratio, r.peak_rss_bytes / max(1, r.input_bytes))
                    if r.outcome in BAD:
                        sigs[(fmt, r.outcome, r.signature)].append(m)
                        if args.save and len(sigs[(fmt, r.outcome, r.signature)]) == 1:
                            args.save.mkdir(parents=True, exist_ok=True)
                            m.write(args.save / f"{fmt}_{r.outcome}_{m.index}{m.seed.path.suffix}")
            table[fmt] = count
            peaks[fmt] = (peak, ratio)
            print(f"{fmt}: {sum(count.values())} mutants in {time.time() - t0:.0f} s", flush=True)
    head = f"{'format':<10}{'mutants':>8}{'ok':>7}{'error':>7}{'crash':>7}{'hang':>6}{'oom':>5}"
    print("\n" + head + f"{'peak MiB':>10}{'peak/input':>11}")
    for fmt, c in table.items():
        peak, ratio = peaks[fmt]
        print(
            f"{fmt:<10}{sum(c.values()):>8}{c[Outcome.OK]:>7}{c[Outcome.ERROR]:>7}"
            f"{c[Outcome.CRASH]:>7}{c[Outcome.HANG]:>6}{c[Outcome.OOM]:>5}"
            f"{peak / 2**20:>10.1f}{ratio:>11.1f}"
        )
    for (fmt, outcome, sig), ms in sorted(sigs.items()):
        first = ms[0]
        eg = f"{first.seed.variant} {first.mutator} #{first.index}"
        print(f"  {fmt} {outcome} x{len(ms)}: {sig}  (e.g. {eg})")
    if args.json:
        args.json.write_text(json.dumps({f: dict(c) for f, c in table.items()}, indent=2))
    return 1 if sigs else 0


if __name__ == "__main__":
    sys.exit(main())
