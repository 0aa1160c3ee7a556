"""The clock relation INS → reference: given, known from one recorder's clock, or estimated.

See :class:`align.pair.ClockRelation` for the definition (``t_ref = t_ins + offset +
drift·(t_ins − t_mid)``, ``t_ins`` after the INS clock's own conversion to GPS time).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from align.errors import AlignmentError
from align.geodesy import C_en_from_latlon, ecef_from_llh, ned_from_ecef_vec
from align.match import COARSE_MAX_EPOCHS, NoMotionError, match_clocks, wide_search
from align.nominal import NominalClock, reconcile, unverified
from align.pair import AlignWarning, AlignWarningKind, ClockRelation
from align.reference import RefEpochs
from align.signatures import ins_error_signatures, integrate_signatures
from align.timesys import gps_range_text
from navbase import rotation
from navbase.units import NS_PER_S

if TYPE_CHECKING:
    from align.options import AlignOptions

#: the match is called ambiguous above this ratio (best / second-best local minimum)
AMBIGUOUS_RATIO = 0.5
#: with a known clock, a motion match further than this plus 3σ from it is warned about (s)
VERIFY_TOLERANCE_S = 0.02
#: the hint of a refusal for want of a clock relation
OFFSET_HINT = "give the INS → reference clock offset with --offset (s) if it is known"


@dataclass(frozen=True, slots=True)
class Timing:
    """What :func:`relate` needs about the two streams' times (int64 ns)."""

    t_ins_nominal_ns: np.ndarray  # INS on GPS time by its own clock (or raw, if not absolute)
    ins_absolute: bool
    t_ref_ns: np.ndarray  # reference epochs on GPS time (m,)
    ref_usable: np.ndarray  # (m,) bool
    t_gnss_nominal_ns: np.ndarray | None  # reference epochs by the GNSS stream's own clock
    shared: bool  # same recorder clock as the INS, or linked to it
    q_nb_ins: np.ndarray | None = None  # INS attitude quaternions at its samples (n, 4), if logged
    pos_ins_e_m: np.ndarray | None = None  # INS antenna position, ECEF (n, 3) [m]
    nominal: NominalClock | None = None  # what the recording's clocks say (align.nominal)


