"""A clock relation known from one recorder's clock (or linked clocks), and its check against
the motion (``AlignOptions.verify_shared_clock``).

:func:`relate_start` leaves the check (~0.35 s of a 3-hour flight) to the caller, who runs it
beside the rest of the alignment (:func:`meanwhile`, a forked child): it changes neither the
offset nor the drift, only adds the match's ambiguity and cost curve and, when the motion
disagrees with the clocks, a warning.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from align.errors import AlignmentError
from align.linkfit import fit_link
from align.pair import AlignWarning, AlignWarningKind, ClockRelation
from align.reference import RefEpochs
from align.relation import VERIFY_TOLERANCE_S, Timing, _mid_ns, match_relation, relate
from ingest import ClockKind, ClockLink
from navbase.cores import allowed
from navbase.forked import Forked
from navbase.handoff import can_fork
from navbase.units import NS_PER_S

if TYPE_CHECKING:
    from align.options import AlignOptions

#: INS samples up to which the check runs in a child beside the alignment: its working arrays
#: (~300 MB at 10 h, 50 Hz) then live beside the alignment's own; above it (5.5 h at 50 Hz)
#: it runs in place, where they are freed before the alignment's outputs are made
BESIDE_MAX_SAMPLES = 1_000_000
#: what :func:`relate_start` leaves to do: the known relation's check against the motion
Check = Callable[[], tuple[ClockRelation, list[AlignWarning]]]


def relate_start(
    t: Timing,
    llh_ins: np.ndarray,
    vel_ins: np.ndarray,
    ref: RefEpochs,
    opt: AlignOptions,
    files: str,
) -> tuple[ClockRelation, list[AlignWarning], Check | None]:
    """:func:`align.relation.relate`, but a known relation's motion check left to the caller:
    the check returns the same relation with the match's ambiguity and cost curve, and the
    warnings that follow these. None when nothing is left to do."""
    if (
        opt.given_offset_s is None
        and t.shared
        and opt.verify_shared_clock
        and not opt.estimate_shared_latency
    ):
        rel, warns = _from_stamps(t, files)
        return rel, warns, lambda: _checked(t, vel_ins, ref, opt, files, rel)
    rel, warns = relate(t, llh_ins, vel_ins, ref, opt, files)
    return rel, warns, None


def meanwhile(check: Check | None, ins_samples: int) -> Check | None:
    """``check`` started in a forked child, so that it runs beside the rest of the alignment,
    when more than one core is allowed, forking is safe (:func:`navbase.handoff.can_fork`)
    and the INS stream has at most :data:`BESIDE_MAX_SAMPLES` samples; else run here at once.
    Returns what gives its result (run here when the child could not deliver). None for None.
    """
    if check is None:
        return None
    beside = allowed() > 1 and can_fork() and ins_samples <= BESIDE_MAX_SAMPLES
    child = Forked(check) if beside else None
    done = None if beside else check()

    def result() -> tuple[ClockRelation, list[AlignWarning]]:
        got = child.result(timeout_s=None) if child is not None else done
        return got if got is not None else check()

    return result


def known(
    t: Timing, vel_ins: np.ndarray, ref: RefEpochs, opt: AlignOptions, files: str
) -> tuple[ClockRelation, list[AlignWarning]]:
    """One recorder (or linked clocks): the relation follows from the reference's own stamps
    (checked against the motion, or taken from it, as ``opt`` asks)."""
    rel, warns = _from_stamps(t, files)
    if opt.verify_shared_clock or opt.estimate_shared_latency:
        rel, more = _checked(t, vel_ins, ref, opt, files, rel)
        warns += more
    return rel, warns


def _from_stamps(t: Timing, files: str) -> tuple[ClockRelation, list[AlignWarning]]:
    """The relation of one recorder's (or linked) clocks, from the reference's own stamps."""
    g = t.t_gnss_nominal_ns
    if g is None:
        raise AlignmentError(
            f"{files}: INS and GNSS share a clock that has no link to GPS or UTC time"
        )
    use = t.ref_usable
    d = t.t_ref_ns[use] - g[use]
    mid = _mid_ns(t, 0)
    if np.all(d == 0):
        return ClockRelation(0.0, 0.0, 0.0, 0.0, mid, "shared_clock"), []
    fit = fit_link(
        ClockLink(
            "recorder",
            ClockKind.GPS,
            "reference",
            ClockKind.GPS,
            g[use],
            t.t_ref_ns[use],
            "reference GPS stamps",
            1_000,
        )
    )
    seg = max(fit.segments, key=lambda s: s.n_used)
    off = (
        seg.base_ns / NS_PER_S
        + seg.offset_s
        + seg.drift_ppm * 1e-6 * (mid - seg.t_mid_ns) / NS_PER_S
    )
    rel = ClockRelation(off, seg.sigma_offset_s, seg.drift_ppm, seg.sigma_drift_ppm, mid, "link")
    return rel, list(fit.warnings)


def _checked(
    t: Timing,
    vel_ins: np.ndarray,
    ref: RefEpochs,
    opt: AlignOptions,
    files: str,
    rel: ClockRelation,
) -> tuple[ClockRelation, list[AlignWarning]]:
    """``rel`` checked against the motion (±1 s): the motion's offset instead
    (``estimate_shared_latency``), else ``rel`` with the match's ambiguity and cost curve and a
    warning when the two disagree; ``rel`` as it is when there is no motion to match. Returns
    the relation and the warnings it adds."""
    try:
        chk, _ = match_relation(
            t, vel_ins, ref, opt, files, round(rel.offset_s * NS_PER_S), 1.0, rel.drift_ppm
        )
    except AlignmentError:
        return rel, []
    diff = chk.offset_s - rel.offset_s
    if opt.estimate_shared_latency:
        said = (
            f"offset taken from the motion ({chk.offset_s:+.3f} ± {chk.sigma_offset_s:.3f} s), "
            f"not from the recorder's clocks ({rel.offset_s:+.3f} s), as asked"
        )
        return chk, [AlignWarning(AlignWarningKind.OTHER, said)]
    warns = []
    if abs(diff) > 3 * chk.sigma_offset_s + VERIFY_TOLERANCE_S:
        warns.append(
            AlignWarning(
                AlignWarningKind.OTHER,
                f"the recorder's clocks say offset {rel.offset_s:+.3f} s but the motion says "
                f"{chk.offset_s:+.3f} ± {chk.sigma_offset_s:.3f} s: a latency of {diff:+.3f} s "
                "between the streams (e.g. GPS records stamped on arrival)? The clocks' "
                "value is used; --offset overrides it",
            )
        )
    rel = ClockRelation(
        rel.offset_s,
        rel.sigma_offset_s,
        rel.drift_ppm,
        rel.sigma_drift_ppm,
        rel.t_mid_gps_ns,
        rel.method,
        chk.ambiguity,
        chk.trial_offsets_s,
        chk.trial_cost,
    )
    return rel, warns


__all__ = ["BESIDE_MAX_SAMPLES", "Check", "known", "meanwhile", "relate_start"]
