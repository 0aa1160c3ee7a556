"""Atomic file writes and the sha256 of inputs.

A file navcert writes is complete or absent: it is written to a temporary name in the same
directory, flushed and fsync'ed, then renamed onto the final name (atomic on POSIX), and the
directory fsync'ed. A failed or interrupted write leaves no temporary file behind.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

#: bytes read at a time when hashing a file
HASH_BLOCK_BYTES = 1 << 20


def fsync_dir(path: Path) -> None:
    """fsync a directory, so that a rename in it survives a power cut."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_synced(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` and fsync it (not atomic by itself)."""
    with path.open("wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


def umask() -> int:
    """The process's file-creation mask (read by setting and restoring it)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _fsync_file(path: Path) -> None:
    with path.open("rb+") as fh:
        os.fsync(fh.fileno())


def atomic_write(path: Path | str, write: Callable[[Path], object]) -> Path:
    """Call ``write(tmp)`` for a temporary name beside ``path``, then rename it into place.

    For writers that want a file name (``DataFrame.to_parquet``, ``to_csv``). The temporary
    file is fsync'ed before the rename and removed if ``write`` raises. Returns ``path``.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.tmp-", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        write(tmp_path)
        _fsync_file(tmp_path)
        tmp_path.chmod(0o666 & ~umask())  # mkstemp makes it 0600; outputs are for sharing
        tmp_path.replace(path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)
    return path


def atomic_write_bytes(path: Path | str, data: bytes) -> Path:
    """Write ``data`` to ``path`` so that readers see the old file or the whole new one."""
    return atomic_write(path, lambda tmp: write_synced(tmp, data))


def atomic_write_text(path: Path | str, text: str) -> Path:
    """:func:`atomic_write_bytes` of ``text`` encoded as UTF-8."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def sha256_files(files: Sequence[Path]) -> str:
    """sha256 (hex) of one file, or of the files' bytes concatenated in the given order."""
    h = hashlib.sha256()
    for f in files:
        with f.open("rb") as fh:
            for block in iter(lambda: fh.read(HASH_BLOCK_BYTES), b""):
                h.update(block)
    return h.hexdigest()


def sha256_path(path: Path) -> str:
    """sha256 (hex) of a file, or of a folder's files (relative names and contents, sorted:
    each file contributes its POSIX relative name, a NUL byte, then its bytes)."""
    if path.is_file():
        return sha256_files([path])
    h = hashlib.sha256()
    for f in sorted(p for p in path.rglob("*") if p.is_file()):
        h.update(f.relative_to(path).as_posix().encode() + b"\0")
        with f.open("rb") as fh:
            for block in iter(lambda: fh.read(HASH_BLOCK_BYTES), b""):
                h.update(block)
    return h.hexdigest()
