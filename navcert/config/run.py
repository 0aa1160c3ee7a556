"""The run configuration: one TOML file, every assumption that produces a report.

A file holds the criteria file's sections (``name``, ``[decision]``, ``[ins_class]``,
``[loop]``, ``[criteria]``, ``[solution]``, ``[vertical]``: :mod:`report.criteria`) and the
run's own (``[estimator]``, ``[alignment]``, ``[reference]``, ``[roles]``:
:mod:`navcert.config.schema`). Every section is optional; what a file leaves out keeps the
built-in default, and a file with neither ``[ins_class]`` nor ``[criteria]`` takes the
packaged acceptance criteria (``report/default_criteria.toml``), so that an existing criteria
file is a valid run configuration and means what it meant.

Overrides come as *patches*: partial documents with the same sections (the command line's
flags, a ``flights.toml`` entry), merged key by key over the file in order, each checked
under its own name first. :func:`load_run_config` returns the resolved :class:`RunConfig`;
its :attr:`RunConfig.document` is the resolved configuration in the file's form and units
(``navcert config show`` prints it, report.json's ``config.resolved`` holds it) and
:attr:`RunConfig.sha256` the sha256 of its canonical JSON (report.json's ``config_sha256``,
the batch's skip key).
"""

from __future__ import annotations

import copy
import hashlib
import json
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from align import AlignOptions
from estimate import ModelChoice, SmootherOptions, VerticalMode
from navcert.config.criteria_doc import criteria_document
from navcert.config.schema import ALIGNMENT, ESTIMATOR, REFERENCE, ROLES, SECTIONS
from navcert.config.values import fail, parse_section, render_section
from report import ConfigError, Criteria, VerticalSpec, default_criteria_path, parse_criteria

if TYPE_CHECKING:  # ingest's registry is imported when a configuration is resolved
    from ingest import RoleOverrides

#: the criteria file's top-level keys (report.criteria.parse_criteria)
CRITERIA_KEYS = ("name", "decision", "ins_class", "loop", "criteria", "solution", "vertical")
#: every top-level key of a run configuration, in the order documents are written
TOP_KEYS = (*CRITERIA_KEYS, *SECTIONS)
#: a partial document and the name its errors carry (a file, "--lever-arm", an entry)
Patch = tuple[str, Mapping[str, Any]]


@dataclass(frozen=True, slots=True)
class RunConfig:
    """A resolved run configuration (see the module docstring). Fields in SI.

    ``criteria``: the acceptance criteria, with the resolved ``[solution]`` and
    ``[vertical]``; ``estimator``: the smoother's settings, vertical channel included;
    ``alignment``: align's, lever arm and reference accuracy included; ``roles``: which
    messages / topics are which; ``model``: the error model (``auto``, ``3d``, ``channel``,
    ``both``); ``path``/``file_sha256``: the file read (the packaged default when none) and the
    sha256 of its bytes; ``document``/``sha256``: the resolved configuration and its hash.
    """

    criteria: Criteria
    estimator: SmootherOptions
    alignment: AlignOptions
    roles: RoleOverrides
    model: str
    path: str
    file_sha256: str
    document: Mapping[str, Any] = field(default_factory=dict)
    sha256: str = ""


