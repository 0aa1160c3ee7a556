"""The report's figures, drawn once each with matplotlib (Agg, no pyplot state) as PNG.

:func:`render_plots` returns one :class:`Plot` per figure in :data:`PLOT_IDS` order, each with
``png`` (embedded in the HTML as a data URI, and in the PDF) and, on request, ``svg`` (text
drawn as paths). Long series are decimated to ≤ :data:`MAX_POINTS`
points per line; a figure whose data the flight lacks says so instead of disappearing.
"""

from __future__ import annotations

import io
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import matplotlib as mpl
import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from navbase.cores import allowed
from navbase.forked import Forked
from navbase.units import MPS2_TO_UG, RAD_PER_S_TO_DEG_PER_H, RAD_TO_ARCSEC, RAD_TO_DEG
from report.build import Report

MAX_POINTS = 1000
PNG_DPI = 120
#: zlib level of the PNGs: 1 encodes a figure ~3x faster than Pillow's default 6 (~25 → ~8 ms
#: of ~100-150 ms per figure) for files ~20 % larger (~50-140 KiB each)
PNG_COMPRESS = 1
PLOT_IDS = (
    "ground_track",
    "position_differences",
    "velocity_differences",
    "tilt",
    "biases",
    "innovations",
    "clock_match",
    "contributions",
)
AXES = ("n", "e", "d")
AXIS_NAMES = {"n": "north", "e": "east", "d": "down"}


@dataclass(frozen=True, slots=True)
class Plot:
    id: str
    title: str
    caption: str
    svg: bytes
    png: bytes


def _stride(n: int) -> slice:
    return slice(None, None, max(1, int(np.ceil(n / MAX_POINTS))))


def _missing(ax: Axes, why: str) -> None:
    ax.text(0.5, 0.5, why, ha="center", va="center", transform=ax.transAxes, color="0.4")
    ax.set_xticks([])
    ax.set_yticks([])


def _series(states: pd.DataFrame, name: str, scale: float) -> tuple[np.ndarray, np.ndarray] | None:
    if name not in states.columns:
        return None
    v = states[name].to_numpy(dtype=np.float64) * scale
    s_name = f"sigma_{name}"
    s = (
        states[s_name].to_numpy(dtype=np.float64) * scale
        if s_name in states.columns
        else np.full_like(v, np.nan)
    )
    return v, s


def _band(ax: Axes, t: np.ndarray, v: np.ndarray, s: np.ndarray, label: str, color: str) -> None:
    k = _stride(t.size)
    ax.plot(t[k], v[k], color=color, lw=1.2, label=label)
    if np.isfinite(s).any():
        ax.fill_between(
            t[k],
            (v - s)[k],
            (v + s)[k],
            color=color,
            alpha=0.2,
            lw=0,
            label=f"{label} ±1σ",
            rasterized=True,
        )


def _states_t_min(r: Report) -> np.ndarray:
    st = r.estimate.states
    if "t_gps_s" in st.columns:
        return (st["t_gps_s"].to_numpy(dtype=np.float64) - r.flight_start_gps_s) / 60.0
    return (np.asarray(r.estimate.t_gps_ns, dtype=np.float64) / 1e9 - r.flight_start_gps_s) / 60.0


def _ground_track(fig: Figure, r: Report) -> None:
    ax = fig.add_subplot()
    p = r.pair
    k = _stride(len(p))
    ax.plot(p.ref_llh[k, 1] * RAD_TO_DEG, p.ref_llh[k, 0] * RAD_TO_DEG, lw=1.5, label="reference")
    ax.plot(
        p.ins_llh[k, 1] * RAD_TO_DEG, p.ins_llh[k, 0] * RAD_TO_DEG, lw=1.0, ls="--", label="INS"
    )
    ax.plot(p.ref_llh[0, 1] * RAD_TO_DEG, p.ref_llh[0, 0] * RAD_TO_DEG, "go", label="start")
    lat_mid = float(np.nanmedian(p.ref_llh[:, 0]))
    if np.isfinite(lat_mid) and abs(np.cos(lat_mid)) > 0.05:
        ax.set_aspect(1.0 / np.cos(lat_mid), adjustable="datalim")  # metres equal both ways
    ax.set_xlabel("longitude [deg]")
    ax.set_ylabel("latitude [deg]")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)


