"""Errors of the ``align`` stage."""

from __future__ import annotations

from navbase.errors import NavcertError


class AlignmentError(NavcertError):
    """The two streams cannot be put on one time base / frame (no overlap, too few epochs…)."""
