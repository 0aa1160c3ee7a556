"""Benchmark: the ``3d`` smoother on a 3-hour flight with a 10 Hz reference (108 k epochs).

Prints wall time and peak traced memory of ``estimate_3d`` (target < 20 s, < 2 GB) and, in the
same run on the same KalmanSetup, the recursion's time per epoch with the compiled engine (on
both kernel sets, C and numba, where the C ones are built), the plain NumPy loop engine and the
plain filterpy route (``KalmanFilter.predict/update`` per epoch + ``KalmanFilter.rts_smoother``),
with the ratios.

    .venv/bin/python benchmarks/estimate.py                  # 3 h, 10 Hz, synthetic linear flight
    .venv/bin/python benchmarks/estimate.py --sim            # the simulator's racetrack + align
    .venv/bin/python benchmarks/estimate.py --hours 1 --filterpy-epochs 20000
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

# this script is itself named estimate.py: keep its folder off the path so that ``estimate`` is
# the package (and ``align`` too: benchmarks/align.py), and put the repository on it
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
sys.path.insert(0, str(_HERE.parent))

import numpy as np  # noqa: E402
from filterpy.kalman import KalmanFilter  # noqa: E402

from align import AlignedPair  # noqa: E402
from estimate import (  # noqa: E402
    KalmanSetup,
    SmootherOptions,
    estimate_3d,
    filter_smooth,
    kalman_kernels,
    linear_pair,
)
from estimate.ins3d import build_setup, prepare_inputs  # noqa: E402


def _pair(hours: float, rate_hz: float, use_sim: bool) -> AlignedPair:
    if use_sim:
        from align import AlignOptions, align
        from sim import SimConfig, simulate

        cfg = SimConfig(profile="racetrack", duration_s=hours * 3600, gnss_rate_hz=rate_hz, seed=1)
        return align(simulate(cfg).combined_log, AlignOptions())
    return linear_pair("racetrack", duration_s=hours * 3600, rate_hz=rate_hz, seed=1).pair


_CPU: list[float] = []  # CPU seconds of each timed call (wall time suffers on a loaded machine)


def _measure(fn: Callable[[], Any], memory: bool = True) -> tuple[Any, float, float]:
    """(result, seconds, peak traced MB): timed untraced, then (if ``memory``) run again
    under tracemalloc, whose per-allocation overhead would distort the time."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    dt = time.perf_counter() - t0
    _CPU.append(time.process_time() - c0)
    if not memory:
        return out, dt, float("nan")
    del out
    tracemalloc.start()
    out = fn()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return out, dt, peak / 2**20


def filterpy_plain(s: KalmanSetup) -> tuple[np.ndarray, np.ndarray]:
    """The plain filterpy route over the same setup (no gate; missing components skipped)."""
    n, k = s.Phi.shape[0], s.Phi.shape[1]
    kf = KalmanFilter(dim_x=k, dim_z=s.z.shape[1])
    kf.x, kf.P = s.x0.copy(), s.P0.copy()
    xs, Ps = np.empty((n, k)), np.empty((n, k, k))
    for i in range(n):
        if i > 0:
            kf.predict(F=s.Phi[i], Q=s.Qd[i])
        ok = np.isfinite(s.z[i])
        if ok.any():
            kf.dim_z = int(ok.sum())
            kf.update(s.z[i, ok], R=np.diag(s.R[i, ok]), H=s.H[i, ok])
        xs[i], Ps[i] = kf.x, kf.P
    x_s, P_s, _, _ = kf.rts_smoother(xs, Ps, Fs=s.Phi, Qs=s.Qd)
    return x_s, P_s