def _differences(fig: Figure, r: Report, kind: str) -> None:
    p = r.pair
    t = p.t_s / 60.0
    meas = p.dpos_ned_m if kind == "pos" else p.dvel_ned_mps
    unit = "m" if kind == "pos" else "m/s"
    t_st = _states_t_min(r)
    axes = fig.subplots(3, 1, sharex=True)
    for ax, a, j in zip(axes, AXES, range(3), strict=True):
        ok = np.asarray(p.valid, dtype=bool) & np.isfinite(meas[:, j])
        k = _stride(int(ok.sum()))
        if ok.any():
            ax.plot(
                t[ok][k],
                meas[ok, j][k],
                ".",
                ms=1.5,
                color="0.3",
                label="INS − reference",
                rasterized=True,
            )
        fit = _series(r.estimate.states, f"d{kind}_{a}_{'m' if kind == 'pos' else 'mps'}", 1.0)
        if fit is not None:
            _band(ax, t_st, fit[0], fit[1], "smoother", "C1")
        if not ok.any() and fit is None:
            _missing(ax, "no data for this axis")
        ax.set_ylabel(f"{AXIS_NAMES[a]} [{unit}]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=7)
    axes[-1].set_xlabel("time since start [min]")


def _tilt(fig: Figure, r: Report) -> None:
    ax = fig.add_subplot()
    t = _states_t_min(r)
    found = False
    for a, color in (("n", "C0"), ("e", "C3")):
        s = _series(r.estimate.states, f"tilt_{a}_rad", RAD_TO_ARCSEC)
        if s is not None:
            _band(ax, t, s[0], s[1], f"tilt {AXIS_NAMES[a]}", color)
            found = True
    if not found:
        _missing(ax, f"the {r.model} model reports no tilt series")
        return
    ax.set_xlabel("time since start [min]")
    ax.set_ylabel("tilt [arcsec]")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)


def _biases(fig: Figure, r: Report) -> None:
    t = _states_t_min(r)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    panels = (
        (ax1, "gyro_drift_{}_radps", RAD_PER_S_TO_DEG_PER_H, "gyro drift [deg/h]"),
        (ax2, "accel_bias_{}_mps2", MPS2_TO_UG, "accel. bias [µg]"),
    )
    for ax, pattern, scale, label in panels:
        found = False
        for a, color in (("n", "C0"), ("e", "C3")):
            s = _series(r.estimate.states, pattern.format(a), scale)
            if s is not None:
                _band(ax, t, s[0], s[1], AXIS_NAMES[a], color)
                found = True
        if found:
            ax.legend(loc="best", fontsize=7)
        else:
            _missing(ax, "not estimated")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    ax2.set_xlabel("time since start [min]")


def _innovations(fig: Figure, r: Report) -> None:
    ax = fig.add_subplot()
    inn = r.estimate.innovations
    cols = [c for c in inn.columns if c.startswith("nu_")]
    if not cols or "t_gps_s" not in inn.columns:
        _missing(ax, "no innovations recorded")
        return
    t = (inn["t_gps_s"].to_numpy(dtype=np.float64) - r.flight_start_gps_s) / 60.0
    k = _stride(t.size)
    for c in cols:
        ax.plot(
            t[k], inn[c].to_numpy(dtype=np.float64)[k], ".", ms=1.5, label=c[3:], rasterized=True
        )
    for y in (-3, 3):
        ax.axhline(y, color="k", lw=0.8, ls="--")
    ax.set_xlabel("time since start [min]")
    ax.set_ylabel("normalised innovation [σ]")
    ax.legend(loc="upper right", fontsize=7, ncol=min(len(cols), 6), markerscale=4)
    ax.grid(alpha=0.3)


