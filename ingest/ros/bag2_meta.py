"""Checks of a ROS 2 bag folder's ``metadata.yaml`` before rosbags reads it.

rosbags takes the file's values as they come: a count written as a string, a topic name as
a list or a missing section end in ``TypeError``/``KeyError`` deep inside it. Here the
fields it uses are checked against :data:`FIELD_TYPES` first, and each mismatch is an
:class:`~ingest.errors.IngestError` naming ``metadata.yaml`` and the field's path
(e.g. ``topics_with_message_count[2].topic_metadata.name``). Only CDR serialisation is
supported; any other ``serialization_format`` is refused up front, naming the topic.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ingest.errors import IngestError, UnsupportedFormatError, one_line

_TOPIC = {
    "message_count": int,
    "topic_metadata": {"name": str, "type": str, "serialization_format": str},
}
#: the type of every field that rosbags reads (a dict: a mapping; a list: items of a type)
FIELD_TYPES: dict[str, Any] = {
    "version": int,
    "storage_identifier": str,
    "relative_file_paths": [str],
    "starting_time": {"nanoseconds_since_epoch": int},
    "duration": {"nanoseconds": int},
    "message_count": int,
    "compression_format": str,
    "compression_mode": str,
    "topics_with_message_count": [_TOPIC],
    "files": [{"path": str, "message_count": int}],
    "custom_data": dict,
    "ros_distro": str,
}
TYPE_NAMES = {int: "an integer", str: "a string", dict: "a mapping", list: "a list"}


def _check(value: Any, want: Any, where: str) -> str | None:
    """The first type mismatch under ``where``, or None."""
    if isinstance(want, dict):
        if not isinstance(value, dict):
            return f"{where} should be a mapping, not {type(value).__name__}"
        for key, sub in want.items():
            if key in value and (value[key] is not None or sub is int):  # null count: no
                bad = _check(value[key], sub, f"{where}.{key}" if where else key)
                if bad:
                    return bad
        return None
    if isinstance(want, list):
        if not isinstance(value, list):
            return f"{where} should be a list, not {type(value).__name__}"
        for i, item in enumerate(value):
            bad = _check(item, want[0], f"{where}[{i}]")
            if bad:
                return bad
        return None
    ok = isinstance(value, want) and not (want is int and isinstance(value, bool))
    if ok and want is dict:
        ok = all(isinstance(k, str) and isinstance(v, str) for k, v in value.items())
    if ok:
        return None
    return f"{where} should be {TYPE_NAMES.get(want, want.__name__)}, not {value!r:.40}"


def check_metadata(path: Path) -> None:
    """Clear errors for the ways a bag folder is unusable before rosbags sees it."""
    meta = path / "metadata.yaml"
    if not meta.is_file():
        files = sorted(p.name for p in path.iterdir() if p.suffix in (".db3", ".mcap"))
        hint = (
            f"open the .mcap files directly, each is a standalone MCAP file ({', '.join(files)})"
            if any(f.endswith(".mcap") for f in files)
            else "recreate it with `ros2 bag reindex`"
        )
        raise UnsupportedFormatError(
            path, f"folder has no metadata.yaml, so it is not a complete ROS 2 bag; {hint}"
        )
    from ruamel.yaml import YAML
    from ruamel.yaml.error import YAMLError

    try:
        doc = YAML(typ="safe").load(meta.read_text(encoding="utf-8"))
    except (YAMLError, OSError, UnicodeDecodeError, ValueError, RecursionError) as err:
        raise IngestError(meta, f"cannot read the bag metadata: {one_line(err)}") from err
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise IngestError(meta, "no rosbag2_bagfile_information mapping")
    bad = _check(info, FIELD_TYPES, "")
    if bad:
        raise IngestError(meta, f"bag metadata field {bad}")
    topics = info.get("topics_with_message_count") or []
    formats = {
        t["topic_metadata"]["name"]: t["topic_metadata"]["serialization_format"]
        for t in topics
        if isinstance(t.get("topic_metadata"), dict)
        and "name" in t["topic_metadata"]
        and "serialization_format" in t["topic_metadata"]
    }
    odd = {t: f for t, f in formats.items() if f != "cdr"}
    if odd:
        listed = ", ".join(f"{t} ({f!r})" for t, f in sorted(odd.items()))
        raise UnsupportedFormatError(
            meta,
            f"unsupported serialization format {sorted(set(odd.values()))!r} "
            f"for topics {listed}; only 'cdr' is supported",
        )
