"""sim — An-148-style flight simulator: trajectory truth on WGS-84, a nonlinear strapdown INS
with injected errors, a GNSS reference with its own clock, and the truth files.

It writes logs through ``ingest``'s writers and imports nothing to the right of ``ingest``.
"""