def _clock(fig: Figure, r: Report) -> None:
    ax = fig.add_subplot()
    ck = r.clock
    x, y = np.asarray(ck.trial_offsets_s, dtype=float), np.asarray(ck.trial_cost, dtype=float)
    if x.size == 0 or x.size != y.size:
        _missing(ax, f"no match curve (clock relation: {ck.method})")
        return
    ax.plot(x, y, lw=1.2)
    ax.axvline(ck.offset_s, color="C3", ls="--", label=f"offset {ck.offset_s:.4f} s")
    ax.set_xlabel("trial INS → reference offset [s]")
    ax.set_ylabel("match cost")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)


def _contrib(fig: Figure, r: Report) -> None:
    axes = fig.subplots(1, 2)
    for ax, items, unit, scale in (
        (axes[0], r.ranking.position, "m", 1.0),
        (axes[1], r.ranking.tilt, "arcsec", RAD_TO_ARCSEC),
    ):
        names = [c.source.replace("_", " ") for c in items]
        y = np.arange(len(items))
        top = max(
            [c.predicted * scale for c in items] + [(c.observed or 0.0) * scale for c in items]
        )
        floor = top * 1e-6 if top > 0 else 1e-12  # six decades shown; smaller bars sit on it
        pred = np.array([max(c.predicted * scale, floor) for c in items])
        ax.barh(y - 0.2, pred, height=0.4, label="predicted (INS class σ)")
        obs = [c.observed for c in items]
        ov = np.array([np.nan if o is None else max(o * scale, floor) for o in obs])
        os_ = np.array(
            [np.nan if c.observed_sigma is None else c.observed_sigma * scale for c in items]
        )
        ax.barh(y + 0.2, ov, height=0.4, xerr=os_, label="observed (estimate)", color="C1")
        ax.set_yticks(y, names, fontsize=7)
        ax.invert_yaxis()
        ax.set_xscale("log")
        ax.set_xlim(floor, max(top, floor) * 3.0)
        ax.set_xlabel(f"{'position' if unit == 'm' else 'tilt'} contribution [{unit}]")
        ax.grid(alpha=0.3, axis="x")
    axes[0].legend(loc="lower right", fontsize=7)


_DRAW = {
    "ground_track": ("Ground track", "Reference and INS positions.", _ground_track),
    "position_differences": (
        "INS − reference position (NED)",
        "Measured differences (dots) and the smoother's fit with ±1σ.",
        lambda f, r: _differences(f, r, "pos"),
    ),
    "velocity_differences": (
        "INS − reference velocity (NED)",
        "Measured differences (dots) and the smoother's fit with ±1σ.",
        lambda f, r: _differences(f, r, "vel"),
    ),
    "tilt": ("Tilt north/east", "Smoothed tilt with its ±1σ band.", _tilt),
    "biases": (
        "Gyro drift and accelerometer bias",
        "Smoothed nav-frame estimates with ±1σ.",
        _biases,
    ),
    "innovations": (
        "Normalised innovations",
        "Innovation / its predicted σ per component; dashed: ±3σ.",
        _innovations,
    ),
    "clock_match": (
        "Clock alignment match curve",
        "Match cost against the trial INS → reference offset; dashed: the chosen offset.",
        _clock,
    ),
    "contributions": (
        "Predicted vs observed contributions",
        "Largest |U_i(t)|·σ_i over the flight; observed with ±1σ.",
        _contrib,
    ),
}


#: the figures the forked child draws (the rest are drawn here): about half of the drawing
#: time each, the multi-panel figures being the slow ones (3-hour flight: ~0.6 s each side;
#: with the tilt drawn here, this process's side took ~0.1 s longer, and the stage with it)
CHILD_DRAWS = frozenset({"biases", "innovations", "contributions", "tilt"})
#: the child may take this many times the parent's own drawing time (+10 s) before it is
#: given up (killed) and its figures drawn here
CHILD_TIMEOUT_FACTOR = 5.0

