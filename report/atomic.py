"""Atomic writes: a file is complete or absent; a directory of outputs is complete or absent.

Files: :func:`navbase.files.atomic_write_bytes` (a temporary file beside it, fsync'ed, then
renamed onto the final name, and the directory fsync'ed).

Directories: every file is written into a hidden temporary sibling directory
(``.<name>.tmp-…``); only when all are written and synced is it renamed onto the final name.
An existing output directory is replaced only when it holds nothing but navcert outputs
(``OUTPUT_NAMES``): navcert never deletes files it did not write.
"""

from __future__ import annotations

import contextlib
import glob
import shutil
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path

from navbase.files import atomic_write_bytes, fsync_dir, umask, write_synced
from report.errors import ReportError

__all__ = ["OUTPUT_NAMES", "atomic_write_bytes", "atomic_write_dir", "clean_leftovers"]

#: names navcert writes into an output directory (an existing directory with only these is
#: replaced; anything else there makes the write refuse)
OUTPUT_NAMES = frozenset({"report.html", "report.pdf", "report.json", "estimate.parquet"})


def clean_leftovers(out_dir: Path) -> list[Path]:
    """Remove what a write of ``out_dir`` killed part-way left next to it: staging folders
    ``.<name>.tmp-*``, and ``.<name>.old-*`` (the previous outputs, put back as ``out_dir``
    when the kill came between the two renames). Returns the paths removed."""
    parent = out_dir.parent
    if not parent.is_dir():
        return []
    removed = []
    stem = f".{glob.escape(out_dir.name)}"
    olds = sorted(parent.glob(f"{stem}.old-*"), key=lambda p: p.stat().st_mtime)
    restored = None
    if olds and not out_dir.exists():
        with contextlib.suppress(OSError):
            restored = olds.pop()
            restored.replace(out_dir)
            removed.append(restored)
    for p in [*parent.glob(f"{stem}.tmp-*"), *olds]:
        shutil.rmtree(p, ignore_errors=True)
        removed.append(p)
    return removed


def _check_replaceable(out_dir: Path, allowed: Iterable[str]) -> None:
    if not out_dir.exists():
        return
    if not out_dir.is_dir():
        raise ReportError(f"{out_dir}: exists and is not a directory")
    other = sorted(p.name for p in out_dir.iterdir() if p.name not in set(allowed))
    if other:
        shown = ", ".join(other[:5]) + (" …" if len(other) > 5 else "")
        raise ReportError(
            f"{out_dir}: exists and holds files navcert did not write ({shown}); "
            "choose a new or empty output directory"
        )


def atomic_write_dir(
    out_dir: Path | str,
    files: Mapping[str, bytes],
    *,
    allowed_existing: Iterable[str] = OUTPUT_NAMES,
) -> list[Path]:
    """Write ``files`` (name → content) as the directory ``out_dir``, all or nothing.

    Returns the final paths. Raises :class:`ReportError` (and leaves any existing
    ``out_dir`` untouched) when ``out_dir`` holds files other than ``allowed_existing`` or
    when writing fails.
    """
    out_dir = Path(out_dir)
    for name in files:
        if Path(name).name != name or name.startswith("."):
            raise ReportError(f"{out_dir}: refusing output name {name!r}")
    parent = out_dir.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ReportError(f"{parent}: cannot create the output folder ({err.strerror})") from err
    clean_leftovers(out_dir)
    _check_replaceable(out_dir, allowed_existing)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.tmp-", dir=parent))
    except OSError as err:
        raise ReportError(f"{parent}: cannot write here ({err.strerror})") from err
    old: Path | None = None
    try:
        tmp.chmod(0o777 & ~umask())  # mkdtemp makes it 0700; outputs are for sharing
        for name, data in files.items():
            write_synced(tmp / name, data)
        fsync_dir(tmp)
        if out_dir.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.old-", dir=parent))
            old.rmdir()
            out_dir.replace(old)
        tmp.replace(out_dir)
        fsync_dir(parent)
    except OSError as err:
        shutil.rmtree(tmp, ignore_errors=True)
        if old is not None and not out_dir.exists():
            with contextlib.suppress(OSError):
                old.replace(out_dir)  # put the previous outputs back
        raise ReportError(f"{out_dir}: writing the outputs failed ({err})") from err
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        if old is not None and not out_dir.exists():
            with contextlib.suppress(OSError):
                old.replace(out_dir)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return [out_dir / name for name in files]
