"""Small seed logs for fuzzing, in the five formats and their compression variants.

A 20-second simulated flight (:mod:`sim`, without the raw IMU so that files stay at tens of
kB) written through :mod:`ingest`'s writers: ``.tlog``, DataFlash ``.bin``, MCAP with zstd
and lz4 chunks (small chunks, so that a file has several), ROS 1 bags uncompressed, bz2 and
lz4 (small chunks), ROS 2 bags with sqlite3 and MCAP storage.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from ingest import FlightLog

#: seconds of simulated flight in each seed
SEED_DURATION_S = 20.0
#: bytes of uncompressed messages per chunk in the chunked seeds
SEED_CHUNK_BYTES = 4096


@dataclass(frozen=True, slots=True)
class Seed:
    """One seed log: its ``fmt`` (an :data:`ingest.FORMATS` name), a variant label and path
    (a file, or a folder for ROS 2 bags)."""

    fmt: str
    variant: str
    path: Path


def _flight_log(fmt: str) -> FlightLog:
    from sim import SimConfig, adapt, simulate

    flight = simulate(
        SimConfig(
            profile="straight",
            duration_s=SEED_DURATION_S,
            seed=1,
            imu_rate_hz=20.0,
            ins_rate_hz=5.0,
            gnss_rate_hz=1.0,
        )
    )
    log, _ = adapt(replace(flight.combined_log, imu=None), fmt, clock=flight.truth.clock)
    return log


def _writers() -> list[tuple[str, str, str, Callable[[FlightLog, Path], None]]]:
    from ingest.ardupilot.write import dataflash
    from ingest.mavlink.write import tlog
    from ingest.ros.write import bag1 as ros1
    from ingest.ros.write import bag2 as ros2
    from ingest.ros.write import mcapfile

    def mcap_with(comp: str) -> Callable[[FlightLog, Path], None]:
        return lambda log, path: mcapfile.write(
            log,
            path,
            chunk_size=SEED_CHUNK_BYTES,
            compression=comp,  # type: ignore[arg-type]
        )

    def bag(comp: str) -> Callable[[FlightLog, Path], None]:
        return lambda log, path: ros1.write(
            log,
            path,
            compression=comp,  # type: ignore[arg-type]
            chunk_bytes=SEED_CHUNK_BYTES,
        )

    return [
        ("tlog", "plain", "flight.tlog", tlog.write),
        ("dataflash", "plain", "flight.bin", dataflash.write),
        ("mcap", "zstd", "flight_zstd.mcap", mcap_with("zstd")),
        ("mcap", "lz4", "flight_lz4.mcap", mcap_with("lz4")),
        ("mcap", "json", "flight_json.mcap", lambda log, p: mcapfile.write(log, p, "json")),
        ("ros1", "none", "flight_none.bag", bag("none")),
        ("ros1", "bz2", "flight_bz2.bag", bag("bz2")),
        ("ros1", "lz4", "flight_lz4.bag", bag("lz4")),
        ("ros2", "sqlite3", "flight_ros2_db3", lambda log, p: ros2.write(log, p, "sqlite3")),
        ("ros2", "mcap", "flight_ros2_mcap", lambda log, p: ros2.write(log, p, "mcap")),
    ]


def write_seeds(out_dir: Path, formats: tuple[str, ...] | None = None) -> list[Seed]:
    """Write the seed logs of ``formats`` (all five when None) into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    logs: dict[str, FlightLog] = {}
    seeds = []
    for fmt, variant, name, write in _writers():
        if formats is not None and fmt not in formats:
            continue
        path = out_dir / name
        if not path.exists():
            log = logs.get(fmt) or logs.setdefault(fmt, _flight_log(fmt))
            write(log, path)
        seeds.append(Seed(fmt, variant, path))
    return seeds
