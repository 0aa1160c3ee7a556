"""Find the flights in an archive folder tree and pair INS with reference files.

Two ways, in this order:

1. A manifest ``flights.toml`` at the archive's root::

       [[flight]]
       id = "2026-03-01_F012"          # optional; default: the INS path without suffix
       ins = "2026-03-01/F012_ins.bin" # relative to the archive root
       gnss = "2026-03-01/F012_ref.tlog"   # optional: omit when one file holds both
       ins_topic = ["/ins/fix"]        # optional role overrides, as for `navcert process`
       gnss_topic = ["/gnss/fix"]
       ins_kind = "fused"              # optional: the INS solution kind, as --ins-kind
       vertical = "loop"               # optional: the INS's vertical channel, as --vertical
       vertical_gains = [0.0283, 4e-4, 0.0]  # optional: stated K1, K2, K3, as --vertical-gains
       [flight.alignment]              # optional: any section of the run configuration,
       lever_arm_b_m = [1.2, 0.0, -0.4]  # merged key by key over the batch's --config file
       [flight.estimator]
       gyro_bias_sigma0_deg_per_h = 0.05

   Paths must stay inside the archive (``..`` and links resolved) unless the batch is
   run with ``--allow-outside``.

2. Without a manifest, the naming rule: every log file (recognised by content, or carrying a
   log suffix ``.bin .tlog .log .bag .mcap .db3 .ulg .pos .nmea``) and every ROS 2 bag
   folder (holding ``metadata.yaml``) is a candidate. Two candidates in the same folder named
   ``<name>_ins.<ext>`` and ``<name>_gnss.<ext>`` (also ``-ins``/``.ins`` and
   ``_ref``/``_reference``/``_gps`` for the reference) form one flight ``<folder>/<name>``;
   every other candidate is a flight whose INS and reference share one file. Hidden folders
   and the results folder are skipped.
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from estimate import SolutionKind, choices
from ingest import detect_format
from navbase.errors import NavcertError

MANIFEST_NAME = "flights.toml"
INS_KINDS: tuple[str, ...] = choices(SolutionKind)
LOG_SUFFIXES = {".bin", ".tlog", ".log", ".bag", ".mcap", ".db3", ".ulg", ".pos", ".nmea"}
_INS_RE = re.compile(r"^(?P<name>.+?)[_.-]ins$", re.IGNORECASE)
_GNSS_RE = re.compile(r"^(?P<name>.+?)[_.-](gnss|ref|reference|gps)$", re.IGNORECASE)


class ManifestError(NavcertError):
    """The archive's manifest is invalid (names the file and the entry)."""


@dataclass(frozen=True, slots=True)
class FlightJob:
    """One flight to process: paths are absolute; ``flight_id`` is unique in the archive."""

    flight_id: str
    ins: Path
    gnss: Path | None = None
    ins_topics: tuple[str, ...] = ()
    gnss_topics: tuple[str, ...] = ()
    ins_kind: str | None = None  # stated INS solution kind (None: judged)
    #: the INS's vertical channel (``--vertical``; None: the batch's / criteria file's)
    vertical: str | None = None
    #: stated vertical-loop gains k1 [1/s], k2 [1/s²], k3 [1/s³] (``--vertical-gains``)
    vertical_gains: tuple[float, float, float] | None = None
    #: the entry's own sections of the run configuration (``[flight.alignment]`` …), a patch
    #: over the batch's configuration (navcert.config); empty: none
    config: Mapping[str, Any] = field(default_factory=dict)

    @property
    def inputs(self) -> tuple[Path, ...]:
        return (self.ins,) if self.gnss is None else (self.ins, self.gnss)


def discover(
    archive: Path, *, exclude: tuple[Path, ...] = (), allow_outside: bool = False
) -> list[FlightJob]:
    """The flights of ``archive``, sorted by id (manifest first, else the naming rule).

    Manifest paths must lie inside the archive (after resolving links and ``..``) unless
    ``allow_outside``."""
    archive = archive.resolve()
    if not archive.is_dir():
        raise ManifestError(f"{archive}: archive folder does not exist")
    manifest = archive / MANIFEST_NAME
    if manifest.is_file():
        return _from_manifest(manifest, archive, allow_outside)
    return _by_naming_rule(archive, tuple(p.resolve() for p in exclude))


def _inside(root: Path, value: object, where: str, key: str, allow_outside: bool) -> Path:
    if not isinstance(value, str) or not value:
        raise ManifestError(f"{where}: '{key}' must be a path (a non-empty string)")
    path = (root / value).resolve()
    if not allow_outside and not path.is_relative_to(root):
        raise ManifestError(
            f"{where}: {key} path {value!r} is outside the archive {root}; "
            "move it into the archive or pass --allow-outside"
        )
    return path


def _default_id(path: Path, root: Path) -> str:
    rel = path.relative_to(root).as_posix() if path.is_relative_to(root) else path.as_posix()
    return _strip_suffix(rel.lstrip("/"))


