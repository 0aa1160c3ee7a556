"""Clock relations: robust fits of clock links, and each stream's clock converted to GPS time.

A :class:`~ingest.ClockLink` pairs instants of two clocks (e.g. ArduPilot boot TimeUS ↔ GPS
week/ms). :func:`fit_link` fits ``t_to − t_from = offset + drift·(t_from − t_mid)`` per
segment, robustly (outliers rejected by the median absolute deviation), splitting the link at
clock jumps (persistent steps), each reported as a warning. :func:`nominal_gps_ns` converts a
stream's own clock to GPS time: GPS as is, UTC/RECORDER/ROS through the leap-second table,
BOOT through a chain of links to an absolute clock.
"""

from __future__ import annotations

import itertools
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from align.pair import AlignWarning, AlignWarningKind
from align.timesys import GPS_EPOCH_UNIX_S, gps_ns_from_utc_ns
from ingest import ClockKind, ClockLink, Stream
from navbase.units import NS_PER_S

#: clocks that carry an absolute date (convertible to GPS without a link)
ABSOLUTE = (ClockKind.GPS, ClockKind.UTC, ClockKind.ROS, ClockKind.RECORDER)

#: link steps smaller than this (s) are jitter, never reported as a clock jump
MIN_JUMP_S = 0.05
#: samples on each side of a step used to confirm it is persistent
JUMP_CONFIRM = 5
#: more steps than this in one link are jitter, not clock jumps
MAX_JUMPS = 5


@dataclass(frozen=True, slots=True)
class LinkSegment:
    """One jump-free stretch of a link.

    ``t_to = t_from + base_ns + offset_s + drift·(t_from − mid)``.

    Times in ns on the ``from`` clock; ``drift_ppm`` is the rate difference (to − from) in ppm;
    sigmas are 1σ from the fit's residual scatter.
    """

    t_start_ns: int
    t_end_ns: int
    t_mid_ns: int
    base_ns: int
    offset_s: float
    drift_ppm: float
    sigma_offset_s: float
    sigma_drift_ppm: float
    n_used: int
    n_outliers: int
    rms_s: float


@dataclass(frozen=True, slots=True)
class LinkFit:
    """A fitted clock link (one or more segments separated by clock jumps)."""

    from_id: str
    from_clock: ClockKind
    to_id: str
    to_clock: ClockKind
    segments: tuple[LinkSegment, ...]
    source: str
    warnings: tuple[AlignWarning, ...] = ()
    #: (start, end] on the from-clock [ns] after each backward step of it: between the last
    #: pair before the step and one pair interval later, a time may be from either side
    ambiguous_ns: tuple[tuple[int, int], ...] = ()

    def map(self, t_from_ns: np.ndarray) -> np.ndarray:
        """Times on the ``from`` clock (int64 ns) → the ``to`` clock (int64 ns)."""
        t = np.asarray(t_from_ns, np.int64)
        seg = self._segment_index(t)
        out = np.empty_like(t)
        for i, s in enumerate(self.segments):
            m = seg == i
            x = (t[m] - s.t_mid_ns).astype(np.float64) / NS_PER_S
            corr = np.round((s.offset_s + s.drift_ppm * 1e-6 * x) * NS_PER_S).astype(np.int64)
            out[m] = t[m] + s.base_ns + corr
        return out

    def inverse(self, t_to_ns: np.ndarray) -> np.ndarray:
        """Times on the ``to`` clock → the ``from`` clock (two fixed-point steps, < 1 ns)."""
        t_to = np.asarray(t_to_ns, np.int64)
        guess = t_to - self.segments[0].base_ns
        for _ in range(3):
            guess = guess + (t_to - self.map(guess))
        return guess

    def _segment_index(self, t: np.ndarray) -> np.ndarray:
        """The segment of each time: the first (in record order) whose span holds it, else
        the nearest. Spans overlap only after a backward step of the from-clock; a stream
        cleaned by ingest (each record later than every earlier one) keeps, in the overlap,
        only records from before the step, hence the first segment."""
        starts = np.array([s.t_start_ns for s in self.segments], np.int64)
        ends = np.array([s.t_end_ns for s in self.segments], np.int64)
        inside = (t[None, :] >= starts[:, None]) & (t[None, :] <= ends[:, None])
        dist = np.maximum(starts[:, None] - t[None, :], t[None, :] - ends[:, None])
        out: np.ndarray = np.where(
            inside.any(axis=0), np.argmax(inside, axis=0), np.argmin(dist, axis=0)
        )
        return out