def attitude_at(q_nb: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """C_nb (p, 3, 3) at the INS samples ``rows`` (p,) from their quaternions ``q_nb`` (n, 4);
    NaN where a quaternion is incomplete. Made only where it is used: the whole flight's
    (540 000 samples at 3 h, 50 Hz) would cost ~0.05 s and 39 MB."""
    q = q_nb[rows]
    out = np.full((rows.shape[0], 3, 3), np.nan)
    good = np.isfinite(q).all(axis=1)
    out[good] = rotation.to_dcm(q[good])
    return out


def _mid_ns(t: Timing, prior_ns: int) -> int:
    """Middle of the overlap (INS nominal time), or of the INS span when there is none."""
    lo = max(int(t.t_ins_nominal_ns[0]) + prior_ns, int(t.t_ref_ns[0]))
    hi = min(int(t.t_ins_nominal_ns[-1]) + prior_ns, int(t.t_ref_ns[-1]))
    if hi <= lo:
        lo, hi = int(t.t_ins_nominal_ns[0]) + prior_ns, int(t.t_ins_nominal_ns[-1]) + prior_ns
    return lo + (hi - lo) // 2 - prior_ns


def _ref_velocity(
    ref: RefEpochs, use: np.ndarray, t_s: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Reference NED velocity (m, 3) and its 1σ (m,) at the used epochs.

    When the reference logs no velocity at all, it is differentiated from the positions
    (σ from the position σ); an axis it never logs (e.g. no vertical velocity) stays NaN.
    """
    v = ref.vel_ned_mps[use]
    sig = ref.sigma_vel_ned_mps[use, 0]
    if np.isfinite(v).any():
        return v, sig
    llh = ref.llh[use]
    v_e = np.gradient(ecef_from_llh(llh), t_s, axis=0)
    vd = ned_from_ecef_vec(C_en_from_latlon(llh[:, 0], llh[:, 1]), v_e)
    step = np.gradient(t_s)
    sd = np.sqrt(2.0) * ref.sigma_pos_ned_m[use, 0] / np.maximum(2 * step, 1e-3)
    return vd, sd


def match_relation(
    t: Timing,
    vel_ins: np.ndarray,
    ref: RefEpochs,
    opt: AlignOptions,
    files: str,
    prior_ns: int,
    window_s: float,
    given_drift_ppm: float | None,
    coarse_epochs: int = COARSE_MAX_EPOCHS,
) -> tuple[ClockRelation, list[AlignWarning]]:
    use = t.ref_usable & np.isfinite(ref.llh).all(axis=1)
    t0 = int(t.t_ref_ns[use][0])
    tr = (t.t_ref_ns[use] - t0).astype(np.float64) / NS_PER_S
    v_ref, s_ref = _ref_velocity(ref, use, tr)
    axes = np.isfinite(v_ref).any(axis=0) & np.isfinite(vel_ins).any(axis=0)
    good_i = np.isfinite(vel_ins[:, axes]).all(axis=1)
    ti = (t.t_ins_nominal_ns[good_i] + prior_ns - t0).astype(np.float64) / NS_PER_S
    vi = vel_ins[good_i][:, axes]
    good_r = np.isfinite(v_ref[:, axes]).all(axis=1)
    tr, v_ref, s_ref = tr[good_r], v_ref[good_r][:, axes], s_ref[good_r]
    if ti.shape[0] < 3 or tr.shape[0] < 3:
        raise AlignmentError(f"{files}: too few INS or reference velocities to match the clocks")
    nuisance = None
    if opt.fit_ins_errors:
        rows = np.flatnonzero(good_i)
        q_nb = t.q_nb_ins
        att = None if q_nb is None else lambda i: attitude_at(q_nb, rows[i])
        t_nz, val = ins_error_signatures(ti, vel_ins[rows], att)
        nuisance = (t_nz, np.nan_to_num(val)[:, axes, :])
    fine = None
    if not np.isfinite(ref.vel_ned_mps[use]).any() and t.pos_ins_e_m is not None:
        # no reference velocity: fine fit on horizontal positions (antenna), local frame
        llh_r = ref.llh[use]
        x0 = ecef_from_llh(llh_r[:1])
        C0 = np.repeat(C_en_from_latlon(llh_r[:1, 0], llh_r[:1, 1]), llh_r.shape[0], 0)
        p_ref = ned_from_ecef_vec(C0, ecef_from_llh(llh_r) - x0)[:, :2]
        gp = np.isfinite(t.pos_ins_e_m).all(axis=1)
        Ci = np.repeat(C0[:1], int(gp.sum()), 0)
        p_ins = ned_from_ecef_vec(Ci, t.pos_ins_e_m[gp] - x0)[:, :2]
        tp = (t.t_ins_nominal_ns[gp] + prior_ns - t0).astype(np.float64) / NS_PER_S
        tr_all = (t.t_ref_ns[use] - t0).astype(np.float64) / NS_PER_S
        fine = (tp, p_ins, tr_all, p_ref, ref.sigma_pos_ned_m[use, 0])
        if nuisance is not None:
            pos_sig = integrate_signatures(nuisance[0], nuisance[1])
            nuisance = (nuisance[0], pos_sig[:, :2, :] if pos_sig.shape[1] >= 2 else pos_sig)
    lo_i = int(t.t_ins_nominal_ns[0]) + prior_ns
    hi_i = int(t.t_ins_nominal_ns[-1]) + prior_ns
    w_ns = round(window_s * NS_PER_S)
    if hi_i + w_ns < int(t.t_ref_ns[use][0]) or lo_i - w_ns > int(t.t_ref_ns[use][-1]):
        raise AlignmentError(
            f"{files}: INS and GNSS do not overlap in time, even with the clock offset "
            f"searched ±{window_s:g} s: INS "
            f"{gps_range_text(lo_i, hi_i)}, GNSS "
            f"{gps_range_text(int(t.t_ref_ns[use][0]), int(t.t_ref_ns[use][-1]))}"
        )
    mid_ns = _mid_ns(t, prior_ns)
    t_mid_s = (mid_ns + prior_ns - t0) / NS_PER_S
    try:
        m = match_clocks(
            ti,
            vi,
            tr,
            v_ref,
            s_ref,
            t_mid_s,
            window_s=window_s,
            wide=False,
            highpass_s=opt.highpass_s,
            given_drift_ppm=given_drift_ppm,
            max_gap_s=opt.max_interp_gap_s,
            nuisance=nuisance,
            coarse_epochs=coarse_epochs,
            fine=fine,
        )
    except NoMotionError as err:
        raise AlignmentError(
            f"{files}: cannot estimate the INS → reference clock offset: {err}; the clocks "
            f"of the two streams are not linked either; {OFFSET_HINT}"
        ) from err
    warns: list[AlignWarning] = []
    if m.ambiguity > AMBIGUOUS_RATIO:
        warns.append(
            AlignWarning(
                AlignWarningKind.AMBIGUOUS_MATCH,
                "the clock match is ambiguous: the second-best offset costs only "
                f"{1 / m.ambiguity:.2f}× "
                f"the best (ratio {m.ambiguity:.2f}); check the offset or give --offset",
            )
        )
    if not m.drift_estimated and given_drift_ppm is None:
        warns.append(
            AlignWarning(
                AlignWarningKind.ASSUMED,
                "clock drift not observable from this flight's motion; assumed 0 ppm",
            )
        )
    rel = ClockRelation(
        offset_s=prior_ns / NS_PER_S + m.offset_s,
        sigma_offset_s=m.sigma_offset_s,
        drift_ppm=m.drift_ppm,
        # held drift: 0 when given, else the 1σ the data left it with (not observable)
        sigma_drift_ppm=(
            m.sigma_drift_ppm if np.isfinite(m.sigma_drift_ppm) and given_drift_ppm is None else 0.0
        ),
        t_mid_gps_ns=mid_ns,
        method="estimated",
        ambiguity=m.ambiguity,
        trial_offsets_s=prior_ns / NS_PER_S + m.trial_offsets_s,
        trial_cost=m.trial_cost,
    )
    return rel, warns


def relate(
    t: Timing,
    llh_ins: np.ndarray,
    vel_ins: np.ndarray,
    ref: RefEpochs,
    opt: AlignOptions,
    files: str,
) -> tuple[ClockRelation, list[AlignWarning]]:
    """The clock relation for this flight, and warnings about how it was found."""
    del llh_ins  # positions are not used: an offset is confounded with an along-track error
    if opt.given_offset_s is not None:
        return ClockRelation(
            opt.given_offset_s, 0.0, opt.given_drift_ppm or 0.0, 0.0, _mid_ns(t, 0), "given"
        ), []
    if t.shared:
        from align.known import known  # it builds on this module's match

        return known(t, vel_ins, ref, opt, files)
    if t.nominal is not None and t.ins_absolute:
        return _nominal(t, t.nominal, vel_ins, ref, opt, files)
    prior_ns = 0
    warns: list[AlignWarning] = []
    if not t.ins_absolute:
        use = t.ref_usable
        t0 = int(t.t_ref_ns[use][0])
        tr = (t.t_ref_ns[use] - t0) / NS_PER_S
        v_ref, _ = _ref_velocity(ref, use, tr)
        axes = np.isfinite(v_ref).any(axis=0) & np.isfinite(vel_ins).any(axis=0)
        gi = np.isfinite(vel_ins[:, axes]).all(axis=1)
        gr = np.isfinite(v_ref[:, axes]).all(axis=1)
        ti = (t.t_ins_nominal_ns[gi] - t.t_ins_nominal_ns[0]) / NS_PER_S
        try:
            lag, ncc = wide_search(ti, vel_ins[gi][:, axes], tr[gr], v_ref[gr][:, axes])
        except NoMotionError as err:
            raise AlignmentError(
                f"{files}: cannot find the INS in the reference record: {err}; the INS clock "
                f"has no absolute time; {OFFSET_HINT}"
            ) from err
        prior_ns = t0 - int(t.t_ins_nominal_ns[0]) + round(lag * NS_PER_S)
        warns.append(
            AlignWarning(
                AlignWarningKind.OTHER,
                f"the INS clock has no absolute time; found it in the reference record by velocity "
                f"cross-correlation (peak {ncc:.2f}), lag {prior_ns / NS_PER_S:.3f} s",
            )
        )
    rel, w = match_relation(
        t, vel_ins, ref, opt, files, prior_ns, opt.max_offset_search_s, opt.given_drift_ppm
    )
    return rel, warns + w


def _nominal(
    t: Timing,
    nominal: NominalClock,
    vel_ins: np.ndarray,
    ref: RefEpochs,
    opt: AlignOptions,
    files: str,
) -> tuple[ClockRelation, list[AlignWarning]]:
    """Two unlinked absolute clocks: the recording's relation, checked by the motion match
    over the whole offset search window around it (:mod:`align.nominal`)."""
    nom = nominal.at(_mid_ns(t, round(nominal.offset_s * NS_PER_S)))
    prior_ns = round(nom.offset_s * NS_PER_S)
    try:
        chk, w = match_relation(
            t, vel_ins, ref, opt, files, prior_ns, opt.max_offset_search_s, opt.given_drift_ppm
        )
    except AlignmentError as err:
        cause = err.__cause__ if isinstance(err.__cause__, NoMotionError) else err
        reason = str(cause).removeprefix(f"{files}: ")
        return unverified(nom, reason)
    if chk.ambiguity > AMBIGUOUS_RATIO:
        return unverified(nom, f"the velocity match is ambiguous, ratio {chk.ambiguity:.2f}")
    return reconcile(nom, chk, w)
