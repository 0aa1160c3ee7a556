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

from ingest.lazy import lazy_face

if TYPE_CHECKING:
    from sim.clock import ClockTruth
    from sim.config import SimConfig
    from sim.errors import SimConfigError, SimError
    from sim.flight import SimFlight, n_imu_steps, simulate
    from sim.truth import SimTruth
    from sim.write import write_flight

#: public name -> the module that defines it (imported on first use: ingest.lazy)
_WHERE = {
    "ClockTruth": "sim.clock",
    "SimConfig": "sim.config",
    "SimConfigError": "sim.errors",
    "SimError": "sim.errors",
    "SimFlight": "sim.flight",
    "n_imu_steps": "sim.flight",
    "simulate": "sim.flight",
    "SimTruth": "sim.truth",
    "write_flight": "sim.write",
}
__getattr__, __dir__ = lazy_face("sim", _WHERE, globals())

__all__ = [
    "ClockTruth",
    "SimConfig",
    "SimConfigError",
    "SimError",
    "SimFlight",
    "SimTruth",
    "n_imu_steps",
    "simulate",
    "write_flight",
]
