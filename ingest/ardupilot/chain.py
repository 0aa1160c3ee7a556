"""The record chain of one chunk of a DataFlash log: candidate headers, their successor links,
and which candidates the chain from the first one reaches (:mod:`ingest.ardupilot.scan`).

In a log without damage every record's successor is the header right after it: each link is
found by looking the successor's offset up in an offset → candidate map, and only when a
record on the chain is followed by garbage are the resynchronisation targets searched for
(the first candidate at or after it that is itself followed by a header).
"""

from __future__ import annotations

import numpy as np

from ingest.ardupilot.layout import HEAD1, HEAD2, find_headers

#: rounds of :func:`chain`'s fixed point before it falls back to pointer doubling
FIXED_POINT_ROUNDS = 8


def confirmed(buf: np.ndarray, nxt: np.ndarray, lens: np.ndarray) -> np.ndarray:
    """Mask: the record that would follow at ``nxt`` starts with a known header, or ``nxt``
    is at/after the end of the file. Used to resynchronise after garbage, so that a chance
    ``A3 95`` inside the garbage is not taken for a record."""
    n = len(buf)
    ok = nxt >= n
    inner = np.flatnonzero(nxt + 2 < n)
    p = nxt[inner]
    ok[inner] = (buf[p] == HEAD1) & (buf[p + 1] == HEAD2) & (lens[buf[p + 2]] > 0)
    return ok


def chain(nxt: np.ndarray) -> np.ndarray:
    """Indices of the candidates reached from candidate 0 following successor links.

    ``nxt[i]`` is the candidate index after ``i`` (always > i) or ``len(nxt)`` (leave the
    chunk). From the set of all candidates, keep candidate 0 and those a kept candidate links
    to, until nothing changes: the links point forward, so what remains is exactly what 0
    reaches (a candidate off the chain goes once nothing kept links to it: a round or two, as
    chance headers inside payloads are isolated). Past :data:`FIXED_POINT_ROUNDS` rounds,
    pointer doubling (log₂ n rounds) finishes the job.
    """
    n = len(nxt)
    kept = np.ones(n + 1, bool)
    for _ in range(FIXED_POINT_ROUNDS):
        linked = np.zeros(n + 1, bool)
        linked[0] = True
        linked[nxt[kept[:n]]] = True
        linked[n] = True
        if np.array_equal(linked, kept):
            return np.flatnonzero(kept[:n])
        kept = linked
    return _doubling(n, nxt)


def _doubling(n: int, nxt: np.ndarray) -> np.ndarray:
    """`chain` by pointer doubling: after k rounds every node within 2**k steps of
    node 0 is marked."""
    jump = np.append(nxt, n)  # sentinel n -> n
    reached = np.zeros(n + 1, bool)
    reached[0] = True
    while True:
        idx = np.flatnonzero(reached)
        new = jump[idx]
        if reached[new].all():
            break
        reached[new] = True
        jump = jump[jump]
    return np.flatnonzero(reached[:n])


class Links:
    """The successor links of one chunk's candidate headers in ``buf``; keeps its offset →
    candidate map (int32, a chunk's span) from chunk to chunk."""

    def __init__(self, buf: np.ndarray) -> None:
        self.buf = buf
        self._at = np.zeros(0, np.int32)

    def of(
        self, lo: int, hi: int, end: int, lens: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The candidate headers of known types in [lo, end), where each one's record ends
        (``nx``), its successor's candidate index (``len(cand)``: none inside [lo, hi)) where
        that is the candidate at ``nx`` itself, and the candidates whose ``nx`` (< hi) holds
        no header: the chance ``A3 95`` inside payloads, and any record followed by garbage
        (:func:`resynchronise` links those when one of them is on the chain)."""
        buf = self.buf
        cand = find_headers(buf, lo, end)
        length = lens[buf[cand + 2]]
        known = length > 0
        cand, length = cand[known], length[known]
        nx = cand + length
        c = len(cand)
        span = min(end, len(buf)) - lo
        if len(self._at) < span:
            self._at = np.zeros(span, np.int32)
        at = self._at
        at[cand - lo] = np.arange(c, dtype=np.int32)  # elsewhere older chunks': checked below
        rel = nx - lo
        j = at[np.where(rel < span, rel, 0)]
        j = np.where((j >= 0) & (j < c), j, 0)
        exact = (rel < span) & (cand[j] == nx) if c else np.zeros(0, bool)
        succ = np.where(exact & (nx < hi), j, c)
        return cand, nx, succ, np.flatnonzero(~exact & (nx < hi))


def resynchronise(
    buf: np.ndarray,
    cand: np.ndarray,
    nx: np.ndarray,
    succ: np.ndarray,
    lost: np.ndarray,
    lens: np.ndarray,
) -> None:
    """Link each of ``lost`` (in ``succ``, in place) to the first candidate at or after its
    ``nx`` that is itself followed by a header (or none: ``len(cand)``)."""
    ci = np.flatnonzero(confirmed(buf, nx, lens))
    if len(ci):
        jc = np.searchsorted(cand[ci], nx[lost])
        succ[lost] = np.where(jc < len(ci), ci[np.minimum(jc, len(ci) - 1)], len(cand))


__all__ = ["FIXED_POINT_ROUNDS", "Links", "chain", "confirmed", "resynchronise"]
