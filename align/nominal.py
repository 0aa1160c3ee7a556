"""The nominal clock relation: what the recording's own clocks say, before any motion match.

When the INS reaches GPS or UTC time through a chain of clock links (MAVLink SYSTEM_TIME,
DataFlash GPS week/ms) and the reference carries its receiver's own UTC or GPS time, but no
link joins the two clocks, each stream's conversion to GPS time already states the relation
INS → reference: offset 0, drift 0 (:func:`nominal_clock`). Its 1σ is the link fit's
(``Conversion.sigma_s``, ``sigma_drift_ppm``) plus
:attr:`~align.options.AlignOptions.nominal_clock_allowance_s` for the autopilot's UTC against
the receiver's. When the INS reaches an absolute clock only through the recorder's wall clock,
the GNSS records' own recorder stamps close the loop (INS clock → recorder → receiver clock):
the relation is then the fitted line of that chain, with
:attr:`~align.options.AlignOptions.recorder_link_allowance_s` for the two streams' transport
latencies.

The motion match (:mod:`align.match`) checks and refines it (:func:`reconcile`):

- no usable motion (or an ambiguous match): the nominal relation, method ``"nominal_link"``,
  and a ``CLOCK_UNVERIFIED`` warning;
- a match that agrees within 3σ + :data:`AGREE_TOLERANCE_S`: the two combined by their
  inverse variances, method ``"nominal_link_verified"``;
- a match that disagrees: the motion's relation (method ``"estimated"``: an allowance is an
  assumption, the match a measurement) and a ``CLOCK_DISAGREEMENT`` warning.

Times are int64 ns on GPS time; offsets in s, drifts in ppm (see
:class:`~align.pair.ClockRelation`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from align.clock import ABSOLUTE, Conversion, link_path, map_along
from align.linkfit import chain_sigma
from align.pair import AlignWarning, AlignWarningKind, ClockRelation
from align.timesys import gps_ns_from_utc_ns
from ingest import ClockKind, ClockLink, Stream
from navbase.units import NS_PER_S

if TYPE_CHECKING:
    from align.options import AlignOptions

#: clocks whose time a receiver or an autopilot's GNSS-set clock keeps (not a PC's wall clock)
FIRM = (ClockKind.GPS, ClockKind.UTC)
#: the match agrees with the nominal relation within 3σ plus this (s)
AGREE_TOLERANCE_S = 0.02


@dataclass(frozen=True, slots=True)
class NominalClock:
    """The relation the recording's clocks state: ``offset_s + drift_ppm·1e-6·(t − t_fit)``
    [s] at INS nominal GPS time ``t`` (``t_fit_gps_ns``), with 1σ, and its basis in words."""

    offset_s: float
    drift_ppm: float
    t_fit_gps_ns: int
    sigma_offset_s: float
    sigma_drift_ppm: float
    basis: str

    def at(self, t_mid_gps_ns: int) -> ClockRelation:
        """The relation about ``t_mid_gps_ns``, method ``"nominal_link"``."""
        dt_s = (t_mid_gps_ns - self.t_fit_gps_ns) / NS_PER_S
        return ClockRelation(
            self.offset_s + self.drift_ppm * 1e-6 * dt_s,
            self.sigma_offset_s,
            self.drift_ppm,
            self.sigma_drift_ppm,
            t_mid_gps_ns,
            "nominal_link",
            basis=self.basis,
        )


def reference_absolute(gconv: Conversion, gnss: Stream, has_gps_column: bool) -> bool:
    """True when the reference epochs carry the receiver's own GPS or UTC time."""
    return has_gps_column or (gconv.method != "none" and gnss.clock in FIRM)


