"""A DataFlash log indexed ahead in a forked child (``ingest.ardupilot.prescan``): the read
uses the index only for the same file and message types, the index is the scan's own, and a
file the child cannot index (damaged, not DataFlash) is read, and refused, as before."""

from __future__ import annotations

import os
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from ingest.ardupilot import prescan
from ingest.ardupilot.fields import wanted_messages
from ingest.ardupilot.scan import ScanResult, open_buffer, scan
from ingest.errors import IngestError
from ingest.registry import read_log
from ingest.roles import RoleOverrides

SAMPLE = Path(__file__).resolve().parents[1] / "sample_logs" / "an148_20min" / "flight.bin"
ROLES = RoleOverrides(read_imu=False)

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork")


@pytest.fixture(autouse=True)
def _nothing_left() -> Iterator[None]:
    prescan.forget()
    yield
    prescan.forget()


def _direct(path: Path, roles: RoleOverrides) -> ScanResult:
    buf, mm = open_buffer(path)
    try:
        return scan(path, buf, wanted_messages(roles))
    finally:
        del buf
        if mm is not None:
            mm.close()


def test_the_index_made_ahead_is_the_scan_and_is_used_once(tmp_path: Path) -> None:
    log = tmp_path / "flight.bin"
    shutil.copy(SAMPLE, log)
    prescan.index_ahead([(log, ROLES)], only_before_imports=False)()
    ahead = prescan.take_prepared(log, wanted_messages(ROLES))
    assert ahead is not None
    assert prescan.take_prepared(log, wanted_messages(ROLES)) is None  # used once
    ref = _direct(log, ROLES)
    assert ahead.formats == ref.formats and ahead.counts == ref.counts
    assert ahead.offsets.keys() == ref.offsets.keys()
    for t, offsets in ref.offsets.items():
        np.testing.assert_array_equal(ahead.offsets[t], offsets)
    assert ahead.warnings == ref.warnings
    assert (ahead.first_time, ahead.last_time, ahead.end_offset) == (
        ref.first_time,
        ref.last_time,
        ref.end_offset,
    )


def test_the_read_takes_the_index_and_gives_the_same_log(tmp_path: Path) -> None:
    log = tmp_path / "flight.bin"
    shutil.copy(SAMPLE, log)
    plain = read_log(log, ROLES)
    prescan.index_ahead([(log, ROLES)], only_before_imports=False)()
    assert prescan._PREPARED  # made
    ahead = read_log(log, ROLES)
    assert not prescan._PREPARED  # and taken by the read
    assert ahead.ins is not None and plain.ins is not None
    assert ahead.ins.data.equals(plain.ins.data)
    assert ahead.gnss is not None and plain.gnss is not None
    assert ahead.gnss.data.equals(plain.gnss.data)
    assert [str(w) for w in ahead.warnings] == [str(w) for w in plain.warnings]


def test_an_index_of_another_file_or_other_messages_is_not_used(tmp_path: Path) -> None:
    log = tmp_path / "flight.bin"
    shutil.copy(SAMPLE, log)
    prescan.index_ahead([(log, ROLES)], only_before_imports=False)()
    with_imu = RoleOverrides(read_imu=True)
    assert prescan.take_prepared(log, wanted_messages(with_imu)) is None  # other messages
    st = log.stat()
    os.utime(log, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))  # the file changed
    assert prescan.take_prepared(log, wanted_messages(ROLES)) is None


def test_a_file_that_cannot_be_indexed_leaves_no_index_and_reads_as_before(
    tmp_path: Path,
) -> None:
    damaged = tmp_path / "damaged.bin"
    damaged.write_bytes(b"\xa3\x95" + b"\x00" * 4000)  # a header, then nothing to define
    other = tmp_path / "other.bin"
    other.write_bytes(b"not a log at all\n" * 100)
    adopt = prescan.index_ahead(
        [(damaged, ROLES), (other, ROLES), (tmp_path / "absent.bin", ROLES)],
        only_before_imports=False,
    )
    adopt()
    assert not prescan._PREPARED
    with pytest.raises(IngestError) as err:
        read_log(damaged, ROLES)
    assert str(damaged) in str(err.value)


def test_nothing_is_started_once_the_imports_are_done() -> None:
    assert "pandas" in sys.modules  # (imported by this test session)
    prescan.index_ahead([(SAMPLE, ROLES)])()
    assert not prescan._PREPARED
