"""Write run configurations as TOML: the resolved one (``config show``) and a commented
default file (``config init``).

:func:`to_toml` writes a document (:attr:`navcert.config.RunConfig.document`) as a file that
:func:`navcert.config.load_run_config` reads back to the same configuration; a key whose
value is absent (None: "the built-in behaviour", e.g. no given clock offset) is written as a
comment. :func:`init_text` is the packaged criteria file, comments and all, followed by the
run's own sections with one comment a key (its meaning; the unit is in its name).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from navcert.config.run import CRITERIA_KEYS, default_document
from navcert.config.schema import SECTIONS
from report import default_criteria_path

HEADER = """\
# navcert run configuration: every assumption behind a report (navcert config init).
# Criteria sections take quantities "<number> <unit>"; the run's own sections ([estimator],
# [alignment], [reference], [roles]) take bare numbers in the unit their key names
# (gyro_bias_sigma0_deg_per_h = 0.02). Every section and key is optional: what is left out
# keeps the value written here. An unknown key or unit is an error naming this file and the
# key. Flags of `navcert process` / `navcert batch` win over this file.
"""

SECTION_NOTES: dict[str, str] = {
    "estimator": "The error-state smoother (estimate.options.SmootherOptions): priors (1σ at the "
    "first epoch), process noise, gating, the model-fit tolerances, the Kalman engine and the "
    "vertical identification's settings (the vertical model itself is [vertical]'s).",
    "alignment": "Putting the INS on the reference's time and frame (align.options.AlignOptions): "
    "lever arm, a known clock relation, the reference epochs' quality limits, the clock search.",
    "reference": "The reference's accuracy where its log states none (instead of the defaults by "
    "fix type), or, with replace_stated = true, for every epoch.",
    "roles": "Which messages (DataFlash, tlog) or topics (ROS, MCAP) are the INS, the reference "
    "and the IMU; empty: each format's defaults (as --ins-topic, --gnss-topic).",
}


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {v!r} as TOML")


def _line(key: str, value: Any, comment: str = "") -> str:
    tail = f"  # {comment}" if comment else ""
    if value is None:
        return f"# {key} ={tail or '  # absent'}"
    return f"{key} = {_value(value)}{tail}"


def _comments(section: str) -> dict[str, str]:
    return {k.key: k.doc for k in SECTIONS.get(section, ())}


def _wrap(text: str, width: int = 96) -> list[str]:
    lines, cur = [], "#"
    for word in text.split():
        if len(cur) + 1 + len(word) > width:
            lines.append(cur)
            cur = "#"
        cur += " " + word
    return [*lines, cur]


def to_toml(document: Mapping[str, Any], *, comments: bool = False) -> str:
    """A document as TOML (``comments``: each run key's meaning after it)."""
    out: list[str] = []
    if "name" in document:
        out.append(_line("name", document["name"]))
    for section, table in document.items():
        if section == "name" or not isinstance(table, Mapping):
            continue
        out.append("")
        if comments and section in SECTION_NOTES:
            out += _wrap(SECTION_NOTES[section])
        out.append(f"[{section}]")
        notes = _comments(section) if comments else {}
        for key, value in table.items():
            out.append(_line(key, value, notes.get(key, "")))
    return "\n".join(out) + "\n"


def init_text() -> str:
    """A commented default run configuration (the packaged criteria file + the run's own)."""
    criteria = default_criteria_path().read_text(encoding="utf-8")
    doc = default_document()
    run = {k: v for k, v in doc.items() if k not in CRITERIA_KEYS}
    return HEADER + "\n" + criteria.rstrip("\n") + "\n" + to_toml(run, comments=True)
