"""Each stream's clock converted to GPS time (:func:`nominal_gps_ns`): GPS as is,
UTC/RECORDER/ROS through the leap-second table, BOOT through a chain of clock links
(:func:`link_path`) to an absolute clock, each link fitted by :func:`align.linkfit.fit_link`.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from align.linkfit import LinkFit, chain_sigma, fit_link
from align.pair import AlignWarning, AlignWarningKind
from align.timesys import gps_ns_from_utc_ns
from ingest import ClockKind, ClockLink, Stream

#: clocks that carry an absolute date (convertible to GPS without a link)
ABSOLUTE = (ClockKind.GPS, ClockKind.UTC, ClockKind.ROS, ClockKind.RECORDER)


@dataclass(frozen=True, slots=True)
class Conversion:
    """A stream's timestamps on GPS time, and how they were obtained.

    ``sigma_s`` / ``sigma_drift_ppm``: 1σ of the conversion's offset [s] and rate [ppm] (the
    link fits', root-sum-square over a chain; 0 for a clock that is absolute itself);
    ``to_clock``: the absolute clock kind reached (the stream's own when absolute, the chain's
    end for ``link:``; None without a path); ``ambiguous_ns``: see the field.
    """

    t_gps_ns: np.ndarray | None  # None when the clock has no path to an absolute time
    method: str  # "gps", "leap_table", "link:<sources>", "none"
    sigma_s: float
    warnings: tuple[AlignWarning, ...] = ()
    sigma_drift_ppm: float = 0.0
    to_clock: ClockKind | None = None
    #: (start, end] on the stream's own clock [ns] whose conversion is ambiguous (just after a
    #: backward step of its clock: a record there may be from either side of the step)
    ambiguous_ns: tuple[tuple[int, int], ...] = ()


def _absolute_to_gps(t_ns: np.ndarray, kind: ClockKind, ros_is_gps: bool) -> np.ndarray:
    if kind == ClockKind.GPS or (kind == ClockKind.ROS and ros_is_gps):
        return np.asarray(t_ns, np.int64)
    return gps_ns_from_utc_ns(t_ns)


def link_path(
    start: str, links: tuple[ClockLink, ...], goal: str | None = None
) -> list[tuple[int, bool]] | None:
    """Shortest chain of links from clock ``start`` to ``goal`` (or to any absolute clock).

    Returns ``[(link index, forward?), …]``; ``None`` when there is no such chain. Among
    absolute clocks at equal length GPS is preferred, then UTC, ROS, and last a recorder's
    wall clock (whose stamps carry the transport latency).
    """
    prev: dict[str, tuple[str, int, bool] | None] = {start: None}
    queue = deque([start])
    found: list[str] = []
    kinds: dict[str, ClockKind] = {}
    for lk in links:
        kinds[lk.from_id], kinds[lk.to_id] = lk.from_clock, lk.to_clock
    while queue:
        node = queue.popleft()
        if node != start and (node == goal if goal is not None else kinds.get(node) in ABSOLUTE):
            found.append(node)
        for i, lk in enumerate(links):
            for a, b, fwd in ((lk.from_id, lk.to_id, True), (lk.to_id, lk.from_id, False)):
                if a == node and b not in prev:
                    prev[b] = (node, i, fwd)
                    queue.append(b)
    if not found:
        return None
    if goal is None:
        found.sort(key=lambda n: (_depth(prev, n), ABSOLUTE.index(kinds[n])))
    path: list[tuple[int, bool]] = []
    node = found[0]
    while (p := prev[node]) is not None:
        path.append((p[1], p[2]))
        node = p[0]
    return path[::-1]


def _depth(prev: dict[str, tuple[str, int, bool] | None], node: str) -> int:
    k = 0
    while (p := prev[node]) is not None:
        node, k = p[0], k + 1
    return k


def nominal_gps_ns(
    stream: Stream, links: tuple[ClockLink, ...], *, ros_is_gps: bool = False
) -> Conversion:
    """Convert ``stream.t_ns`` from its own clock to GPS time (see module docstring)."""
    t = stream.t_ns
    if stream.clock == ClockKind.GPS:
        return Conversion(t, "gps", 0.0, to_clock=ClockKind.GPS)
    if stream.clock in ABSOLUTE:
        method = "gps" if stream.clock == ClockKind.ROS and ros_is_gps else "leap_table"
        gps = _absolute_to_gps(t, stream.clock, ros_is_gps)
        return Conversion(gps, method, 0.0, to_clock=stream.clock)
    path = link_path(stream.clock_id, links)
    if path is None:
        return Conversion(None, "none", float("inf"))
    cur, kind, fits = map_along(t, stream.clock, path, links)
    sigma_s, sigma_drift_ppm = chain_sigma(fits)
    gps = _absolute_to_gps(cur, kind, ros_is_gps)
    return Conversion(
        gps,
        "link:" + "+".join(f.source for f in fits),
        sigma_s,
        tuple(w for f in fits for w in f.warnings),
        sigma_drift_ppm,
        kind,
        fits[0].ambiguous_ns if path[0][1] else (),  # a forward first link: the stream's clock
    )


def drop_ambiguous(
    stream: Stream, conv: Conversion, name: str
) -> tuple[Stream, Conversion, list[AlignWarning]]:
    """``stream`` and ``conv`` without the records whose conversion is ambiguous
    (``conv.ambiguous_ns``), and a CLOCK_JUMP warning saying how many were left out."""
    t = stream.t_ns
    bad = np.zeros(t.shape, bool)
    for a, b in conv.ambiguous_ns:
        bad |= (t > a) & (t <= b)
    if not bad.any() or conv.t_gps_ns is None:
        return stream, conv, []
    keep = ~bad
    n = int(bad.sum())
    w = AlignWarning(
        AlignWarningKind.CLOCK_JUMP,
        f"{name} ({stream.source}): {n} records stamped just after its clock stepped back "
        "could be from either side of the step (the clock link has no pair between); not used",
        count=n,
    )
    out = replace(stream, data=stream.data.loc[keep].reset_index(drop=True))
    return out, replace(conv, t_gps_ns=conv.t_gps_ns[keep]), [w]


def map_along(
    t_ns: np.ndarray, kind: ClockKind, path: list[tuple[int, bool]], links: tuple[ClockLink, ...]
) -> tuple[np.ndarray, ClockKind, list[LinkFit]]:
    """Times ``t_ns`` (int64 ns) on a clock of ``kind`` carried along ``path`` (see
    :func:`link_path`): the times on the last clock, its kind, and each link's fit."""
    cur = np.asarray(t_ns, np.int64)
    fits: list[LinkFit] = []
    for idx, fwd in path:
        fit = fit_link(links[idx])
        fits.append(fit)
        cur = fit.map(cur) if fwd else fit.inverse(cur)
        kind = fit.to_clock if fwd else fit.from_clock
    return cur, kind, fits
