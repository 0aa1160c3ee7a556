"""Shared clean-up every reader applies to a stream before it leaves ``ingest``.

Readers build a DataFrame of canonical columns; :func:`finalize_stream` makes its time
column int64 and strictly increasing. Duplicated timestamps and backwards steps are not
silently reordered: the offending records are dropped and a typed warning says how many
and where (index into the stream as read).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ingest.errors import IngestWarning, MissingStreamError, WarningKind
from ingest.flightlog import REQUIRED, T_NS, Role

#: A forward step in a stream's own clock longer than this (s) is reported as a clock jump
#: when it is also more than 50 times the median step.
CLOCK_JUMP_MIN_S = 5.0


def finalize_stream(
    df: pd.DataFrame, role: Role, path: Path | str, source: str
) -> tuple[pd.DataFrame, list[IngestWarning]]:
    """Validate and clean one stream's columns.

    Returns the cleaned frame (index reset) and the warnings raised. Raises
    :class:`MissingStreamError` when a required column is missing or nothing is left.
    """
    path = str(path)
    missing = [c for c in REQUIRED[role] if c not in df.columns]
    if missing:
        raise MissingStreamError(path, f"{role} stream from {source} lacks columns {missing}")
    warnings: list[IngestWarning] = []
    t = df[T_NS].to_numpy(dtype=np.int64)
    if len(t) == 0:
        raise MissingStreamError(path, f"{role} stream from {source} has no records")
    # keep a record only if its time is strictly after every kept record before it
    running_max = np.maximum.accumulate(t)
    prev_max = np.concatenate(([np.iinfo(np.int64).min], running_max[:-1]))
    keep = t > prev_max
    dup = (t == prev_max) & ~keep
    back = (t < prev_max) & ~keep
    if dup.any():
        first = int(np.flatnonzero(dup)[0])
        warnings.append(
            IngestWarning(
                WarningKind.DUPLICATE_TIME,
                f"{role} ({source}): {int(dup.sum())} records repeat an earlier timestamp; dropped",
                path,
                index=first,
                count=int(dup.sum()),
            )
        )
    if back.any():
        first = int(np.flatnonzero(back)[0])
        warnings.append(
            IngestWarning(
                WarningKind.NON_MONOTONIC,
                f"{role} ({source}): {int(back.sum())} records step back in time; dropped",
                path,
                index=first,
                count=int(back.sum()),
            )
        )
    out = (df if keep.all() else df.loc[keep]).reset_index(drop=True)
    out[T_NS] = out[T_NS].astype(np.int64)
    tk = out[T_NS].to_numpy()
    if len(tk) > 2:
        dt = np.diff(tk)
        med = float(np.median(dt))
        jumps = np.flatnonzero((dt > CLOCK_JUMP_MIN_S * 1e9) & (dt > 50 * med))
        for j in jumps[:10]:
            warnings.append(
                IngestWarning(
                    WarningKind.CLOCK_JUMP,
                    f"{role} ({source}): time jumps forward by {dt[j] / 1e9:.3f} s "
                    f"(median step {med / 1e9:.3f} s)",
                    path,
                    index=int(j + 1),
                )
            )
    return out, warnings
