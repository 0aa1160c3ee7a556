"""Mutators: generic byte edits (:mod:`fuzz.edits`) and structure-aware edits per format
(:mod:`fuzz.structured`).

A mutator takes the seed's bytes (for a ROS 2 bag folder: its files by name) and a seeded
``random.Random`` and returns the edited files. :func:`mutants` yields :class:`Mutant`
descriptions, reproducible from ``(seed, index)``.
"""

from __future__ import annotations

import random
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from fuzz.edits import GENERIC, Files, Mutator
from fuzz.seeds import Seed
from fuzz.structured import DATAFLASH, MCAP, ROS1, ROS2, TLOG

__all__ = ["GENERIC", "MUTATORS", "Files", "Mutant", "Mutator", "mutants", "seed_files"]

#: format -> its structure-aware mutators (generic ones are added for every format)
MUTATORS: dict[str, dict[str, Mutator]] = {
    "mcap": MCAP,
    "ros1": ROS1,
    "dataflash": DATAFLASH,
    "tlog": TLOG,
    "ros2": ROS2,
}


@dataclass(frozen=True, slots=True)
class Mutant:
    """One mutant: which seed, which mutator, its index, and the files to write."""

    seed: Seed
    mutator: str
    index: int
    files: Files

    def write(self, out: Path) -> Path:
        """Write the mutant at ``out`` (a file, or a folder for a bag folder seed)."""
        if self.seed.path.is_dir():
            out.mkdir(parents=True, exist_ok=True)
            for name, data in self.files.items():
                (out / name).write_bytes(data)
            return out
        out.write_bytes(self.files[""])
        return out


def seed_files(seed: Seed) -> Files:
    """The seed's bytes: ``{"": bytes}`` for a file, ``{name: bytes}`` for a folder."""
    if seed.path.is_dir():
        return {p.name: p.read_bytes() for p in sorted(seed.path.iterdir()) if p.is_file()}
    return {"": seed.path.read_bytes()}


def mutants(
    seeds: list[Seed], count: int, rng_seed: int, *, structured: float = 0.7
) -> Iterator[Mutant]:
    """``count`` mutants over ``seeds`` (round-robin), a share ``structured`` of them from the
    format's own mutators; mutant ``i`` is reproducible from ``(rng_seed, i)``."""
    originals = {s.path: seed_files(s) for s in seeds}
    for i in range(count):
        seed = seeds[i % len(seeds)]
        rng = random.Random(f"{rng_seed}:{i}")
        own = MUTATORS[seed.fmt]
        table = own if rng.random() < structured else GENERIC
        name = rng.choice(sorted(table))
        yield Mutant(seed, name, i, table[name](originals[seed.path], rng))
