"""The navcert metadata of ROS and MCAP files: where it lives, its JSON, what it restores.

navcert's writers (:mod:`ingest.ros.write`) store each stream's clock, clock id and altitude
datum as JSON: in ROS 1 bags as one ``std_msgs/String`` message on :data:`META_TOPIC`, in
ROS 2 bags in ``metadata.yaml``'s ``custom_data`` and in MCAP files as a Metadata record,
both under :data:`META_KEY`. The readers hand it to :func:`stream_meta`.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ingest.flightlog import AltitudeDatum, ClockKind, Role

#: topic of the navcert metadata message in ROS 1 bags (std_msgs/String, JSON text)
META_TOPIC = "/navcert/metadata"
#: key of the navcert metadata in ROS 2 ``custom_data`` and MCAP Metadata records
META_KEY = "navcert"


def parse_meta(text: str | bytes) -> dict[str, Any] | None:
    """The navcert metadata dict from its JSON text, or None if it is not that."""
    try:
        obj = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError, TypeError):
        return None
    return obj if isinstance(obj, dict) and "streams" in obj else None


def meta_json(meta: Mapping[str, Any]) -> str:
    return json.dumps(meta, sort_keys=True)


def stream_meta(
    meta: Mapping[str, Any] | None, path: Path | str, role: Role, datum: AltitudeDatum
) -> tuple[ClockKind, str, AltitudeDatum]:
    """Clock, clock id and altitude datum of the ``role`` stream: from the metadata where it
    names them, else the ROS clock of the file and ``datum``."""
    default = (ClockKind.ROS, f"{path}:ros", datum)
    streams = (meta or {}).get("streams", {})
    m = streams.get(str(role)) if isinstance(streams, dict) else None
    if not isinstance(m, dict):
        return default
    try:
        return (
            ClockKind(m["clock"]),
            str(m["clock_id"]),
            AltitudeDatum(m.get("alt_datum", datum)),
        )
    except (KeyError, ValueError):
        return default