def _robust_line(x: np.ndarray, y: np.ndarray, floor: float) -> tuple[np.ndarray, np.ndarray]:
    """Fit y = a + b·x rejecting outliers; returns (coef [a, b], inlier mask)."""
    # robust start: median of the slopes between points half the record apart, median intercept
    h = x.shape[0] // 2
    slope = 0.0
    if h > 0:
        dx = x[h:] - x[: x.shape[0] - h]
        ok = dx > 0
        if ok.any():
            slope = float(np.median((y[h:] - y[: x.shape[0] - h])[ok] / dx[ok]))
    coef = np.array([float(np.median(y - slope * x)), slope])
    keep = np.ones(x.shape[0], bool)
    for _ in range(6):
        r = y - (coef[0] + coef[1] * x)
        mad = 1.4826 * float(np.median(np.abs(r[keep] - np.median(r[keep]))))
        new = np.abs(r) <= max(5.0 * mad, floor)
        if np.array_equal(new, keep) and _ > 0:
            break
        keep = new
        if keep.sum() >= 2 and np.ptp(x[keep]) > 0:
            A = np.stack([np.ones(int(keep.sum())), x[keep]], axis=1)
            coef = np.linalg.lstsq(A, y[keep], rcond=None)[0]
        else:
            coef = np.array([float(np.median(y[keep])), 0.0])
    return coef, keep


def _split_at_jumps(d_s: np.ndarray, floor_s: float) -> list[int]:
    """Indices where a persistent step of ``d_s`` starts (a new segment begins there)."""
    if d_s.shape[0] < 2 * JUMP_CONFIRM:
        return []
    step = np.diff(d_s)
    mad = 1.4826 * float(np.median(np.abs(step - np.median(step))))
    thr = max(MIN_JUMP_S, 10.0 * mad, 3.0 * floor_s)
    cuts: list[int] = []
    for i in np.flatnonzero(np.abs(step) > thr):
        before = np.median(d_s[max(0, i - JUMP_CONFIRM + 1) : i + 1])
        after = np.median(d_s[i + 1 : i + 1 + JUMP_CONFIRM])
        if abs(after - before) > thr and (not cuts or i + 1 - cuts[-1] >= JUMP_CONFIRM):
            cuts.append(int(i + 1))
    return cuts


