"""Clock links fitted: ``t_to − t_from = offset + drift·(t_from − t_mid)`` per segment of a
:class:`~ingest.ClockLink` (e.g. ArduPilot boot TimeUS ↔ GPS week/ms), robustly (outliers
rejected by the median absolute deviation), the link split at clock jumps (persistent steps),
each reported as a warning (:func:`fit_link`); a chain of fits' 1σ (:func:`chain_sigma`). The
conversions of streams to GPS time that use them are in :mod:`align.clock`.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from align.pair import AlignWarning, AlignWarningKind
from align.timesys import GPS_EPOCH_UNIX_S
from ingest import ClockKind, ClockLink
from navbase.units import NS_PER_S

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


def chain_sigma(fits: list[LinkFit]) -> tuple[float, float]:
    """1σ of a chain of link fits: offset [s] and rate [ppm], root-sum-square over the links
    of each link's worst segment (infinite rate σ when a segment's rate is not determined)."""
    s2 = sum(max(s.sigma_offset_s for s in f.segments) ** 2 for f in fits)
    d2 = sum(max(s.sigma_drift_ppm for s in f.segments) ** 2 for f in fits)
    return float(np.sqrt(s2)), float(np.sqrt(d2))
