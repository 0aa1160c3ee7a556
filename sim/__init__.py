"""sim — An-148-style flight simulator: trajectory truth on WGS-84, a nonlinear strapdown INS
with injected errors, a GNSS reference with its own clock, and the truth files.

It writes logs through ``ingest``'s writers and imports nothing to the right of ``ingest``.

Usage::

    from sim import SimConfig, simulate, write_flight
    flight = simulate(SimConfig(profile="racetrack", duration_s=5400, seed=3, gnss_rate_hz=10))
    flight.ins_log, flight.gnss_log, flight.combined_log, flight.truth

    write_flight(flight, "out/", formats=("tlog", "dataflash"), split=False)

or from the shell: ``navcert simulate --profile an148 --duration 20m --seed 1 --out DIR``.

Frames and units follow :mod:`ingest` (NED, body FRD, ``C_nb`` body → NED, SI inside).

The face also holds what ``navcert plan`` flies a plan with (the profile machinery:
:class:`Segment`, :func:`segment_durations`, :func:`build_profile`, :func:`truth_positions`,
the start time :func:`utc_iso_to_gps_ns` / :func:`utc_iso_from_gps_ns`), the choices of the
``navcert simulate`` command and the byte-level damage the benchmarks inflict.

Modules: :mod:`sim.config` (SimConfig), :mod:`sim.profile` (trajectories), :mod:`navbase.earth`
(WGS-84), :mod:`navbase.rotation` (quaternions), :mod:`sim.strapdown` (the INS mechanization and
its exact inverse), :mod:`sim.ins` (the INS run forward), :mod:`sim.imu` (sensor errors),
:mod:`sim.gnss` (reference fixes), :mod:`sim.clock` (recorder clocks), :mod:`sim.truth`
(truth tables), :mod:`sim.flight` (:func:`simulate`), :mod:`sim.write` (files),
:mod:`sim.verify` (decode checks), :mod:`sim.samples` (``sample_logs/``).

Truth conventions: errors are INS − truth; the attitude error φ (``tilt_*_rad``) is defined
by C_nb(INS) = (I − [φ×]) C_nb(true), so ``tilt_d_rad`` ≈ −(yaw_INS − yaw_true). The GNSS
``sigma_h_m`` is the 1σ of *each* horizontal axis. ``truth.errors`` is at the INS output
epochs (choose ``ins_rate_hz`` a multiple of ``gnss_rate_hz`` to have every reference epoch).
"""

from typing import TYPE_CHECKING

from navbase.lazy import lazy_face

if TYPE_CHECKING:
    from sim.clock import ClockTruth, utc_iso_from_gps_ns, utc_iso_to_gps_ns
    from sim.config import MODES, PROFILES, VERTICAL_AIDING, Segment, SimConfig
    from sim.damage import boot_clock_jump, corrupt_bursts, truncate
    from sim.errors import SimConfigError, SimError
    from sim.flight import SimFlight, n_imu_steps, simulate
    from sim.legs import segment_durations
    from sim.profile import build_profile
    from sim.strapdown import truth_positions
    from sim.truth import SimTruth
    from sim.write import FLIGHT_FORMATS, SIM_FORMATS, TLOG_CLOCKS, adapt, write_flight

#: public name -> the module that defines it (imported on first use: navbase.lazy)
_WHERE = {
    # simulating and writing a flight
    "MODES": "sim.config",
    "PROFILES": "sim.config",
    "VERTICAL_AIDING": "sim.config",
    "Segment": "sim.config",
    "SimConfig": "sim.config",
    "SimConfigError": "sim.errors",
    "SimError": "sim.errors",
    "SimFlight": "sim.flight",
    "n_imu_steps": "sim.flight",
    "simulate": "sim.flight",
    "ClockTruth": "sim.clock",
    "utc_iso_from_gps_ns": "sim.clock",
    "utc_iso_to_gps_ns": "sim.clock",
    "SimTruth": "sim.truth",
    "FLIGHT_FORMATS": "sim.write",
    "SIM_FORMATS": "sim.write",
    "TLOG_CLOCKS": "sim.write",
    "adapt": "sim.write",
    "write_flight": "sim.write",
    # the profile machinery (navcert plan)
    "segment_durations": "sim.legs",
    "build_profile": "sim.profile",
    "truth_positions": "sim.strapdown",
    # damage to a log's bytes
    "boot_clock_jump": "sim.damage",
    "corrupt_bursts": "sim.damage",
    "truncate": "sim.damage",
}
__getattr__, __dir__ = lazy_face("sim", _WHERE, globals())

__all__ = [
    "FLIGHT_FORMATS",
    "MODES",
    "PROFILES",
    "SIM_FORMATS",
    "TLOG_CLOCKS",
    "VERTICAL_AIDING",
    "ClockTruth",
    "Segment",
    "SimConfig",
    "SimConfigError",
    "SimError",
    "SimFlight",
    "SimTruth",
    "adapt",
    "boot_clock_jump",
    "build_profile",
    "corrupt_bursts",
    "n_imu_steps",
    "segment_durations",
    "simulate",
    "truncate",
    "truth_positions",
    "utc_iso_from_gps_ns",
    "utc_iso_to_gps_ns",
    "write_flight",
]
