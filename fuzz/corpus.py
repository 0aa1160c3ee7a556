"""The reproducer corpus: crashers found by fuzzing, stored as small edits of the seeds.

The seeds (:mod:`fuzz.seeds`) are deterministic, so a reproducer is stored as JSON: the
seed's format, variant and sha256, and for each file it changes one edit (``offset``,
``delete`` bytes, ``insert`` base64) — a few hundred bytes instead of a 50-kB bag. The
``signature`` is what the reader raised before the fix. :func:`materialise` rebuilds the
mutant next to freshly written seeds; a changed seed (sha256) is reported, not guessed at.

``python -m fuzz.corpus MUTANT SEED_DIR OUT.json SIGNATURE`` stores one mutant (a file, or a
bag folder) found by ``python -m fuzz --save``.
"""

from __future__ import annotations

import base64
import hashlib
import json
import sys
from pathlib import Path
from typing import Any

from fuzz.mutators import Files, seed_files
from fuzz.seeds import Seed


def _sha(files: Files) -> str:
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(name.encode() + b"\0" + files[name])
    return h.hexdigest()


def _edit(a: bytes, b: bytes) -> dict[str, Any]:
    """One edit turning ``a`` into ``b``: common prefix and suffix kept."""
    n = min(len(a), len(b))
    p = 0
    while p < n and a[p] == b[p]:
        p += 1
    s = 0
    while s < n - p and a[len(a) - 1 - s] == b[len(b) - 1 - s]:
        s += 1
    ins = b[p : len(b) - s]
    return {"offset": p, "delete": len(a) - s - p, "insert": base64.b64encode(ins).decode()}


def record(seed: Seed, mutant: Files, signature: str, found_by: str) -> dict[str, Any]:
    """The reproducer of ``mutant`` (files as :func:`fuzz.mutators.seed_files` gives them)."""
    base = seed_files(seed)
    edits = {n: _edit(base.get(n, b""), data) for n, data in mutant.items() if data != base.get(n)}
    return {
        "format": seed.fmt,
        "variant": seed.variant,
        "seed_sha256": _sha(base),
        "signature": signature,
        "found_by": found_by,
        "edits": edits,
    }


def materialise(repro: dict[str, Any], seeds: list[Seed], out: Path) -> Path:
    """Write the mutant of ``repro`` at ``out`` (plus the seed's suffix); return its path.

    Raises ``LookupError`` when the seed is missing or its bytes changed."""
    seed = next(
        (s for s in seeds if s.fmt == repro["format"] and s.variant == repro["variant"]), None
    )
    if seed is None:
        raise LookupError(f"no seed {repro['format']}/{repro['variant']}")
    files = seed_files(seed)
    if _sha(files) != repro["seed_sha256"]:
        raise LookupError(f"seed {seed.path.name} changed since the reproducer was recorded")
    for name, e in repro["edits"].items():
        a = files.get(name, b"")
        ins = base64.b64decode(e["insert"])
        files[name] = a[: e["offset"]] + ins + a[e["offset"] + e["delete"] :]
    if seed.path.is_dir():
        out.mkdir(parents=True, exist_ok=True)
        for name, data in files.items():
            (out / name).write_bytes(data)
        return out
    path = out.with_suffix(seed.path.suffix)
    path.write_bytes(files[""])
    return path


def main(argv: list[str]) -> int:
    mutant, seed_dir, out, signature = Path(argv[0]), Path(argv[1]), Path(argv[2]), argv[3]
    from fuzz.seeds import write_seeds

    seeds = write_seeds(seed_dir)
    files = (
        {p.name: p.read_bytes() for p in sorted(mutant.iterdir())}
        if mutant.is_dir()
        else {"": mutant.read_bytes()}
    )
    best = min(
        (s for s in seeds if s.path.is_dir() == mutant.is_dir()),
        key=lambda s: sum(len(e["insert"]) for e in record(s, files, "", "")["edits"].values()),
    )
    rec = record(best, files, signature, mutant.name)
    out.write_text(json.dumps(rec, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
