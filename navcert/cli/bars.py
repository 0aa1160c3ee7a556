"""Progress bars on stderr (tqdm) without tqdm's monitor thread.

With its first bar tqdm starts a process-wide monitor thread (it refreshes stalled bars every
10 s), and that thread outlives the bar. A live second thread keeps the pipeline from forking
its ingest child and its channel model (:func:`navbase.handoff.can_fork`), so navcert's bars do
without it: their updates come regularly (a stage, a flight, a batch of simulation steps).
"""

from __future__ import annotations

from tqdm import tqdm


class Bar(tqdm):  # type: ignore[type-arg]
    """tqdm with no monitor thread."""

    monitor_interval = 0


__all__ = ["Bar"]
