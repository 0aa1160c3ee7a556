"""The :class:`AlignedPair`: INS and reference on one time base (GPS time) and one frame (NED).

All per-epoch arrays share the first axis ``n`` = number of reference epochs kept in the
flight's time overlap (epochs rejected or in gaps are kept in the arrays with
``valid[i] = False`` so that plots and the smoother can see them).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np

from ingest import IngestWarning, SourceInfo

if TYPE_CHECKING:  # pandas only in annotations: not imported at start-up
    import pandas as pd


class AlignWarningKind(StrEnum):
    GAP = "gap"
    OUTAGE = "outage"
    REJECTED = "rejected"
    CLOCK_JUMP = "clock_jump"
    AMBIGUOUS_MATCH = "ambiguous_match"
    LEAP_SECOND = "leap_second"
    SHORT_OVERLAP = "short_overlap"
    ASSUMED = "assumed"
    #: the clock relation comes from the recording's clocks and the motion could not check it
    CLOCK_UNVERIFIED = "clock_unverified"
    #: the motion contradicts the clock relation of the recording's clocks
    CLOCK_DISAGREEMENT = "clock_disagreement"
    OTHER = "other"


@dataclass(frozen=True, slots=True)
class AlignWarning:
    """A recoverable oddity found while aligning (time range in GPS seconds where it applies)."""

    kind: AlignWarningKind
    message: str
    t_start_gps_s: float | None = None
    t_end_gps_s: float | None = None
    count: int = 1

    def __str__(self) -> str:
        return f"[{self.kind}] {self.message}"


@dataclass(frozen=True, slots=True)
class ClockRelation:
    """How INS time maps onto the reference's GPS time base.

    ``t_ref = t_ins + offset_s + drift_ppm·1e-6·(t_ins − t_mid)`` with all times in seconds,
    ``t_ins`` being the INS timestamps after conversion of its own clock to GPS time, and
    ``t_mid`` = ``t_mid_gps_ns`` the middle of the flight. ``method`` is one of
    :data:`CLOCK_METHODS`: ``"estimated"`` (from the motion), ``"given"`` (user override,
    reported as such), ``"shared_clock"`` (one recorder), ``"link"`` (a link between the two
    streams' clocks), ``"nominal_link"`` (each stream's own absolute time, no link joining
    them, not verified by the motion: :mod:`align.nominal`) or ``"nominal_link_verified"``
    (the same, checked and refined by the motion match). ``ambiguity`` is the ratio of the
    second-best to the best match cost (< 1; near 1 means the match is not unambiguous).
    ``basis``: in words, what the relation rests on (empty when the method says it all).
    """

    offset_s: float
    sigma_offset_s: float
    drift_ppm: float
    sigma_drift_ppm: float
    t_mid_gps_ns: int
    method: str
    ambiguity: float = 0.0
    #: diagnostic curve for the report: trial offsets (s) and the match cost at each
    trial_offsets_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    trial_cost: np.ndarray = field(default_factory=lambda: np.zeros(0))
    basis: str = ""

    @property
    def uncertain(self) -> bool:
        """True when the relation is an estimate whose error the smoother should carry
        (:data:`UNCERTAIN_METHODS`); False for one clock, a link, or the user's word."""
        return self.method in UNCERTAIN_METHODS


#: every ``ClockRelation.method``
CLOCK_METHODS = (
    "estimated",
    "given",
    "shared_clock",
    "link",
    "nominal_link",
    "nominal_link_verified",
)
#: methods whose relation is uncertain: the 3-D smoother estimates a residual clock error
UNCERTAIN_METHODS = frozenset({"estimated", "nominal_link", "nominal_link_verified"})


@dataclass(frozen=True, slots=True)
class Gap:
    """A stretch of reference time where no usable INS − reference difference exists."""

    t_start_gps_ns: int
    t_end_gps_ns: int
    reason: str  # e.g. "reference outage", "INS gap", "rejected: fix type"


@dataclass(frozen=True, slots=True)
class AlignedPair:
    """INS − reference differences and the INS state at the reference epochs.

    Arrays (``n`` reference epochs):

    - ``t_gps_ns`` (n,) int64, GPS time of each reference epoch.
    - ``valid`` (n,) bool, epoch usable as a measurement.
    - ``ins_llh`` (n, 3): INS latitude [rad], longitude [rad], height [m] at the epoch,
      lever arm applied (i.e. the INS-predicted antenna position).
    - ``ref_llh`` (n, 3): reference latitude [rad], longitude [rad], height [m].
    - ``ins_vel_ned_mps`` (n, 3), ``ref_vel_ned_mps`` (n, 3) (NaN where the reference has none).
    - ``dpos_ned_m`` (n, 3): INS − reference position, the exact ECEF difference vector
      rotated into the local NED frame at the reference position [m] (error models that want
      curvilinear differences form them from ``ins_llh − ref_llh``).
    - ``dvel_ned_mps`` (n, 3): the INS's NED velocity components minus the reference's, each
      in its own local frame [m/s] (the phi-angle convention of the simulator's truth), NaN
      where the reference has no velocity.
    - ``sigma_pos_ned_m`` (n, 3), ``sigma_vel_ned_mps`` (n, 3): reference 1σ accuracies used
      as measurement noise.
    - ``C_nb`` (n, 3, 3) INS attitude at the epoch, or ``None`` when the log has none.
    - ``fsp_b_mps2`` (n, 3), ``rate_b_radps`` (n, 3): INS specific force / angular rate in
      body FRD at the epoch (averaged over the interval ending at it), or ``None``.

    ``ins_full`` is the whole INS stream with an added ``t_gps_ns`` column (INS timestamps
    mapped onto the reference time base through :attr:`clock`).
    """

    t_gps_ns: np.ndarray
    valid: np.ndarray
    ins_llh: np.ndarray
    ref_llh: np.ndarray
    ins_vel_ned_mps: np.ndarray
    ref_vel_ned_mps: np.ndarray
    dpos_ned_m: np.ndarray
    dvel_ned_mps: np.ndarray
    sigma_pos_ned_m: np.ndarray
    sigma_vel_ned_mps: np.ndarray
    C_nb: np.ndarray | None
    fsp_b_mps2: np.ndarray | None
    rate_b_radps: np.ndarray | None
    clock: ClockRelation
    lever_arm_b_m: np.ndarray
    ins_full: pd.DataFrame
    gaps: tuple[Gap, ...] = ()
    rejected: Mapping[str, int] = field(default_factory=dict)  # reason -> epochs rejected
    sources: tuple[SourceInfo, ...] = ()
    ingest_warnings: tuple[IngestWarning, ...] = ()
    warnings: tuple[AlignWarning, ...] = ()
    #: (n,) 1σ [s] of the INS time mapped onto each epoch by :attr:`clock`:
    #: sqrt(σ_offset² + (σ_drift·(t − t_mid))²); 0 for a shared clock, None if not computed.
    #: A timing error τ shows as v·τ in the position and a·τ in the velocity differences.
    sigma_time_s: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.t_gps_ns.shape[0])

    @property
    def t_s(self) -> np.ndarray:
        """Seconds since the first epoch, float64 (n,)."""
        t: np.ndarray = (self.t_gps_ns - self.t_gps_ns[0]).astype(np.float64) / 1e9
        return t

    @property
    def duration_s(self) -> float:
        return float(self.t_gps_ns[-1] - self.t_gps_ns[0]) / 1e9 if len(self) > 1 else 0.0
