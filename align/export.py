"""An :class:`AlignedPair` saved for inspection: ``differences.parquet`` + ``alignment.json``.

Parquet columns (one row per reference epoch, units in the names): ``t_gps_ns`` (int64, GPS
time), ``t_gps_s`` (float, s since the GPS epoch), ``t_s`` (s since the first epoch),
``valid``, ``dpos_n_m``/``_e_``/``_d_``, ``dvel_n_mps``…, ``sigma_pos_n_m``…,
``sigma_vel_n_mps``…, ``sigma_time_s`` (1σ of the clock relation at the epoch),
``ins_lat_deg``/``ins_lon_deg``/``ins_alt_m`` (antenna as predicted by
the INS), ``ref_lat_deg``…, ``ins_vel_n_mps``…, ``ref_vel_n_mps``…. The JSON holds the clock
relation (offset, σ, drift, method, match curve), gaps, rejected counts and warnings. Files
are written under a temporary name and renamed into place.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from align.pair import AlignedPair
from align.timesys import iso_utc_from_gps_ns
from navbase.files import atomic_write
from navbase.units import NS_PER_S, RAD_TO_DEG

AXES = ("n", "e", "d")


def to_frame(pair: AlignedPair) -> pd.DataFrame:
    """The per-epoch arrays of ``pair`` as a DataFrame with unit-named columns."""
    cols: dict[str, Any] = {
        "t_gps_ns": pair.t_gps_ns.astype(np.int64),
        "t_gps_s": pair.t_gps_ns.astype(np.float64) / NS_PER_S,
        "t_s": pair.t_s,
        "valid": pair.valid.astype(bool),
    }
    for name, arr, unit in (
        ("dpos", pair.dpos_ned_m, "m"),
        ("dvel", pair.dvel_ned_mps, "mps"),
        ("sigma_pos", pair.sigma_pos_ned_m, "m"),
        ("sigma_vel", pair.sigma_vel_ned_mps, "mps"),
        ("ins_vel", pair.ins_vel_ned_mps, "mps"),
        ("ref_vel", pair.ref_vel_ned_mps, "mps"),
    ):
        for j, ax in enumerate(AXES):
            cols[f"{name}_{ax}_{unit}"] = arr[:, j]
    if pair.sigma_time_s is not None:
        cols["sigma_time_s"] = pair.sigma_time_s
    for who, llh in (("ins", pair.ins_llh), ("ref", pair.ref_llh)):
        cols[f"{who}_lat_deg"] = llh[:, 0] * RAD_TO_DEG
        cols[f"{who}_lon_deg"] = llh[:, 1] * RAD_TO_DEG
        cols[f"{who}_alt_m"] = llh[:, 2]
    return pd.DataFrame(cols)


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def summary(pair: AlignedPair) -> dict[str, Any]:
    """JSON-able summary: clock relation, epochs, gaps, rejected epochs, warnings, RMS."""
    c = pair.clock
    v = pair.valid

    def rms(a: np.ndarray) -> list[float | None]:
        sel = a[v]
        out: list[float | None] = []
        for j in range(3):
            col = sel[:, j][np.isfinite(sel[:, j])]
            out.append(float(np.sqrt(np.mean(col**2))) if col.size else None)
        return out

    return {
        "clock": {
            "definition": "t_ref = t_ins + offset_s + drift_ppm*1e-6*(t_ins - t_mid), seconds; "
            "t_ins = INS time after its own clock's conversion to GPS time",
            "offset_s": c.offset_s,
            "sigma_offset_s": _finite(c.sigma_offset_s),
            "drift_ppm": c.drift_ppm,
            "sigma_drift_ppm": _finite(c.sigma_drift_ppm),
            "t_mid_gps_ns": int(c.t_mid_gps_ns),
            "method": c.method,
            "ambiguity": _finite(c.ambiguity),
            "max_sigma_time_s": (
                float(np.max(pair.sigma_time_s)) if pair.sigma_time_s is not None else None
            ),
            "trial_offsets_s": [round(float(x), 6) for x in c.trial_offsets_s],
            "trial_cost": [_finite(float(x)) for x in c.trial_cost],
        },
        "epochs": {"total": len(pair), "valid": int(v.sum())},
        "t_start_gps_ns": int(pair.t_gps_ns[0]),
        "t_end_gps_ns": int(pair.t_gps_ns[-1]),
        "start_utc": iso_utc_from_gps_ns(int(pair.t_gps_ns[0])),
        "end_utc": iso_utc_from_gps_ns(int(pair.t_gps_ns[-1])),
        "duration_s": pair.duration_s,
        "lever_arm_b_m": [float(x) for x in pair.lever_arm_b_m],
        "rms_dpos_ned_m": rms(pair.dpos_ned_m),
        "rms_dvel_ned_mps": rms(pair.dvel_ned_mps),
        "gaps": [
            {
                "t_start_gps_ns": g.t_start_gps_ns,
                "t_end_gps_ns": g.t_end_gps_ns,
                "duration_s": (g.t_end_gps_ns - g.t_start_gps_ns) / NS_PER_S,
                "reason": g.reason,
            }
            for g in pair.gaps
        ],
        "rejected": dict(pair.rejected),
        "warnings": [
            {
                "kind": str(w.kind),
                "message": w.message,
                "t_start_gps_s": w.t_start_gps_s,
                "t_end_gps_s": w.t_end_gps_s,
                "count": w.count,
            }
            for w in pair.warnings
        ],
        "ingest_warnings": [str(w) for w in pair.ingest_warnings],
        "sources": [{"path": s.path, "format": s.format, "sha256": s.sha256} for s in pair.sources],
    }


def export_parquet(pair: AlignedPair, path: Path | str) -> Path:
    """Write the per-epoch differences (:func:`to_frame`) to a Parquet file; returns its path."""
    path = Path(path)
    frame = to_frame(pair)
    atomic_write(path, lambda p: frame.to_parquet(p, index=False))
    return path


def write_alignment(pair: AlignedPair, out_dir: Path | str) -> tuple[Path, Path]:
    """``differences.parquet`` and ``alignment.json`` in ``out_dir`` (created if needed)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    pq = export_parquet(pair, out / "differences.parquet")
    js = out / "alignment.json"
    text = json.dumps(summary(pair), indent=2, allow_nan=False)
    atomic_write(js, lambda p: p.write_text(text + "\n", encoding="utf-8"))
    return pq, js