def canonical_sha256(document: Mapping[str, Any]) -> str:
    """sha256 of the canonical JSON of a document (sorted keys, no spaces, UTF-8)."""
    text = json.dumps(document, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def read_document(path: Path | str) -> tuple[dict[str, Any], str]:
    """A TOML file's document and the sha256 of its bytes (ConfigError naming the file)."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise ConfigError(f"{p}: cannot read the configuration file ({err.strerror})") from err
    try:
        doc = tomllib.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise ConfigError(f"{p}: not valid TOML ({err})") from err
    return doc, hashlib.sha256(raw).hexdigest()


def _check_top(name: str, doc: Mapping[str, Any]) -> None:
    for key, value in doc.items():
        if key not in TOP_KEYS:
            raise ConfigError(
                f"{name}: key '{key}': unknown key; allowed here: {', '.join(TOP_KEYS)}"
            )
        if key != "name" and not isinstance(value, dict):
            raise fail(name, key, "expected a table")


def merge(base: Mapping[str, Any], patch: Mapping[str, Any]) -> dict[str, Any]:
    """``patch`` over ``base``, table by table (a patch's value replaces the base's)."""
    out = copy.deepcopy(dict(base))
    for key, value in patch.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _vertical_estimator(base: SmootherOptions, spec: VerticalSpec) -> SmootherOptions:
    """The estimator's vertical channel from ``[vertical]`` (stated gains: a stated loop)."""
    changes: dict[str, Any] = {}
    if spec.model is not None:
        changes["vertical"] = VerticalMode(spec.model)
    if spec.gains is not None:
        changes["vertical_gains"] = spec.gains
    if spec.baro_time_constant_s is not None:
        changes["baro_time_constant_s"] = spec.baro_time_constant_s
    return replace(base, **changes)


def _with_defaults(doc: Mapping[str, Any]) -> dict[str, Any]:
    """A file without [ins_class] and [criteria] takes the packaged acceptance criteria."""
    if "ins_class" in doc or "criteria" in doc:
        return dict(doc)
    default, _ = read_document(default_criteria_path())
    keep: dict[str, Any] = {
        k: default[k] for k in ("name", "ins_class", "criteria") if k in default
    }
    if "name" in doc:
        keep.pop("name")
    return {**keep, **doc}


def resolve(doc: Mapping[str, Any], name: str, file_sha256: str = "") -> RunConfig:
    """Check a whole document (``name``: the file, for errors) and resolve it."""
    _check_top(name, doc)
    full = _with_defaults(doc)
    criteria = parse_criteria({k: full[k] for k in CRITERIA_KEYS if k in full}, name, file_sha256)
    sections = {s: parse_section(name, s, full.get(s, {}), keys) for s, keys in SECTIONS.items()}
    est_fields = sections["estimator"]
    model = str(est_fields.pop("model", ModelChoice.AUTO))
    estimator = _vertical_estimator(SmootherOptions(**est_fields), criteria.vertical)
    from ingest import RoleOverrides

    alignment = AlignOptions(**sections["alignment"], **sections["reference"])
    roles = RoleOverrides(**sections["roles"])
    document: dict[str, Any] = criteria_document(criteria, estimator)
    document["estimator"] = render_section(estimator, ESTIMATOR, {"model": model})
    document["alignment"] = render_section(alignment, ALIGNMENT, {})
    document["reference"] = render_section(alignment, REFERENCE, {})
    document["roles"] = render_section(roles, ROLES, {})
    return RunConfig(
        criteria=criteria,
        estimator=estimator,
        alignment=alignment,
        roles=roles,
        model=model,
        path=name,
        file_sha256=file_sha256,
        document=document,
        sha256=canonical_sha256(document),
    )


def check_patch(name: str, patch: Mapping[str, Any]) -> None:
    """Check a partial document's keys and values on their own (errors carry ``name``)."""
    _check_top(name, patch)
    for s, keys in SECTIONS.items():
        if s in patch:
            parse_section(name, s, patch[s], keys)


def load_run_config(path: Path | str | None = None, patches: Sequence[Patch] = ()) -> RunConfig:
    """Read a run configuration (None: the packaged default criteria) and apply ``patches``.

    Raises ConfigError naming the file (or the patch) and the key.
    """
    p = Path(path) if path is not None else default_criteria_path()
    doc, sha = read_document(p)
    _check_top(str(p), doc)
    merged: dict[str, Any] = _with_defaults(doc)
    stated_by = None
    for name, patch in patches:
        check_patch(name, patch)
        merged = merge(merged, patch)
        if "kind" in patch.get("solution", {}):
            stated_by = name
    cfg = resolve(merged, str(p), sha)
    if stated_by is not None:  # the statement's provenance, for the report
        solution = replace(cfg.criteria.solution, stated_by=stated_by)
        cfg = replace(cfg, criteria=replace(cfg.criteria, solution=solution))
    return cfg


def apply_patches(cfg: RunConfig, patches: Sequence[Patch]) -> RunConfig:
    """A resolved configuration with ``patches`` merged over its document (none: ``cfg``)."""
    patches = [(name, patch) for name, patch in patches if patch]
    if not patches:
        return cfg
    merged: dict[str, Any] = dict(cfg.document)
    stated_by = cfg.criteria.solution.stated_by
    for name, patch in patches:
        check_patch(name, patch)
        merged = merge(merged, patch)
        if "kind" in patch.get("solution", {}):
            stated_by = name
    new = resolve(merged, cfg.path, cfg.file_sha256)
    solution = replace(new.criteria.solution, stated_by=stated_by)
    return replace(new, criteria=replace(new.criteria, solution=solution))


def default_document() -> dict[str, Any]:
    """The built-in configuration (the packaged criteria and every default) as a document."""
    return dict(load_run_config().document)


__all__ = [
    "Patch",
    "RunConfig",
    "apply_patches",
    "canonical_sha256",
    "check_patch",
    "default_document",
    "load_run_config",
    "merge",
    "read_document",
    "resolve",
]