def fit_link(link: ClockLink) -> LinkFit:
    """Fit ``link`` robustly: offset + drift per jump-free segment, with 1σ and warnings.

    Pairs whose ``to`` time is not plausible (≤ 0, e.g. a UNIX time still unset) are dropped
    with a warning. Raises ``ValueError`` when fewer than one usable pair remains.
    """
    t_from = np.asarray(link.t_from_ns, np.int64)
    t_to = np.asarray(link.t_to_ns, np.int64)
    warns: list[AlignWarning] = []
    ok = t_to > 0
    if link.to_clock in (ClockKind.UTC, ClockKind.ROS, ClockKind.RECORDER):
        ok &= t_to > GPS_EPOCH_UNIX_S * NS_PER_S  # an unset wall clock counts from 1970
    if (~ok).any():
        warns.append(
            AlignWarning(
                AlignWarningKind.OTHER,
                f"clock link {link.source}: {int((~ok).sum())} pairs with an unset "
                f"{link.to_clock} time ignored",
                count=int((~ok).sum()),
            )
        )
    t_from, t_to = t_from[ok], t_to[ok]
    # in record order when the from-clock steps back (a boot clock set back): sorting would
    # interleave the pairs of both sides of the step; otherwise in time order
    if not np.any(np.diff(t_from) < -round(MIN_JUMP_S * NS_PER_S)):
        order = np.argsort(t_from, kind="stable")
        t_from, t_to = t_from[order], t_to[order]
    if t_from.shape[0] == 0:
        raise ValueError(f"clock link {link.source} has no usable pairs")
    d = t_to - t_from
    base = int(np.median(d))
    d_s = (d - base).astype(np.float64) / NS_PER_S
    floor_s = max(link.resolution_ns / NS_PER_S, 1e-6)
    cuts = _split_at_jumps(d_s, floor_s)
    if len(cuts) > MAX_JUMPS:  # not jumps but a jittery link (e.g. telemetry bursts)
        warns.append(
            AlignWarning(
                AlignWarningKind.OTHER,
                f"clock link {link.source} is jittery ({len(cuts)} steps above "
                f"{MIN_JUMP_S} s); fitted as one clock with outliers rejected",
            )
        )
        cuts = []
    bounds = [0, *cuts, t_from.shape[0]]
    segs: list[LinkSegment] = []
    n_out = 0
    for a, b in itertools.pairwise(bounds):
        within = a + np.argsort(t_from[a:b], kind="stable")
        tf, ds = t_from[within], d_s[within]
        mid = int(tf[0] + (tf[-1] - tf[0]) // 2)
        x = (tf - mid).astype(np.float64) / NS_PER_S
        coef, keep = _robust_line(x, ds, 3.0 * floor_s)
        r = ds[keep] - (coef[0] + coef[1] * x[keep])
        n = int(keep.sum())
        # residual scatter, never below the record's resolution (uniform quantisation)
        sig = max(float(np.std(r)) if n > 2 else 0.0, floor_s / np.sqrt(12.0))
        sxx = float(np.sum((x[keep] - x[keep].mean()) ** 2)) if n > 1 else 0.0
        segs.append(
            LinkSegment(
                t_start_ns=int(tf[0]),
                t_end_ns=int(tf[-1]),
                t_mid_ns=mid,
                base_ns=base,
                offset_s=float(coef[0]),
                drift_ppm=float(coef[1]) * 1e6,
                sigma_offset_s=sig / np.sqrt(max(n, 1)),
                sigma_drift_ppm=(sig / np.sqrt(sxx)) * 1e6 if sxx > 0 else float("inf"),
                n_used=n,
                n_outliers=int((~keep).sum()),
                rms_s=float(np.sqrt(np.mean(r**2))) if n else 0.0,
            )
        )
        n_out += int((~keep).sum())
    if n_out:
        warns.append(
            AlignWarning(
                AlignWarningKind.OTHER,
                f"clock link {link.source}: {n_out} of {t_from.shape[0]} pairs off the fitted "
                "line (beyond 5 robust σ) ignored",
                count=n_out,
            )
        )
    ambiguous: list[tuple[int, int]] = []
    for k, c in enumerate(cuts):
        if t_from[c] < t_from[c - 1]:  # the from-clock stepped back
            prev = np.sort(t_from[bounds[k] : c])
            step = int(np.median(np.diff(prev))) if prev.shape[0] > 1 else 0
            ambiguous.append((int(prev[-1]), int(prev[-1]) + step))
    for c in cuts:
        jump = float(
            np.median(d_s[c : c + JUMP_CONFIRM]) - np.median(d_s[max(0, c - JUMP_CONFIRM) : c])
        )
        warns.append(
            AlignWarning(
                AlignWarningKind.CLOCK_JUMP,
                f"clock link {link.source}: {link.to_clock} − {link.from_clock} steps by "
                f"{jump:+.3f} s at {link.from_clock} time {t_from[c] / NS_PER_S:.3f} s"
                + (
                    f" (the {link.from_clock} clock stepped back)"
                    if t_from[c] < t_from[c - 1]
                    else ""
                )
                + "; fitted separately on each side",
            )
        )
    return LinkFit(
        link.from_id,
        link.from_clock,
        link.to_id,
        link.to_clock,
        tuple(segs),
        link.source,
        tuple(warns),
        tuple(ambiguous),
    )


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


def chain_sigma(fits: list[LinkFit]) -> tuple[float, float]:
    """1σ of a chain of link fits: offset [s] and rate [ppm], root-sum-square over the links
    of each link's worst segment (infinite rate σ when a segment's rate is not determined)."""
    s2 = sum(max(s.sigma_offset_s for s in f.segments) ** 2 for f in fits)
    d2 = sum(max(s.sigma_drift_ppm for s in f.segments) ** 2 for f in fits)
    return float(np.sqrt(s2)), float(np.sqrt(d2))