#: figure margins (fractions of the figure), no layout engine: a fixed layout is ~2x faster
_MARGINS = {"left": 0.1, "right": 0.97, "bottom": 0.1, "top": 0.9, "hspace": 0.25, "wspace": 0.5}
_MARGINS_BY_ID = {"contributions": {"left": 0.15, "bottom": 0.14, "wspace": 0.65}}


def _render(fig: Figure, svg: bool, png: bool) -> tuple[bytes, bytes]:
    svg_buf, png_buf = io.BytesIO(), io.BytesIO()
    with mpl.rc_context({"svg.fonttype": "path", "svg.hashsalt": "navcert"}):
        if svg:
            fig.savefig(svg_buf, format="svg", metadata={"Date": None})
        if png:
            fig.savefig(
                png_buf, format="png", dpi=PNG_DPI, pil_kwargs={"compress_level": PNG_COMPRESS}
            )
    return svg_buf.getvalue(), png_buf.getvalue()


def render_plots(
    r: Report,
    ids: Sequence[str] = PLOT_IDS,
    *,
    svg: bool = False,
    png: bool = True,
    while_drawing: Callable[[], None] | None = None,
) -> list[Plot]:
    """Draw the report's figures (see :data:`PLOT_IDS`); each as PNG and/or SVG bytes.

    The reports embed the PNG (one rendering serves the HTML and the PDF: SVG as well would
    cost ~70 % more time for the same figures). Drawing holds the GIL, so when more than one
    core is allowed (:func:`navbase.cores.allowed`) a forked child (:mod:`navbase.forked`)
    draws :data:`CHILD_DRAWS` (or the second half of other ``ids``) meanwhile; whatever it does
    not deliver is drawn here. The figures are the same bytes either way.

    ``while_drawing``: other work of the caller, done here once this process has drawn its
    share and before it waits for the child's (or after the figures, without a child).
    """
    ids = list(ids)
    theirs = [pid for pid in ids if pid in CHILD_DRAWS] or ids[len(ids) // 2 :]
    ours = [pid for pid in ids if pid not in theirs]
    if allowed() < 2 or not ours or not theirs:
        every = _draw_all(r, ids, svg, png)
        if while_drawing is not None:
            while_drawing()
        return every
    t0 = time.perf_counter()
    child = Forked(lambda: _draw_all(r, theirs, svg, png))
    try:
        drawn = {p.id: p for p in _draw_all(r, ours, svg, png)}
        t_ours = time.perf_counter() - t0
        if while_drawing is not None:
            while_drawing()
    except BaseException:
        child.cancel()
        raise
    # the child draws about as much as this process: far longer than that means it is stuck
    rest = child.result(timeout_s=CHILD_TIMEOUT_FACTOR * t_ours + 10.0)
    if rest is None or [p.id for p in rest] != theirs:
        rest = _draw_all(r, theirs, svg, png)
    drawn |= {p.id: p for p in rest}
    return [drawn[pid] for pid in ids]


def _draw_all(r: Report, ids: Sequence[str], svg: bool, png: bool) -> list[Plot]:
    out = []
    for pid in ids:
        title, caption, draw = _DRAW[pid]
        tall = pid in ("position_differences", "velocity_differences", "biases")
        fig = Figure(figsize=(8.0, 6.0 if tall else 4.0))
        fig.subplots_adjust(**{**_MARGINS, **_MARGINS_BY_ID.get(pid, {})})
        draw(fig, r)
        fig.suptitle(title, fontsize=11)
        svg_bytes, png_bytes = _render(fig, svg, png)
        out.append(Plot(pid, title, caption, svg_bytes, png_bytes))
    return out
