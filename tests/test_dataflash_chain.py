"""The DataFlash chain scan's pieces against their plain definitions: the chain is what the
first candidate reaches, links are the same whichever chunks came before, the bracketing
shared by several quantities gives each one's own interpolation, the gather the bytes."""

from __future__ import annotations

import numpy as np

from ingest.ardupilot import chain as chain_mod
from ingest.ardupilot.chain import Links, chain
from ingest.ardupilot.fields import interp_at, interp_many
from ingest.ardupilot.layout import gather


def _reached(nxt: np.ndarray) -> np.ndarray:
    """The definition: follow the links from 0, one by one."""
    n, i, out = len(nxt), 0, []
    while i < n:
        out.append(i)
        i = int(nxt[i])
    return np.array(out, dtype=np.int64)


def _forward_links(rng: np.random.Generator, n: int, off_chain: int) -> np.ndarray:
    """Links that point forward (or out, n): mostly i -> i + 1, with ``off_chain`` nodes the
    chain skips, some of them linked into runs of off-chain nodes."""
    nxt = np.arange(1, n + 1)
    skipped = np.sort(rng.choice(np.arange(1, n - 1), size=off_chain, replace=False))
    for s in skipped[::-1]:
        prev = s - 1
        while prev in set(skipped.tolist()):
            prev -= 1
        nxt[prev] = nxt[s]  # the chain jumps over s
        nxt[s] = min(n, s + int(rng.integers(1, 40)))  # s itself links anywhere ahead
    return nxt


def test_the_chain_is_what_the_first_candidate_reaches() -> None:
    rng = np.random.default_rng(5)
    for trial in range(300):
        n = int(rng.integers(2, 400))
        nxt = _forward_links(rng, n, int(rng.integers(0, max(1, n // 4))))
        assert np.array_equal(chain(nxt), _reached(nxt)), trial


def test_a_long_run_off_the_chain_falls_back_to_pointer_doubling() -> None:
    n = 200
    nxt = np.arange(1, n + 1)
    nxt[0] = 100  # 1 … 99 form a run no chain node links to: one round removes one node
    assert chain_mod.FIXED_POINT_ROUNDS < 99
    assert np.array_equal(chain(nxt), _reached(nxt))


def _records(rng: np.random.Generator, n: int, lens: np.ndarray) -> bytes:
    types = [t for t in range(256) if lens[t] > 0]
    out = bytearray()
    for _ in range(n):
        t = int(rng.choice(types))
        out += (
            bytes((0xA3, 0x95, t))
            + rng.integers(0, 256, int(lens[t]) - 3).astype(np.uint8).tobytes()
        )
    return bytes(out)


def test_links_do_not_depend_on_the_chunks_looked_up_before() -> None:
    rng = np.random.default_rng(9)
    lens = np.zeros(257, np.int64)
    lens[[10, 20, 30]] = [12, 40, 90]
    data = _records(rng, 3000, lens)
    buf = np.frombuffer(data, np.uint8)
    reused = Links(buf)
    spans = [(0, 40_000), (30_000, 60_000), (5_000, 20_000), (59_000, len(buf))]
    for lo, hi in spans:
        a = reused.of(lo, hi, hi + 300, lens)
        b = Links(buf).of(lo, hi, hi + 300, lens)
        for x, y in zip(a, b, strict=True):
            assert np.array_equal(x, y)


def test_shared_bracketing_gives_each_quantitys_own_interpolation() -> None:
    rng = np.random.default_rng(3)
    ts = np.sort(rng.choice(10_000, 400, replace=False)).astype(np.int64)
    t = np.sort(rng.integers(-100, 10_100, 900)).astype(np.int64)
    a, b, c = (rng.standard_normal(400) for _ in range(3))
    b[[5, 50]] = np.nan  # another set of NaN samples than a's (none)
    c[[5, 50]] = np.nan  # the same as b's: shared
    for got, v in zip(interp_many(t, ts, [a, b, c]), (a, b, c), strict=True):
        assert np.array_equal(got, interp_at(t, ts, v), equal_nan=True)


def test_gather_gives_the_bytes_at_each_offset() -> None:
    rng = np.random.default_rng(1)
    buf = rng.integers(0, 256, 5000).astype(np.uint8)
    offsets = np.sort(rng.choice(5000 - 17, 300, replace=False))
    want = np.stack([buf[o : o + 17] for o in offsets])
    got = gather(buf, offsets, 17)
    assert got.shape == (300, 17) and got.flags.c_contiguous
    assert np.array_equal(got, want)
