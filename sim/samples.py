"""The sample flights committed in ``sample_logs/``: their settings and the one generator.

Regenerate them all with ``.venv/bin/python -m sim.samples`` (or ``sample_logs/generate.py``);
``tests/test_sim_samples.py`` checks that the committed files still decode to what this
produces now. Rates are chosen so that each file stays below 3 MB (ROS messages carry
covariance matrices: about 1 kB per INS row), and the raw IMU stream is left out.
"""

from __future__ import annotations

import argparse
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from sim.config import SimConfig
from sim.flight import SimFlight, simulate
from sim.write import FLIGHT_FORMATS as FORMATS
from sim.write import write_flight

REPO = Path(__file__).resolve().parents[1]
SAMPLE_DIR = REPO / "sample_logs"


@dataclass(frozen=True, slots=True)
class Sample:
    """One sample flight: a folder name, its configuration and how it is written."""

    name: str
    config: SimConfig
    formats: tuple[str, ...]
    split: bool = False
    gnss_formats: tuple[str, ...] | None = None
    description: str = field(default="")


SAMPLES: tuple[Sample, ...] = (
    Sample(
        "an148_20min",
        SimConfig(
            profile="an148",
            duration_s=1200.0,
            seed=1,
            imu_rate_hz=50.0,
            ins_rate_hz=2.0,
            gnss_rate_hz=1.0,
            ground_align_s=60.0,
        ),
        FORMATS,
        description="An-148-style flight (take-off, climb, short cruise, descent, landing), "
        "one recorder, every format; INS 2 Hz, GNSS 1 Hz on the INS clock",
    ),
    Sample(
        "racetrack_split",
        SimConfig(
            profile="racetrack",
            duration_s=900.0,
            seed=2,
            imu_rate_hz=50.0,
            ins_rate_hz=10.0,
            gnss_rate_hz=5.0,
            leg_s=240.0,
            clock_offset_s=-6.4,
            clock_drift_ppm=8.0,
        ),
        ("dataflash",),
        split=True,
        gnss_formats=("mcap",),
        description="cruise racetrack, two recorders: INS DataFlash (UTC wall clock, "
        "offset −6.4 s, drift 8 ppm) and GNSS reference MCAP (GPS time); INS 10 Hz, GNSS 5 Hz",
    ),
)


def flight(sample: Sample) -> SimFlight:
    """Simulate one sample flight (deterministic)."""
    return simulate(sample.config)


def generate(out_dir: Path = SAMPLE_DIR, names: tuple[str, ...] = ()) -> list[Path]:
    """(Re)write the sample folders under ``out_dir``; return every path written."""
    written: list[Path] = []
    for s in SAMPLES:
        if names and s.name not in names:
            continue
        target = out_dir / s.name
        if target.exists():
            shutil.rmtree(target)
        written += write_flight(
            flight(s), target, s.formats, s.split, imu=False, gnss_formats=s.gnss_formats
        )
    return written


def main() -> None:
    parser = argparse.ArgumentParser(description="Regenerate navcert's sample_logs/.")
    parser.add_argument("--out", type=Path, default=SAMPLE_DIR)
    parser.add_argument("names", nargs="*", help="sample names (default: all)")
    args = parser.parse_args()
    for p in generate(args.out, tuple(args.names)):
        size = sum(f.stat().st_size for f in p.rglob("*")) if p.is_dir() else p.stat().st_size
        print(f"{p}  {size / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