def nominal_clock(
    ins: Stream,
    gnss: Stream,
    links: tuple[ClockLink, ...],
    iconv: Conversion,
    t_ins_nominal_ns: np.ndarray,
    opt: AlignOptions,
    *,
    ros_is_gps: bool = False,
) -> NominalClock | None:
    """The nominal relation of an INS and a reference on two unlinked absolute clocks (module
    docstring), or None when the INS has no link chain to GPS/UTC time nor one through the
    recorder to the reference's clock. The caller checks that the reference is absolute."""
    mid = int(t_ins_nominal_ns[0] + (t_ins_nominal_ns[-1] - t_ins_nominal_ns[0]) // 2)
    if iconv.method.startswith("link:") and iconv.to_clock in FIRM:
        allow = opt.nominal_clock_allowance_s
        basis = (
            f"INS {ins.clock} clock through {iconv.method[5:]} to "
            f"{str(iconv.to_clock).upper()} (fit 1σ {iconv.sigma_s * 1e3:.2g} ms), reference "
            f"on its receiver's {str(gnss.clock).upper()} time; "
            f"{allow * 1e3:.0f} ms allowed for the one against the other"
        )
        return NominalClock(
            0.0, 0.0, mid, float(np.hypot(iconv.sigma_s, allow)), iconv.sigma_drift_ppm, basis
        )
    path = link_path(ins.clock_id, links, goal=gnss.clock_id)
    if path is None or gnss.clock not in ABSOLUTE:
        return None
    on_gnss, _, fits = map_along(ins.t_ns, ins.clock, path, links)
    if gnss.clock == ClockKind.GPS or (gnss.clock == ClockKind.ROS and ros_is_gps):
        t_alt = on_gnss
    else:
        t_alt = gps_ns_from_utc_ns(on_gnss)
    x_s = (t_ins_nominal_ns - mid).astype(np.float64) / NS_PER_S
    d_s = (t_alt - t_ins_nominal_ns).astype(np.float64) / NS_PER_S
    drift, offset = np.polyfit(x_s, d_s, 1) if x_s.shape[0] > 1 else (0.0, float(d_s[0]))
    sig_s, sig_d = chain_sigma(fits)
    allow = opt.recorder_link_allowance_s
    basis = (
        f"INS {ins.clock} clock to the reference's receiver clock through the recorder's "
        f"stamps ({' + '.join(f.source for f in fits)}; fit 1σ {sig_s * 1e3:.2g} ms); "
        f"{allow * 1e3:.0f} ms allowed for their transport latencies"
    )
    return NominalClock(
        float(offset), float(drift) * 1e6, mid, float(np.hypot(sig_s, allow)), sig_d, basis
    )


def unverified(nom: ClockRelation, reason: str) -> tuple[ClockRelation, list[AlignWarning]]:
    """The nominal relation kept, with the warning that the motion could not check it."""
    return nom, [
        AlignWarning(
            AlignWarningKind.CLOCK_UNVERIFIED,
            f"the clock relation could not be verified from the motion: {reason}. It is taken "
            f"from the recording's clocks ({nom.basis}): offset {nom.offset_s:+.3f} ± "
            f"{nom.sigma_offset_s:.3f} s, drift {nom.drift_ppm:+.3f} ± "
            f"{nom.sigma_drift_ppm:.3f} ppm; --offset overrides it",
        )
    ]


def reconcile(
    nom: ClockRelation, chk: ClockRelation, chk_warns: list[AlignWarning]
) -> tuple[ClockRelation, list[AlignWarning]]:
    """The nominal relation checked by the motion match ``chk``: combined when they agree,
    the match when they disagree (module docstring)."""
    dt_s = (nom.t_mid_gps_ns - chk.t_mid_gps_ns) / NS_PER_S
    chk = replace(
        chk, offset_s=chk.offset_s + chk.drift_ppm * 1e-6 * dt_s, t_mid_gps_ns=nom.t_mid_gps_ns
    )
    sig = float(np.hypot(chk.sigma_offset_s, nom.sigma_offset_s))
    diff = chk.offset_s - nom.offset_s
    if abs(diff) > 3.0 * sig + AGREE_TOLERANCE_S:
        return chk, [
            *chk_warns,
            AlignWarning(
                AlignWarningKind.CLOCK_DISAGREEMENT,
                f"the recording's clocks say offset {nom.offset_s:+.3f} ± "
                f"{nom.sigma_offset_s:.3f} s ({nom.basis}) but the motion says "
                f"{chk.offset_s:+.3f} ± {chk.sigma_offset_s:.3f} s ({diff:+.3f} s): the "
                "motion's value is used (is the INS recorder's UTC off?); --offset overrides it",
            ),
        ]
    w_n, w_m = max(nom.sigma_offset_s, 1e-9) ** -2, max(chk.sigma_offset_s, 1e-9) ** -2
    offset = (w_n * nom.offset_s + w_m * chk.offset_s) / (w_n + w_m)
    # a drift the match held (not observable) comes with the large 1σ the data left it, so
    # the link's drift wins the weighting, as it should
    drift, s_drift = nom.drift_ppm, nom.sigma_drift_ppm
    if chk.sigma_drift_ppm > 0 and np.isfinite(chk.sigma_drift_ppm) and nom.sigma_drift_ppm > 0:
        v_n, v_m = nom.sigma_drift_ppm**-2, chk.sigma_drift_ppm**-2
        drift = (v_n * nom.drift_ppm + v_m * chk.drift_ppm) / (v_n + v_m)
        s_drift = (v_n + v_m) ** -0.5
    rel = ClockRelation(
        float(offset),
        float((w_n + w_m) ** -0.5),
        float(drift),
        float(s_drift),
        nom.t_mid_gps_ns,
        "nominal_link_verified",
        chk.ambiguity,
        chk.trial_offsets_s,
        chk.trial_cost,
        basis=f"{nom.basis}; checked by the motion ({chk.offset_s:+.3f} ± "
        f"{chk.sigma_offset_s:.3f} s)",
    )
    # the match's own remarks (e.g. "drift assumed 0 ppm") do not apply: the clocks give it
    keep = [w for w in chk_warns if w.kind not in (AlignWarningKind.ASSUMED,)]
    return rel, keep
