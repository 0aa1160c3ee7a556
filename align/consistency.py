"""Is one clock relation right over the whole flight? A piecewise check for INS clock jumps.

An estimated relation (offset + drift) assumes the INS recorder's clock runs smoothly. A
wall clock stepped by NTP mid-flight breaks that: after the step every INS sample is off
by the step. The flight is cut into pieces (at INS gaps, where a forward step shows, and
every :data:`PIECE_S` s or so), the offset is matched again on each piece with the drift held,
and pieces that disagree with the flight's relation by more than 3σ + 20 ms are returned, so
that their epochs can be marked invalid rather than differenced with a wrong time.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from align.errors import AlignmentError
from align.pair import AlignWarning, AlignWarningKind, ClockRelation
from align.reference import RefEpochs
from align.relation import AMBIGUOUS_RATIO, Timing, match_relation
from navbase.units import NS_PER_S

if TYPE_CHECKING:
    from align.options import AlignOptions

#: nominal piece length (s); long flights get at most :data:`MAX_PIECES` pieces
PIECE_S = 300.0
MAX_PIECES = 8
#: pieces shorter than this (s) are not checked on their own
MIN_PIECE_S = 120.0
#: at most this many reference epochs per piece (evenly picked)
PIECE_MAX_EPOCHS = 3000
#: epochs of a piece's coarse match (it only has to find the basin)
PIECE_COARSE_EPOCHS = 400
#: disagreement allowed beyond 3σ (s)
TOLERANCE_S = 0.02


@dataclass(frozen=True, slots=True)
class Disagreement:
    """A piece of the flight (reference GPS time) whose own offset differs from the relation."""

    t_start_gps_ns: int
    t_end_gps_ns: int
    offset_s: float  # the piece's own offset at its middle
    expected_s: float  # the flight's relation there
    sigma_s: float


def _pieces(
    t_ins_ref_ns: np.ndarray, max_gap_s: float, span: tuple[int, int]
) -> list[tuple[int, int]]:
    """Pieces of the reference time span: cut at INS gaps, then into near-equal lengths."""
    step = np.diff(t_ins_ref_ns)
    cuts = [int(t_ins_ref_ns[i]) for i in np.flatnonzero(step > max_gap_s * NS_PER_S)]
    edges = sorted({span[0], span[1], *[c for c in cuts if span[0] < c < span[1]]})
    total = (span[1] - span[0]) / NS_PER_S
    piece = max(PIECE_S, total / MAX_PIECES)
    out: list[tuple[int, int]] = []
    for a, b in itertools.pairwise(edges):
        n = max(1, round((b - a) / NS_PER_S / piece))
        bounds = np.linspace(a, b, n + 1).astype(np.int64)
        out += [(int(x), int(y)) for x, y in itertools.pairwise(bounds)]
    return [(a, b) for a, b in out if (b - a) / NS_PER_S >= MIN_PIECE_S]


def _slice_ref(ref: RefEpochs, m: np.ndarray) -> RefEpochs:
    return replace(
        ref,
        t_gps_ns=ref.t_gps_ns[m],
        llh=ref.llh[m],
        vel_ned_mps=ref.vel_ned_mps[m],
        sigma_pos_ned_m=ref.sigma_pos_ned_m[m],
        sigma_vel_ned_mps=ref.sigma_vel_ned_mps[m],
        usable=ref.usable[m],
        reason=ref.reason[m],
    )


def piece_offsets(
    t: Timing,
    vel_ins: np.ndarray,
    ref: RefEpochs,
    rel: ClockRelation,
    opt: AlignOptions,
    files: str,
) -> list[Disagreement]:
    """Each checkable piece's own offset (drift held) beside what ``rel`` says there."""
    nom = t.t_ins_nominal_ns
    x = (nom - rel.t_mid_gps_ns).astype(np.float64) / NS_PER_S
    mapped = nom + np.round((rel.offset_s + rel.drift_ppm * 1e-6 * x) * NS_PER_S).astype(np.int64)
    usable_t = t.t_ref_ns[t.ref_usable]
    lo, hi = max(int(usable_t[0]), int(mapped[0])), min(int(usable_t[-1]), int(mapped[-1]))
    if hi <= lo:
        return []
    pieces = _pieces(mapped, opt.max_interp_gap_s, (lo, hi))
    if len(pieces) < 2:
        return []
    out: list[Disagreement] = []
    for a, b in pieces:
        si = (mapped >= a) & (mapped <= b)
        sr = (t.t_ref_ns >= a) & (t.t_ref_ns <= b)
        n_r = int(sr.sum())
        if n_r > PIECE_MAX_EPOCHS:  # a check, not the estimate: fewer epochs suffice
            keep_r = np.zeros_like(sr)
            keep_r[np.flatnonzero(sr)[:: int(np.ceil(n_r / PIECE_MAX_EPOCHS))]] = True
            sr = keep_r
        if si.sum() < 10 or (sr & t.ref_usable).sum() < 10:
            continue
        sub = replace(
            t,
            t_ins_nominal_ns=nom[si],
            t_ref_ns=t.t_ref_ns[sr],
            ref_usable=t.ref_usable[sr],
            t_gnss_nominal_ns=None,
            q_nb_ins=t.q_nb_ins[si] if t.q_nb_ins is not None else None,
            pos_ins_e_m=t.pos_ins_e_m[si] if t.pos_ins_e_m is not None else None,
        )
        mid_ins = int(nom[si][0] + (nom[si][-1] - nom[si][0]) // 2)
        guess = rel.offset_s + rel.drift_ppm * 1e-6 * (mid_ins - rel.t_mid_gps_ns) / NS_PER_S
        try:
            chk, _ = match_relation(
                sub,
                vel_ins[si],
                _slice_ref(ref, sr),
                opt,
                files,
                round(guess * NS_PER_S),
                opt.max_offset_search_s,
                rel.drift_ppm,
            )
        except AlignmentError:
            continue  # no motion in this piece: nothing to say
        if chk.ambiguity > AMBIGUOUS_RATIO:
            continue  # the piece's own match is ambiguous: nothing to say either
        dt_s = (chk.t_mid_gps_ns - rel.t_mid_gps_ns) / NS_PER_S
        expected = rel.offset_s + rel.drift_ppm * 1e-6 * dt_s
        out.append(Disagreement(a, b, chk.offset_s, expected, chk.sigma_offset_s))
    return out


def _disagrees(d: Disagreement, rel: ClockRelation) -> bool:
    sig = float(np.hypot(d.sigma_s, rel.sigma_offset_s))
    return abs(d.offset_s - d.expected_s) > 3 * sig + TOLERANCE_S


def check_pieces(
    t: Timing,
    vel_ins: np.ndarray,
    ref: RefEpochs,
    rel: ClockRelation,
    opt: AlignOptions,
    files: str,
    refit: Callable[[np.ndarray], tuple[ClockRelation, list[AlignWarning]]],
) -> tuple[ClockRelation, list[Disagreement], list[AlignWarning], list[AlignWarning] | None]:
    """The relation (refitted on the agreeing pieces if some disagree), the disagreeing
    pieces, a CLOCK_JUMP warning for each, and the refit's own warnings (None: no refit).

    ``refit(mask)`` re-estimates the relation from the reference epochs in ``mask`` (m,).
    When pieces disagree, the relation fitted to the whole flight is a compromise; the pieces
    whose own offsets agree with the median piece are taken as the clock's true course.
    """
    if rel.ambiguity > AMBIGUOUS_RATIO:
        return rel, [], [], None  # already warned: the relation itself is ambiguous
    pieces = piece_offsets(t, vel_ins, ref, rel, opt, files)
    bad = [d for d in pieces if _disagrees(d, rel)]
    refit_warns: list[AlignWarning] | None = None
    if bad:
        r = np.array([d.offset_s - d.expected_s for d in pieces])
        med = float(np.median(r))
        keep = [
            d
            for d, ri in zip(pieces, r, strict=True)
            if abs(ri - med) <= 3 * np.hypot(d.sigma_s, rel.sigma_offset_s) + TOLERANCE_S
        ]
        if keep and len(keep) < len(pieces):
            mask = np.zeros(t.t_ref_ns.shape[0], bool)
            for d in keep:
                mask |= (t.t_ref_ns >= d.t_start_gps_ns) & (t.t_ref_ns <= d.t_end_gps_ns)
            rel, refit_warns = refit(mask)
            pieces = piece_offsets(t, vel_ins, ref, rel, opt, files)
            bad = [d for d in pieces if _disagrees(d, rel)]
    warns = [
        AlignWarning(
            AlignWarningKind.CLOCK_JUMP,
            f"the INS clock disagrees with the flight's clock relation by "
            f"{d.offset_s - d.expected_s:+.3f} ± {d.sigma_s:.3f} s over "
            f"{(d.t_end_gps_ns - d.t_start_gps_ns) / NS_PER_S:.0f} s (a clock step?); "
            "those epochs are marked invalid",
            d.t_start_gps_ns / NS_PER_S,
            d.t_end_gps_ns / NS_PER_S,
        )
        for d in bad
    ]
    return rel, bad, warns, refit_warns
