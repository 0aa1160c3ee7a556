"""Benchmark and acceptance check of the vertical-loop identification (issue 10), run on demand.

``--cost`` (default): a 3-hour racetrack, 10 Hz reference, flown by an INS with a second-order
baro loop (ω0 = 0.02 rad/s, ζ = 0.707). In the same run: ``estimate_3d`` with the gains given
(the fixed-loop path: one smoother run) and with the loop identified (the default), each
timed twice (the faster of the two counts; wall and CPU time), and the ratio (target < 2x).

``--check``: the issue's 90-minute racetrack with that loop, INS and reference written as two
ROS 1 bags on two recorder clocks and read back (``--in-memory``: the simulator's two logs
directly). Printed beside each other: the old fixed third-order τ = 100 s model, the identified
loop, and the true gains given; thresholds tilt RMS < 2″, gyro x/y < 0.0045 °/h, accel x/y/z
< 5.2/4.4/3.0 µg of the flight-mean truth. Then INSs with other loops (a slow critically
damped second-order loop, a τ = 60 s third-order loop, a GNSS-height-aided loop): every body
bias within 3σ, tilt RMS < 2″.

    .venv/bin/python benchmarks/estimate_vertical.py                  # cost, 3 h
    .venv/bin/python benchmarks/estimate_vertical.py --hours 1
    .venv/bin/python benchmarks/estimate_vertical.py --check [--in-memory] [--seed 1]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
sys.path.insert(0, str(_HERE.parent))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from align import AlignedPair, AlignOptions, align  # noqa: E402
from estimate import Estimate, SmootherOptions, estimate_3d  # noqa: E402
from ingest import load_flight  # noqa: E402
from navbase.units import DEG_PER_H_TO_RAD_PER_S, RAD_TO_ARCSEC, UG_TO_MPS2  # noqa: E402
from sim import SimConfig, simulate, write_flight  # noqa: E402

SECOND_ORDER = {"vertical_loop_order": 2, "vertical_omega0_radps": 0.02, "vertical_zeta": 0.707}
#: issue 10, "How it is checked": absolute limits on the 90-minute racetrack
LIMITS = {
    "tilt_rms_arcsec": 2.0,
    "gyro_bias_x": 0.0045 * DEG_PER_H_TO_RAD_PER_S,
    "gyro_bias_y": 0.0045 * DEG_PER_H_TO_RAD_PER_S,
    "accel_bias_x": 5.2 * UG_TO_MPS2,
    "accel_bias_y": 4.4 * UG_TO_MPS2,
    "accel_bias_z": 3.0 * UG_TO_MPS2,
}
BODY = [f"{s}_bias_{a}" for s in ("gyro", "accel") for a in "xyz"]
OTHER_LOOPS: dict[str, tuple[dict[str, Any], str]] = {
    "2nd order ω0 = 0.01, ζ = 1.0": (
        {"vertical_loop_order": 2, "vertical_omega0_radps": 0.01, "vertical_zeta": 1.0},
        "identify",
    ),
    "3rd order τ = 60 s": ({"baro_time_constant_s": 60.0}, "identify"),
    "GNSS-height 2nd order ω0 = 0.02": (SECOND_ORDER | {"vertical_aiding": "gnss"}, "gnss_height"),
}


def _timed(fn: Callable[[], Estimate]) -> tuple[Estimate, float, float]:
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - t0, time.process_time() - c0


def cost(hours: float, seed: int) -> None:
    cfg = SimConfig(
        profile="racetrack", duration_s=hours * 3600, gnss_rate_hz=10.0, seed=seed, **SECOND_ORDER
    )
    t0 = time.perf_counter()
    pair = align(simulate(cfg).combined_log, AlignOptions())
    print(f"flight: {hours:g} h racetrack, 10 Hz reference, {len(pair)} epochs "
          f"(simulated and aligned in {time.perf_counter() - t0:.0f} s)")  # fmt: skip
    fixed_opts = SmootherOptions(vertical="loop", vertical_gains=cfg.vertical_gains)
    ident_opts = SmootherOptions()
    runs: dict[str, list[tuple[float, float]]] = {"fixed": [], "identify": []}
    est: dict[str, Estimate] = {}
    for _ in range(2):
        for name, opts in (("fixed", fixed_opts), ("identify", ident_opts)):
            est[name], wall, cpu = _timed(lambda o=opts: estimate_3d(pair, o))  # type: ignore[misc]
            runs[name].append((wall, cpu))
    best = {n: (min(w for w, _ in r), min(c for _, c in r)) for n, r in runs.items()}
    for name, (wall, cpu) in best.items():
        print(f"  estimate_3d, {name:8s}: {wall:7.2f} s wall, {cpu:7.2f} s CPU (best of 2)")
    rw = best["identify"][0] / best["fixed"][0]
    rc = best["identify"][1] / best["fixed"][1]
    print(f"  ratio identified / fixed loop: {rw:.2f}x wall, {rc:.2f}x CPU "
          f"(target < 2x: {'met' if rc < 2.0 else 'MISSED'})")  # fmt: skip
    v = est["identify"].vertical
    assert v is not None
    print(f"  identified: {v.description}")


def _pair_from_bags(cfg: SimConfig, in_memory: bool) -> tuple[AlignedPair, pd.DataFrame]:
    flight = simulate(cfg)
    if in_memory:
        log = flight.ins_log.merged_with(flight.gnss_log)
    else:
        with tempfile.TemporaryDirectory() as tmp:
            paths = write_flight(flight, tmp, ("ros1",), split=True, truth=False)
            ins = next(p for p in paths if "gnss" not in p.name)
            gnss = next(p for p in paths if "gnss" in p.name)
            log = load_flight(ins, gnss)
    return align(log, AlignOptions()), flight.truth.errors


def _truth_rows(errors: pd.DataFrame, t_gps_ns: np.ndarray) -> pd.DataFrame:
    j = np.searchsorted(errors["t_gps_ns"].to_numpy(), t_gps_ns)
    j = np.clip(j, 0, len(errors) - 1)
    return errors.iloc[j].reset_index(drop=True)


def _figures(est: Estimate, errors: pd.DataFrame) -> dict[str, float]:
    """Errors against the flight-mean truth (SI), their z, and tilt RMS [arcsec]."""
    T = _truth_rows(errors, est.t_gps_ns)
    out: dict[str, float] = {}
    for name in BODY:
        col = next(c for c in T.columns if c.startswith(name + "_"))
        s = est.sources[name]
        out[name] = s.value - float(T[col].mean())
        out[f"z_{name}"] = out[name] / s.sigma
        out[f"sigma_{name}"] = s.sigma
    for ax in "ne":
        err = est.states[f"tilt_{ax}_rad"].to_numpy() - T[f"tilt_{ax}_rad"].to_numpy()
        out[f"tilt_{ax}_rms_arcsec"] = float(np.sqrt(np.mean(err**2))) * RAD_TO_ARCSEC
    return out


def _line(label: str, est: Estimate, f: dict[str, float]) -> str:
    g = " ".join(
        f"{n[-1]} {f[n] / DEG_PER_H_TO_RAD_PER_S:+.4f}({f['z_' + n]:+.1f}σ)" for n in BODY[:3]
    )
    a = " ".join(f"{n[-1]} {f[n] / UG_TO_MPS2:+.2f}({f['z_' + n]:+.1f}σ)" for n in BODY[3:])
    return (
        f"  {label:14s} tilt RMS {f['tilt_n_rms_arcsec']:.2f}/{f['tilt_e_rms_arcsec']:.2f}″  "
        f"gyro °/h {g}  accel µg {a}  NIS {est.consistency.nis_mean:.3f}, "
        f"gated {est.consistency.outliers_rejected}"
    )


def _limits_met(f: dict[str, float]) -> list[str]:
    bad = [
        f"tilt_{ax} RMS {f[f'tilt_{ax}_rms_arcsec']:.2f}″"
        for ax in "ne"
        if not f[f"tilt_{ax}_rms_arcsec"] < LIMITS["tilt_rms_arcsec"]
    ]
    for name in ("gyro_bias_x", "gyro_bias_y", "accel_bias_x", "accel_bias_y", "accel_bias_z"):
        if not abs(f[name]) < LIMITS[name]:
            bad.append(f"{name} {abs(f[name]) / LIMITS[name]:.2f}x its limit")
    return bad


def check(seed: int, in_memory: bool) -> None:
    where = "in memory" if in_memory else "two ROS 1 bags"
    base = {"profile": "racetrack", "duration_s": 5400.0, "gnss_rate_hz": 10.0, "seed": seed}
    cfg = SimConfig(**(base | SECOND_ORDER))
    pair, errors = _pair_from_bags(cfg, in_memory)
    print(f"90-min racetrack, 2nd-order baro loop ω0 0.02, ζ 0.707, INS and reference {where} "
          f"on two clocks ({pair.clock.method} clock relation), seed {seed}:")  # fmt: skip
    variants = {
        "old τ=100 s": SmootherOptions(vertical="loop"),
        "identified": SmootherOptions(),
        "gains given": SmootherOptions(vertical="loop", vertical_gains=cfg.vertical_gains),
    }
    for label, opts in variants.items():
        est, wall, _ = _timed(lambda o=opts: estimate_3d(pair, o))  # type: ignore[misc]
        f = _figures(est, errors)
        print(_line(label, est, f) + f"  ({wall:.0f} s)")
        bad = _limits_met(f)
        print(f"  {'':14s} issue limits: {'PASS' if not bad else 'FAIL: ' + '; '.join(bad)}")
        if label == "identified" and est.vertical is not None:
            print(f"  {'':14s} {est.vertical.description}")
    print("other loops (identified): every body bias within 3σ, tilt RMS < 2″")
    for label, (fields, vertical) in OTHER_LOOPS.items():
        pair, errors = _pair_from_bags(SimConfig(**(base | fields)), in_memory)
        for name, opts in (("old τ=100 s", SmootherOptions(vertical="loop")),
                           ("identified", SmootherOptions(vertical=vertical))):  # fmt: skip
            est = estimate_3d(pair, opts)
            f = _figures(est, errors)
            worst = max(abs(f[f"z_{n}"]) for n in BODY)
            tilt = max(f["tilt_n_rms_arcsec"], f["tilt_e_rms_arcsec"])
            ok = worst < 3.0 and tilt < 2.0
            v = est.vertical
            what = f"{v.kind}, order {v.order}" if v is not None else "?"
            print(f"  {label:32s} {name:12s} max |z| {worst:4.1f}σ, tilt RMS {tilt:.2f}″ "
                  f"[{what}] {'PASS' if ok else 'FAIL'}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--check", action="store_true", help="the 90-min acceptance check")
    ap.add_argument("--in-memory", action="store_true", help="check: no ROS bags")
    ap.add_argument("--hours", type=float, default=3.0, help="cost: flight length")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    if args.check:
        check(args.seed, args.in_memory)
    else:
        cost(args.hours, args.seed)


if __name__ == "__main__":
    main()
