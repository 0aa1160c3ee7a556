"""The root of navcert's exception tree and the helpers that print an error in one line.

Every stage raises subclasses of :class:`NavcertError` (``IngestError`` in :mod:`ingest.errors`,
``AlignmentError``, ``EstimationError``, …); the command line prints the message (never a
traceback) and exits non-zero.
"""

from __future__ import annotations


class NavcertError(Exception):
    """Base of every error navcert raises on purpose."""


def one_line(err: BaseException | str, limit: int = 300) -> str:
    """A library's (possibly multi-line) message folded into one line of at most ``limit``
    characters, control characters escaped."""
    text = " ".join(str(err).split())
    return escape_controls(text if len(text) <= limit else text[: limit - 1] + "…")


def escape_controls(text: str) -> str:
    """``text`` with control characters (C0, DEL, C1) shown as escapes, so that a name from a
    file cannot drive the terminal."""
    if text.isprintable():
        return text
    return "".join(
        c if c.isprintable() or c == " " else c.encode("unicode_escape").decode("ascii")
        for c in text
    )
