"""Fuzzing ``ingest.read_log`` in CI: a seeded subset of the harness and the reproducer corpus.

Every mutant is read in a forked child (``fuzz.runner``: timeout, address-space limit), so a
crash, a hang or a memory blow-up fails the test instead of the test process. The long runs
are ``python -m fuzz`` (README); the reproducers in ``tests/fuzz_corpus/`` are crashers they
found, stored as edits of the deterministic seeds (``fuzz.corpus``).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fuzz.corpus import materialise
from fuzz.frames import bag_bomb, bag_records, bag_unindex, mcap_bomb, mcap_records
from fuzz.mutators import MUTATORS, mutants
from fuzz.runner import Outcome, run_mutant
from fuzz.seeds import Seed, write_seeds
from ingest import read_log
from ingest.errors import WarningKind

CORPUS = Path(__file__).parent / "fuzz_corpus"
#: mutants per format in CI (the long run does thousands)
CI_MUTANTS = 40
#: peak resident memory a mutant may add [bytes]: seeds are 17-125 kB
PEAK_LIMIT_BYTES = 256 << 20


@pytest.fixture(scope="module")
def seeds(tmp_path_factory: pytest.TempPathFactory) -> list[Seed]:
    return write_seeds(tmp_path_factory.mktemp("seeds"))


@pytest.mark.parametrize("fmt", sorted(MUTATORS))
def test_seeded_mutants_never_crash_hang_or_blow_up(
    fmt: str, seeds: list[Seed], tmp_path: Path
) -> None:
    mine = [s for s in seeds if s.fmt == fmt]
    bad = []
    for m in mutants(mine, CI_MUTANTS, rng_seed=14):
        path = m.write(tmp_path / f"m{m.index}{'' if m.seed.path.is_dir() else m.seed.path.suffix}")
        r = run_mutant(path, timeout_s=30.0)
        if r.outcome not in (Outcome.OK, Outcome.ERROR) or r.peak_rss_bytes > PEAK_LIMIT_BYTES:
            bad.append(
                f"#{m.index} {m.seed.variant} {m.mutator}: {r.outcome} {r.signature} "
                f"{r.message} peak {r.peak_rss_bytes >> 20} MiB"
            )
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("repro", sorted(CORPUS.glob("*.json")), ids=lambda p: p.stem)
def test_reproducer_gives_a_log_or_a_typed_error(
    repro: Path, seeds: list[Seed], tmp_path: Path
) -> None:
    rec = json.loads(repro.read_text(encoding="utf-8"))
    path = materialise(rec, seeds, tmp_path / "mutant")
    r = run_mutant(path, timeout_s=30.0)
    assert r.outcome in (Outcome.OK, Outcome.ERROR), (rec["signature"], r)
    if r.outcome is Outcome.ERROR:
        assert str(path) in r.message  # the error names the file


def test_mcap_damaged_chunk_is_skipped_and_the_others_kept(
    seeds: list[Seed], tmp_path: Path
) -> None:
    seed = next(s for s in seeds if s.variant == "zstd")
    buf = seed.path.read_bytes()
    chunk = [r for r in mcap_records(buf) if r.op == 0x06][2]
    bad = bytearray(buf)
    bad[chunk.offset + 80] ^= 0x10  # inside the compressed records
    path = tmp_path / "bad.mcap"
    path.write_bytes(bytes(bad))
    good, log = read_log(seed.path), read_log(path)
    assert log.ins is not None and good.ins is not None
    assert 0 < len(log.ins.data) < len(good.ins.data)
    crc = [w for w in log.warnings if w.kind is WarningKind.CRC]
    assert crc and crc[0].offset == chunk.offset


@pytest.mark.parametrize("declared_honestly", [True, False])
def test_mcap_compression_bomb_is_refused_within_memory(
    declared_honestly: bool, seeds: list[Seed], tmp_path: Path
) -> None:
    seed = next(s for s in seeds if s.variant == "zstd")
    buf = seed.path.read_bytes()
    chunk = [r for r in mcap_records(buf) if r.op == 0x06][1]
    size = 1 << 30 if declared_honestly else 1 << 28
    path = tmp_path / "bomb.mcap"
    path.write_bytes(mcap_bomb(buf, chunk, size))
    r = run_mutant(path, timeout_s=30.0, mem_budget_bytes=512 << 20)
    assert r.outcome is Outcome.OK, r
    assert r.peak_rss_bytes < 128 << 20


def test_ros1_unindexed_bz2_bomb_is_bounded(seeds: list[Seed], tmp_path: Path) -> None:
    seed = next(s for s in seeds if s.variant == "bz2")
    buf = bag_unindex(seed.path.read_bytes())
    assert buf is not None
    chunk = next(r for r in bag_records(buf) if r.op == 0x05)
    path = tmp_path / "bomb.bag"
    path.write_bytes(bag_bomb(buf, chunk, 1 << 28))
    r = run_mutant(path, timeout_s=60.0, mem_budget_bytes=512 << 20)
    assert r.outcome in (Outcome.OK, Outcome.ERROR), r
    assert r.peak_rss_bytes < 128 << 20
