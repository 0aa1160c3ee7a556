"""Prominent peaks of a 1-D series: what ``scipy.signal.find_peaks(x, prominence=p)`` returns.

Written out here (30 lines) because importing ``scipy.signal`` costs ~1.8 s per process — more
than aligning a 3-hour flight — for this one call; ``tests/test_align_peaks.py`` checks that the
two agree, plateaus and ties included.
"""

from __future__ import annotations

import numpy as np


def local_maxima(x: np.ndarray) -> np.ndarray:
    """Indices of local maxima of ``x`` (n,), a plateau counted once at its middle (rounded
    down), the ends never (as ``scipy.signal.find_peaks``)."""
    n = x.shape[0]
    if n < 3:
        return np.zeros(0, dtype=np.intp)
    # runs of equal values: a run is a peak when it rises before and falls after
    change = np.flatnonzero(np.diff(x) != 0) + 1
    starts = np.concatenate(([0], change))
    ends = np.concatenate((change, [n])) - 1  # inclusive
    inner = (starts > 0) & (ends < n - 1)
    s, e = starts[inner], ends[inner]
    peak = (x[s - 1] < x[s]) & (x[e + 1] < x[e])
    return np.asarray((s[peak] + e[peak]) // 2, dtype=np.intp)


def prominences(x: np.ndarray, peaks: np.ndarray) -> np.ndarray:
    """Each peak's prominence: its height above the higher of its two bases (the lowest point
    on each side before a higher sample or the end), as ``scipy.signal.peak_prominences``."""
    out = np.empty(peaks.shape[0])
    for j, p in enumerate(peaks.tolist()):
        higher_left = np.flatnonzero(x[:p] > x[p])
        lo = int(higher_left[-1]) + 1 if higher_left.size else 0
        higher_right = np.flatnonzero(x[p + 1 :] > x[p])
        hi = p + int(higher_right[0]) if higher_right.size else x.shape[0] - 1
        out[j] = x[p] - max(float(x[lo : p + 1].min()), float(x[p : hi + 1].min()))
    return out


def prominent_peaks(x: np.ndarray, min_prominence: float) -> np.ndarray:
    """Indices of the local maxima of ``x`` whose prominence is at least ``min_prominence``."""
    peaks = local_maxima(x)
    return peaks[prominences(x, peaks) >= min_prominence]
