"""Regression: the estimates of the sample flights stay within 1e-6 σ of a recorded engine.

``tests/data/engine_reference.json`` holds every source and derived estimate (value, σ) of both
models (the 3-D one with its vertical identification, and the channel model) on the two sample
flights, default options, as the engine computed them at commit e9ce7f5: joint Joseph updates
with a Cholesky solve, before the compiled kernels took the accepted components one after the
other. A speed change that moves any estimate by more than 1e-6 of its σ fails here. A change
of the model itself (meant to move the numbers) records a new reference, with the commit named
above: ``python -m tests.test_engine_reference --write``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_logs"
REFERENCE = ROOT / "tests" / "data" / "engine_reference.json"
FLIGHTS = [
    ("an148_20min/flight.bin", None),
    ("racetrack_split/flight_ins.bin", "racetrack_split/flight_gnss.mcap"),
]

#: (value, σ) by flight, model, table ("sources", "derived") and name
Estimates = dict[str, dict[str, dict[str, dict[str, list[float]]]]]


def estimates(ins: str, gnss: str | None) -> dict[str, dict[str, dict[str, list[float]]]]:
    """Every estimate of both models on one sample flight, default options."""
    from align import AlignOptions, align
    from estimate import SmootherOptions, run
    from ingest.registry import load_flight

    pair = align(load_flight(SAMPLES / ins, SAMPLES / gnss if gnss else None), AlignOptions())
    got = run(pair, "both", SmootherOptions())
    return {
        model.value: {
            table: {name: [s.value, s.sigma] for name, s in getattr(est, table).items()}
            for table in ("sources", "derived")
        }
        for model, est in got.by_model.items()
    }


@pytest.mark.parametrize("ins, gnss", FLIGHTS)
def test_the_sample_flights_estimates_are_the_recorded_engines(ins: str, gnss: str | None) -> None:
    want = json.loads(REFERENCE.read_text())[ins]
    got = estimates(ins, gnss)
    assert got.keys() == want.keys()
    for model, tables in want.items():
        for table, rows in tables.items():
            assert got[model][table].keys() == rows.keys(), (model, table)
            for name, (value, sigma) in rows.items():
                v, s = got[model][table][name]
                assert abs(v - value) <= 1e-6 * sigma, (model, name, v, value, sigma)
                assert s == pytest.approx(sigma, rel=1e-6), (model, name)


if __name__ == "__main__" and "--write" in sys.argv:
    data: Estimates = {ins: estimates(ins, gnss) for ins, gnss in FLIGHTS}
    REFERENCE.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(f"wrote {REFERENCE}")