def _from_manifest(manifest: Path, root: Path, allow_outside: bool = False) -> list[FlightJob]:
    try:
        doc = tomllib.loads(manifest.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise ManifestError(f"{manifest}: cannot read manifest: {err}") from err
    entries = doc.get("flight", [])
    if not isinstance(entries, list) or not entries:
        raise ManifestError(f"{manifest}: no [[flight]] entries")
    jobs: dict[str, FlightJob] = {}
    for i, entry in enumerate(entries):
        where = f"{manifest}: [[flight]] entry {i + 1}"
        if not isinstance(entry, dict) or "ins" not in entry:
            raise ManifestError(f"{where}: needs an 'ins' path")
        ins = _inside(root, entry["ins"], where, "ins", allow_outside)
        gnss = (
            _inside(root, entry["gnss"], where, "gnss", allow_outside)
            if entry.get("gnss")
            else None
        )
        fid = str(entry.get("id") or _default_id(ins, root))
        if fid in jobs:
            raise ManifestError(f"{where}: duplicate flight id {fid!r}")
        kind = entry.get("ins_kind")
        if kind is not None and kind not in INS_KINDS:
            raise ManifestError(f"{where}: ins_kind {kind!r} is not one of {', '.join(INS_KINDS)}")
        vertical, gains = _vertical(entry, where)
        jobs[fid] = FlightJob(
            fid,
            ins,
            gnss,
            tuple(str(t) for t in entry.get("ins_topic", ())),
            tuple(str(t) for t in entry.get("gnss_topic", ())),
            kind,
            vertical,
            gains,
            _sections(entry, where),
        )
    return [jobs[k] for k in sorted(jobs)]


def _vertical(
    entry: dict[str, object], where: str
) -> tuple[str | None, tuple[float, float, float] | None]:
    """An entry's ``vertical`` and ``vertical_gains``, checked (None when absent)."""
    from navcert.pipeline import VERTICAL_MODELS

    model = entry.get("vertical")
    if model is not None and model not in VERTICAL_MODELS:
        raise ManifestError(
            f"{where}: vertical {model!r} is not one of {', '.join(VERTICAL_MODELS)}"
        )
    raw = entry.get("vertical_gains")
    if raw is None:
        return (None if model is None else str(model)), None
    gains: list[float] = []
    if isinstance(raw, list):
        gains = [float(k) for k in raw if isinstance(k, int | float) and not isinstance(k, bool)]
    if not isinstance(raw, list) or len(raw) != 3 or len(gains) != 3 or min(gains) < 0.0:
        raise ManifestError(
            f"{where}: vertical_gains must be [k1, k2, k3] (1/s, 1/s², 1/s³, each ≥ 0), got {raw!r}"
        )
    return (None if model is None else str(model)), (gains[0], gains[1], gains[2])


#: an entry's own keys (the rest are sections of the run configuration)
ENTRY_KEYS = frozenset(
    {"id", "ins", "gnss", "ins_topic", "gnss_topic", "ins_kind", "vertical", "vertical_gains"}
)


def _sections(entry: dict[str, object], where: str) -> dict[str, Any]:
    """An entry's sections of the run configuration, checked (ConfigError naming the entry)."""
    from navcert.config import check_patch
    from navcert.config.run import TOP_KEYS

    patch: dict[str, Any] = {}
    for key, value in entry.items():
        if key in ENTRY_KEYS:
            continue
        if key not in TOP_KEYS or key == "name":
            allowed = sorted(ENTRY_KEYS | set(TOP_KEYS) - {"name"})
            raise ManifestError(f"{where}: unknown key {key!r}; allowed: {', '.join(allowed)}")
        patch[key] = value
    check_patch(where, patch)
    return patch


def _strip_suffix(rel: str) -> str:
    p = Path(rel)
    return p.with_suffix("").as_posix() if p.suffix.lower() in LOG_SUFFIXES else rel


def _is_candidate(path: Path) -> bool:
    if path.is_dir():
        return (path / "metadata.yaml").is_file()
    if path.suffix.lower() in LOG_SUFFIXES:
        return True
    try:
        detect_format(path)
    except NavcertError:
        return False
    return True


def _candidates(root: Path, exclude: tuple[Path, ...]) -> list[Path]:
    found: list[Path] = []
    stack = [root]
    while stack:
        folder = stack.pop()
        for child in sorted(folder.iterdir()):
            if child.name.startswith(".") or child.resolve() in exclude:
                continue
            if child.is_dir():
                if _is_candidate(child):
                    found.append(child)  # a ROS 2 bag folder: do not descend
                else:
                    stack.append(child)
            elif child.name != MANIFEST_NAME and _is_candidate(child):
                found.append(child)
    return sorted(found)


def _by_naming_rule(root: Path, exclude: tuple[Path, ...]) -> list[FlightJob]:
    cands = _candidates(root, exclude)
    by_key: dict[tuple[Path, str], dict[str, Path]] = {}
    singles: list[Path] = []
    for path in cands:
        stem = path.name if path.is_dir() else path.stem
        m_ins, m_gnss = _INS_RE.match(stem), _GNSS_RE.match(stem)
        if m_ins:
            by_key.setdefault((path.parent, m_ins["name"]), {})["ins"] = path
        elif m_gnss:
            by_key.setdefault((path.parent, m_gnss["name"]), {})["gnss"] = path
        else:
            singles.append(path)
    jobs: dict[str, FlightJob] = {}
    for (folder, name), roles in by_key.items():
        if "ins" in roles and "gnss" in roles:
            fid = (folder / name).relative_to(root).as_posix()
            jobs[fid] = FlightJob(fid, roles["ins"], roles["gnss"])
        else:  # half a pair: process the file on its own (its flight will say what is missing)
            singles.extend(roles.values())
    for path in singles:
        fid = _strip_suffix(path.relative_to(root).as_posix())
        if fid in jobs:
            fid = path.relative_to(root).as_posix()
        jobs[fid] = FlightJob(fid, path)
    return [jobs[k] for k in sorted(jobs)]