def _kernel_sets(setup: KalmanSetup, us: float, rounds: int = 3) -> None:
    """The compiled engine on each kernel set (``estimate.kernels``: C, numba), interleaved,
    the best CPU time of ``rounds`` each, and their ratio."""
    before = kalman_kernels()
    sets = ["c", "numba"] if kalman_kernels("c") == "c" else ["numba"]
    best: dict[str, float] = {}
    try:
        for b in sets:  # numba's compile or cache load, outside the timing
            kalman_kernels(b)
            filter_smooth(setup, keep_filtered=False)
        for _ in range(rounds):
            for b in sets:
                kalman_kernels(b)
                _measure(lambda: filter_smooth(setup, keep_filtered=False), False)
                best[b] = min(best.get(b, np.inf), _CPU[-1])
    finally:
        kalman_kernels(before)
    line = ", ".join(f"{b} {t:.2f} s CPU ({t * us:.1f} µs/epoch)" for b, t in best.items())
    ratio = f": C {best['c'] / best['numba']:.2f}x numba's time" if len(best) == 2 else ""
    print(f"  kernel sets, best of {rounds} interleaved: {line}{ratio}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--hours", type=float, default=3.0)
    ap.add_argument("--rate-hz", type=float, default=10.0)
    ap.add_argument("--sim", action="store_true", help="simulate + align instead of synthetic")
    ap.add_argument("--filterpy-epochs", type=int, default=0, help="0: all epochs")
    args = ap.parse_args()

    pair = _pair(args.hours, args.rate_hz, args.sim)
    opts = SmootherOptions()
    n = len(pair)
    print(f"flight: {args.hours:g} h, {args.rate_hz:g} Hz reference, {n} epochs")

    est, t_est, mb_est = _measure(lambda: estimate_3d(pair, opts))
    print(
        f"navcert estimate_3d (16 states, whole Estimate): {t_est:7.2f} s "
        f"(CPU {_CPU[-1]:.2f} s), peak {mb_est:.0f} MB"
    )

    setup, t_setup, _ = _measure(lambda: build_setup(prepare_inputs(pair, opts), opts), False)
    print(f"  of which model build (Φ, Q_d, H):           {t_setup:7.2f} s (CPU {_CPU[-1]:.2f} s)")
    filter_smooth(setup, keep_filtered=False)  # compile (or load the cached kernels) first
    _, t_eng, _ = _measure(lambda: filter_smooth(setup, keep_filtered=False), False)
    cpu_eng = _CPU[-1]
    us = 1e6 / n
    print(
        f"  of which engine filter_smooth (compiled):   {t_eng:7.2f} s (CPU {cpu_eng:.2f} s, "
        f"{cpu_eng * us:.1f} µs/epoch)"
    )
    _kernel_sets(setup, us)
    _, t_np, _ = _measure(lambda: filter_smooth(setup, engine="numpy"), False)
    cpu_np = _CPU[-1]
    print(
        f"  the same with the NumPy loop engine:        {t_np:7.2f} s (CPU {cpu_np:.2f} s, "
        f"{cpu_np * us:.1f} µs/epoch): compiled {cpu_np / cpu_eng:.1f}x faster (CPU)"
    )

    m = args.filterpy_epochs or n
    sub = KalmanSetup(
        setup.state_names,
        setup.x0,
        setup.P0,
        setup.Phi[:m],
        setup.Qd[:m],
        setup.z[:m],
        setup.H[:m],
        setup.R[:m],
        gate_sigma=np.inf,
    )
    (x_fp, _), t_fp, _ = _measure(lambda: filterpy_plain(sub), False)
    cpu_fp = _CPU[-1]
    scale = n / m
    print(
        f"plain filterpy predict/update + rts_smoother on {m} epochs: {t_fp:7.2f} s "
        f"(CPU {_CPU[-1]:.2f} s, {cpu_fp * 1e6 / m:.1f} µs/epoch)"
        + (f" (x{scale:.1f} -> {t_fp * scale:.1f} s for all)" if m < n else "")
    )
    ours_sub = filter_smooth(sub)
    sig = np.sqrt(np.diagonal(ours_sub.P_smooth, axis1=1, axis2=2))
    diff = float(np.max(np.abs(ours_sub.x_smooth - x_fp) / sig))
    print(f"engine vs filterpy: max |Δx̂| / σ = {diff:.2e}")
    print(
        f"speed-up of the engine over plain filterpy: {t_fp * scale / t_eng:5.1f}x wall, "
        f"{cpu_fp * scale / cpu_eng:5.1f}x CPU"
    )
    print(f"process peak RSS: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:7.0f} MB")
    ok_t, ok_m = ("met" if t_est < 20 else "MISSED"), ("met" if mb_est < 2048 else "MISSED")
    print(f"targets: < 20 s ({ok_t}), < 2 GB ({ok_m})")
    print(f"consistency: {est.consistency.verdict}, mean NIS {est.consistency.nis_mean:.3f}")


if __name__ == "__main__":
    main()
