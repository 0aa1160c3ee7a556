"""Generic byte edits of a seed (bit flips, overwrites, insertions/deletions, truncations,
duplicated slices) and the types every mutator shares: a mutator takes the seed's bytes (for a
ROS 2 bag folder: its files by name) and a seeded ``random.Random`` and returns the edited
files. The structure-aware mutators are in :mod:`fuzz.structured`; :mod:`fuzz.mutators` draws
mutants from both.
"""

from __future__ import annotations

import random
from collections.abc import Callable

Files = dict[str, bytes]
Mutator = Callable[[Files, random.Random], Files]

#: values that break size arithmetic: zero, off-by-one, sign bits, huge
INTERESTING_U64 = (0, 1, 2**31 - 1, 2**31, 2**32 - 1, 2**32, 2**63 - 1, 2**63, 2**64 - 1)
INTERESTING_U32 = (0, 1, 0x7FFF, 0xFFFF, 2**31 - 1, 2**31, 2**32 - 1)


def main_file(files: Files) -> str:
    """The name of the file a byte mutator edits (the storage file of a bag folder)."""
    names = [n for n in files if n != "metadata.yaml"]
    return max(names, key=lambda n: len(files[n])) if names else next(iter(files))


def edit_file(files: Files, name: str, data: bytes) -> Files:
    out = dict(files)
    out[name] = data
    return out


# ---- generic ---------------------------------------------------------------------------------
def bit_flips(files: Files, rng: random.Random) -> Files:
    name = main_file(files)
    buf = bytearray(files[name])
    for _ in range(rng.choice((1, 1, 2, 4, 16))):
        i = rng.randrange(len(buf))
        buf[i] ^= 1 << rng.randrange(8)
    return edit_file(files, name, bytes(buf))


def overwrite(files: Files, rng: random.Random) -> Files:
    name = main_file(files)
    buf = bytearray(files[name])
    i = rng.randrange(len(buf))
    n = rng.choice((1, 2, 4, 8))
    val = rng.choice((b"\x00", b"\xff", b"\x7f", b"\x80")) * n
    buf[i : i + n] = val[: len(buf) - i]
    return edit_file(files, name, bytes(buf))


def insert_delete(files: Files, rng: random.Random) -> Files:
    name = main_file(files)
    buf = files[name]
    i = rng.randrange(len(buf))
    n = rng.choice((1, 3, 8, 64, 1000))
    if rng.random() < 0.5:
        return edit_file(files, name, buf[:i] + rng.randbytes(n) + buf[i:])
    return edit_file(files, name, buf[:i] + buf[i + n :])


def truncate(files: Files, rng: random.Random) -> Files:
    name = main_file(files)
    buf = files[name]
    return edit_file(files, name, buf[: rng.randrange(len(buf))])


def duplicate_slice(files: Files, rng: random.Random) -> Files:
    name = main_file(files)
    buf = files[name]
    i = rng.randrange(len(buf))
    j = min(len(buf), i + rng.choice((16, 256, 4096)))
    k = rng.randrange(len(buf))
    return edit_file(files, name, buf[:k] + buf[i:j] + buf[k:])


GENERIC: dict[str, Mutator] = {
    "bit_flips": bit_flips,
    "overwrite": overwrite,
    "insert_delete": insert_delete,
    "truncate": truncate,
    "duplicate_slice": duplicate_slice,
}
