"""The rosbags typestores the ROS readers decode with and the writers encode with."""

from __future__ import annotations

from collections.abc import Sequence

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from ingest.ros.fields import NAVCERT_MSGS


def navcert_typestore(ros_version: int) -> Typestore:
    """Bundled Noetic (1) or Humble (2) definitions plus navcert's own message types."""
    store = get_typestore(Stores.ROS1_NOETIC if ros_version == 1 else Stores.ROS2_HUMBLE)
    for name, text in NAVCERT_MSGS.items():
        store.register(get_types_from_msg(text, name))
    return store


def typestore_for(defs: Sequence[tuple[str, str]], ros_version: int) -> tuple[Typestore, list[str]]:
    """A typestore with the bundled definitions (Noetic / Humble) overlaid by ``defs``.

    ``defs`` are ``(msgtype, .msg text)`` pairs found in the file (ROS 1 connection
    definitions or MCAP ``ros1msg``/``ros2msg`` schemas). A definition that does not parse
    is skipped (the bundled one is used) and named in the returned list.
    """
    base = navcert_typestore(ros_version)
    typs = dict(base.fielddefs)
    skipped = []
    for msgtype, text in defs:
        try:
            typs.update(get_types_from_msg(text, msgtype))
        except Exception:  # rosbags' parser raises several types on foreign text
            skipped.append(msgtype)
    store = get_typestore(Stores.EMPTY)
    try:
        store.register(typs)
    except Exception:
        return base, [m for m, _ in defs]
    return store, skipped
