"""How to align: :class:`AlignOptions` (user choices and tuning, with units in the names)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class AlignOptions:
    """How to align. Times in s, lengths in m, drift in ppm.

    - ``given_offset_s`` / ``given_drift_ppm``: user's clock relation (method ``"given"``);
      a drift alone fixes the drift while the offset is still estimated.
    - ``lever_arm_b_m``: INS reference point → GNSS antenna, body FRD.
    - ``max_interp_gap_s``: no INS interpolation across a longer INS step.
    - ``min_fix_type`` (MAVLink numbering), ``max_sigma_h_m``: reference epochs rejected below /
      above these.
    - ``max_offset_search_s``: half-width of the offset search around the nominal conversion.
    - ``ros_time_is_gps``: ROS stamps are on GPS time (else UTC-like, the ROS convention).
    - ``highpass_s``: window of the moving average removed before the fine clock fit.
    - ``fit_ins_errors``: fit the velocity-error shapes of a heading error and accelerometer
      biases alongside the clock (in steady turns they mimic a clock offset).
    - ``verify_shared_clock``: also match the motion when the clocks are known, and warn
      when the data disagree with the clocks by more than 3σ + 20 ms (typically the GNSS
      latency of an autopilot log, whose GPS records are stamped on arrival).
    - ``check_clock_pieces``: with an estimated relation, match each piece of the flight
      again and invalidate pieces whose clock disagrees (an INS clock step).
    - ``estimate_shared_latency``: with known clocks, use the motion-matched offset (±1 s
      around the clocks' value) instead, method ``"estimated"``.
    - ``nominal_clock``: when the two streams are on clocks that no link joins but each
      carries absolute time, start from the relation those clocks state (``"nominal_link"``,
      checked by the motion); False: estimate it from the motion alone, as before.
    - ``nominal_clock_allowance_s``: 1σ allowed, on top of the link fit's own, for the
      difference between the autopilot's UTC (its SYSTEM_TIME, or the GPS week/ms it logs)
      and the reference receiver's time when the two streams are on two clocks that no link
      joins but each carries absolute time (method ``"nominal_link"``, :mod:`align.nominal`).
      50 ms: an autopilot sets its UTC from a GNSS fix it receives some tens of ms after the
      fix; the motion match checks it where the flight has speed or heading changes.
    - ``recorder_link_allowance_s``: the same allowance when the INS reaches the reference's
      clock only through the recorder's stamps of both streams' records (the GNSS fix and
      the INS output travel to the recorder with different latencies): 250 ms.
    - ``reference_sigma_h_m`` / ``reference_sigma_v_m`` / ``reference_sigma_vel_mps``: the
      reference's 1σ (horizontal, vertical position; velocity per axis) to use where the log
      states none, instead of the defaults by fix type (None: those defaults); with
      ``reference_sigma_replace`` they replace the stated accuracies of every epoch (a
      receiver whose stated accuracy is known to be wrong; the certified accuracy instead).
    """

    given_offset_s: float | None = None
    given_drift_ppm: float | None = None
    lever_arm_b_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    max_interp_gap_s: float = 1.0
    min_fix_type: int = 3
    max_sigma_h_m: float = 50.0
    max_offset_search_s: float = 10.0
    ros_time_is_gps: bool = False
    highpass_s: float = 120.0
    verify_shared_clock: bool = True
    check_clock_pieces: bool = True
    fit_ins_errors: bool = True
    estimate_shared_latency: bool = False
    nominal_clock: bool = True
    nominal_clock_allowance_s: float = 0.05
    recorder_link_allowance_s: float = 0.25
    reference_sigma_h_m: float | None = None
    reference_sigma_v_m: float | None = None
    reference_sigma_vel_mps: float | None = None
    reference_sigma_replace: bool = False
