"""sim — An-148-style flight simulator: trajectory truth on WGS-84, a nonlinear strapdown INS
with injected errors, a GNSS reference with its own clock, and the truth files.

It writes logs through ``ingest``'s writers and imports nothing to the right of ``ingest``.

Usage::

    from sim import SimConfig, simulate, write_flight
    flight = simulate(SimConfig(profile="racetrack", duration_s=5400, seed=3, gnss_rate_hz=10))
    flight.ins_log, flight.gnss_log, flight.combined_log, flight.truth

Frames and units follow :mod:`ingest` (NED, body FRD, ``C_nb`` body → NED, SI inside).
"""

from sim.clock import ClockTruth
from sim.config import SimConfig
from sim.errors import SimConfigError, SimError
from sim.flight import SimFlight, n_imu_steps, simulate
from sim.truth import SimTruth
from sim.write import write_flight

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
