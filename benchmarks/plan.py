"""``navcert plan``'s prediction of a 3-hour plan against the full estimator on the same epochs.

    .venv/bin/python benchmarks/plan.py [--hours 3] [--rate 5]

The plan: a racetrack of 8-min legs at 50° N, reference at ``--rate`` Hz. Measured in the same
run: the prediction (covariance-only run, flight means, decidability) and, as the baseline, the
estimator's own ``estimate_3d`` on a linear synthetic pair of the same epochs
(``estimate.ins3d_synth.linear_pair``: data, gate, fit statistics). Target: < 5 s.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]  # benchmarks/estimate.py
sys.path.insert(0, str(_HERE.parent))

from estimate import SmootherOptions, estimate_3d, linear_pair  # noqa: E402
from plan import nominal_pair, parse_plan, predict  # noqa: E402
from report import load_criteria  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--hours", type=float, default=3.0)
    ap.add_argument("--rate", type=float, default=5.0)
    a = ap.parse_args()
    laps = max(1, round(a.hours * 3600 / (2 * (480 + 125))))
    doc = {
        "reference": {"rate_hz": a.rate},
        "leg": [{"type": "racetrack", "laps": laps, "leg": "8 min"}],
    }
    fp = parse_plan(doc, "<benchmark>")
    crit = load_criteria(None)
    opts = SmootherOptions(vertical="loop")
    small = parse_plan(
        {"reference": {"rate_hz": 1}, "leg": [{"type": "straight", "duration": "2 min"}]}
    )
    predict(nominal_pair(small), opts, crit, dict(crit.ins_sigmas_si), 0.9)  # compile the kernels
    t0 = time.perf_counter()
    p = predict(nominal_pair(fp), opts, crit, dict(crit.ins_sigmas_si), 0.9)
    t_plan = time.perf_counter() - t0
    pair = linear_pair("racetrack", p.duration_s, a.rate, 1, options=opts, leg_s=480.0)
    t0 = time.perf_counter()
    estimate_3d(pair.pair, opts)
    t_est = time.perf_counter() - t0
    print(f"plan of {p.duration_s / 3600:.2f} h at {a.rate:g} Hz, {p.n_epochs} epochs")
    print(f"  navcert plan prediction: {t_plan:6.2f} s   (target < 5 s)")
    print(f"  estimate_3d, same epochs: {t_est:6.2f} s   (baseline, same run)")


if __name__ == "__main__":
    main()
