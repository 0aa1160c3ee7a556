"""Errors of the ``report`` stage."""

from __future__ import annotations

from navbase.errors import NavcertError


class ReportError(NavcertError):
    """A report could not be produced."""


class ConfigError(ReportError):
    """The acceptance-criteria configuration is invalid (names the file and the key)."""
