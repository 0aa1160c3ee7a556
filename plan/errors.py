"""Errors of the planning layer (``navcert plan``)."""

from __future__ import annotations

from navbase.errors import NavcertError


class PlanError(NavcertError):
    """A flight plan is invalid or cannot be evaluated (names the file and the key)."""
