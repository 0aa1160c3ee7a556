"""The DataFlash scanner's compiled fast path (ingest.ardupilot.walk) against the NumPy scanner:
on every undamaged log it completes and gives the same scan; on damage it gives up, so that the
NumPy scanner's result (and warnings) stand; random damage never makes it disagree or crash.
The compiled header search (ingest.ardupilot.native.find) gives NumPy's offsets."""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from ingest import IngestError, RoleOverrides, load_flight
from ingest.ardupilot import native
from ingest.ardupilot import walk as walk_mod
from ingest.ardupilot.dataflash import _wanted
from ingest.ardupilot.layout import FMT_TYPE, HEAD1, HEAD2, MessageFormat, find_headers
from ingest.ardupilot.scan import ScanResult, _tables, open_buffer, scan
from tests.conftest import REAL_LOGS

REPO = Path(__file__).resolve().parents[1]
SAMPLES = sorted((REPO / "sample_logs").glob("*/*.bin"))
KEEP = _wanted(RoleOverrides(read_imu=True))


@contextmanager
def _numpy_only() -> Iterator[None]:
    old = os.environ.get(walk_mod.NO_WALK_ENV)
    os.environ[walk_mod.NO_WALK_ENV] = "1"
    try:
        yield
    finally:
        if old is None:
            del os.environ[walk_mod.NO_WALK_ENV]
        else:
            os.environ[walk_mod.NO_WALK_ENV] = old


def _same(a: ScanResult, b: ScanResult) -> None:
    assert a.counts == b.counts
    assert a.first_time == b.first_time and a.last_time == b.last_time
    assert a.end_offset == b.end_offset and a.size_bytes == b.size_bytes
    assert a.formats.keys() == b.formats.keys()
    assert a.offsets.keys() == b.offsets.keys()
    for t in a.offsets:
        assert a.offsets[t].dtype == b.offsets[t].dtype == np.int64
        assert np.array_equal(a.offsets[t], b.offsets[t]), t
    assert [(w.kind, w.message, w.offset, w.count) for w in a.warnings] == [
        (w.kind, w.message, w.offset, w.count) for w in b.warnings
    ]


def _both(path: Path) -> tuple[ScanResult, ScanResult]:
    buf, _ = open_buffer(path)
    fast = scan(path, buf, KEEP)
    with _numpy_only():
        slow = scan(path, buf, KEEP)
    return fast, slow


def _outcome(path: Path, walk: bool) -> ScanResult | Exception:
    """The scan of ``path`` (with the walk, or the NumPy scanner only), or what it raised."""
    try:
        buf, _ = open_buffer(path)
        if walk:
            return scan(path, buf, KEEP)
        with _numpy_only():
            return scan(path, buf, KEEP)
    except Exception as err:  # compared below, not swallowed
        return err


def _formats(path: Path) -> dict[int, MessageFormat]:
    buf, _ = open_buffer(path)
    return scan(path, buf, KEEP).formats


def _walks(buf: np.ndarray, formats: dict[int, MessageFormat]) -> bool:
    """Whether the compiled walk completes on ``buf`` with the scan's final formats."""
    lens, lead, keep_ids = _tables(formats, KEEP)
    return walk_mod.walk(buf, lens, lead, keep_ids, 0, walk_mod.tallies()) is not None


def test_the_walk_is_built_where_a_compiler_is() -> None:
    """setup.sh builds it with the package (pyproject: optional, so a machine without a C
    compiler still installs); where a compiler exists it must have been built."""
    if not (shutil.which("cc") or shutil.which("gcc")):
        pytest.skip("no C compiler on this machine: the NumPy scanner reads every log")
    assert walk_mod.available(), "ingest.ardupilot._walk was not built (pip install -e .)"


