"""Errors raised by the simulator (subclasses of :class:`ingest.NavcertError`)."""

from __future__ import annotations

from navbase.errors import NavcertError


class SimError(NavcertError):
    """The simulator could not do what it was asked."""


class SimConfigError(SimError):
    """A :class:`sim.SimConfig` field is invalid; the message names the field."""

    def __init__(self, field_name: str, reason: str) -> None:
        self.field_name = field_name
        self.reason = reason
        super().__init__(f"simulation setting {field_name}: {reason}")