@pytest.mark.parametrize("path", SAMPLES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_the_walk_completes_on_undamaged_samples_and_agrees(path: Path) -> None:
    if not walk_mod.available():
        pytest.skip("the compiled walk is not built here")
    buf, _ = open_buffer(path)
    assert _walks(buf, _formats(path))
    fast, slow = _both(path)
    _same(fast, slow)
    assert not slow.warnings


def test_the_walk_agrees_on_real_logs() -> None:
    """Third-party logs (../shared/real_logs): where the walk completes, the same scan; where it
    gives up (a truncated or damaged real log), the NumPy scanner's result stands."""
    if not REAL_LOGS.is_dir():
        pytest.skip(f"real logs folder {REAL_LOGS} is absent (set NAVCERT_REAL_LOGS)")
    if not walk_mod.available():
        pytest.skip("the compiled walk is not built here")
    paths = sorted(REAL_LOGS.rglob("*.bin")) + sorted(REAL_LOGS.rglob("*.BIN"))
    assert paths, f"no DataFlash logs under {REAL_LOGS}"
    completed = 0
    for path in paths:
        buf, _ = open_buffer(path)
        fast, slow = _both(path)
        _same(fast, slow)
        completed += _walks(buf, slow.formats)
    assert completed >= 1  # dronekit_la_log171.bin is undamaged


def _damaged(tmp_path: Path, name: str, data: bytes) -> Path:
    p = tmp_path / f"{name}.bin"
    p.write_bytes(data)
    return p


def test_the_walk_gives_up_on_damage_and_the_numpy_scan_stands(tmp_path: Path) -> None:
    if not walk_mod.available():
        pytest.skip("the compiled walk is not built here")
    src = next(p for p in SAMPLES if p.name == "flight.bin")
    data = src.read_bytes()
    mid = len(data) // 2
    cut = mid + 1  # inside a record, almost surely: checked by the warning below
    cases = {
        "truncated": data[:cut],
        "garbage": data[:mid] + b"\x00\x01garbage\xff" + data[mid:],
        "prefix": b"\x00" * 7 + data,
        "header": data[:mid] + bytes([data[mid] ^ 0xFF]) + data[mid + 1 :],
    }
    for name, blob in cases.items():
        path = _damaged(tmp_path, name, blob)
        b2, _ = open_buffer(path)
        fast, slow = _both(path)
        _same(fast, slow)
        if name != "header":  # a flipped byte may fall inside a payload: then nothing is lost
            assert slow.warnings, name
            assert not _walks(b2, slow.formats), name


def test_random_damage_never_makes_the_walk_disagree(tmp_path: Path) -> None:
    """Truncations and byte flips anywhere (also inside headers and FMT records): the scan with
    the walk equals the NumPy scan, warnings included, and nothing crashes."""
    if not walk_mod.available():
        pytest.skip("the compiled walk is not built here")
    src = next(p for p in SAMPLES if p.name == "flight.bin")
    data = bytearray(src.read_bytes())
    rng = np.random.default_rng(15)
    for trial in range(40):
        blob = bytearray(data)
        for _ in range(int(rng.integers(1, 6))):
            at = int(rng.integers(0, len(blob)))
            blob[at] = int(rng.integers(0, 256))
        if trial % 3 == 0:
            blob = blob[: int(rng.integers(len(blob) // 2, len(blob)))]
        path = _damaged(tmp_path, f"t{trial}", bytes(blob))
        fast, slow = _outcome(path, walk=True), _outcome(path, walk=False)
        if isinstance(fast, ScanResult) and isinstance(slow, ScanResult):
            _same(fast, slow)
        else:  # a typed ingest error: the same one with and without the walk
            assert type(fast) is type(slow), (trial, fast, slow)
            assert isinstance(fast, IngestError), (trial, fast)


def test_a_flight_reads_the_same_with_and_without_the_walk() -> None:
    """End to end through the reader: the same streams, bit for bit."""
    if not walk_mod.available():
        pytest.skip("the compiled walk is not built here")
    src = next(p for p in SAMPLES if p.name == "flight.bin")
    a = load_flight(src)
    with _numpy_only():
        b = load_flight(src)
    for role in ("ins", "gnss", "imu"):
        sa, sb = getattr(a, role), getattr(b, role)
        assert (sa is None) == (sb is None), role
        if sa is not None:
            assert sa.data.equals(sb.data), role
    assert a.sources[0].messages == b.sources[0].messages
    assert a.sources[0].sha256 == b.sources[0].sha256


def test_the_compiled_header_search_agrees_with_numpy() -> None:
    """native.find (SSE2 compares, 16 positions at a time, and a byte-by-byte tail) against
    NumPy's comparisons: random bytes with planted headers, some in the last bytes and some cut
    short by the buffer's end; one type byte or any; ranges at the edges and past them."""
    if not native.available():
        pytest.skip("the compiled walk is not built here")
    rng = np.random.default_rng(15)
    checked = 0
    for n in (0, 1, 2, 3, 15, 16, 17, 18, 19, 40, 1_000, 70_003):
        buf = rng.integers(0, 256, n, dtype=np.uint8)
        for at in {*rng.integers(0, max(n, 1), max(n // 20, 1)).tolist(), n - 3, n - 2, n - 1}:
            if 0 <= at < n:
                head = bytes((HEAD1, HEAD2, FMT_TYPE))[: n - at]
                buf[at : at + len(head)] = np.frombuffer(head, np.uint8)
        ranges = [(0, n), (1, n - 1), (5, 21), (max(n - 20, 0), n + 5), (3, 3), (7, 2), (0, 10**9)]
        for third in (None, FMT_TYPE, 0):
            for lo, hi in ranges:
                fast = find_headers(buf, lo, hi, third)
                with _numpy_only():
                    slow = find_headers(buf, lo, hi, third)
                assert fast.dtype == slow.dtype == np.int64
                assert np.array_equal(fast, slow), (n, third, lo, hi)
                checked += len(slow)
    assert checked > 1_000  # the planted headers were found, not only empty ranges compared
