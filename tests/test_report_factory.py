"""Builders of AlignedPair / Estimate objects for the report tests (no upstream stage runs).

The pair is a straight northbound flight at 50° N; its INS − reference differences are those of
a free-inertial single channel with the given gyro drift and accelerometer bias (closed forms of
MODEL.md §3) plus seeded reference noise; the Estimate reports chosen values and σ.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pandas as pd

from align.pair import AlignedPair, AlignWarning, AlignWarningKind, ClockRelation
from estimate.result import (
    Confound,
    Consistency,
    Estimate,
    EstimateWarning,
    EstimateWarningKind,
    SourceEstimate,
)
from ingest.errors import IngestWarning, WarningKind
from ingest.flightlog import SourceInfo
from navbase.units import DEG_PER_H_TO_RAD_PER_S, UG_TO_MPS2

G = 9.81
R = 6_370_000.0
WS = math.sqrt(G / R)
T0_GPS_NS = 1_400_000_000 * 1_000_000_000


def make_pair(
    duration_s: float = 1800.0,
    rate_hz: float = 1.0,
    drift_degph: float = 0.008,
    bias_ug: float = 40.0,
    speed_mps: float = 200.0,
    seed: int = 1,
    warning_text: str = "reference outage 10 s",
) -> AlignedPair:
    rng = np.random.default_rng(seed)
    n = int(duration_s * rate_hz) + 1
    t = np.arange(n) / rate_hz
    w = drift_degph * DEG_PER_H_TO_RAD_PER_S
    a = bias_ug * UG_TO_MPS2
    ds = -R * w * (t - np.sin(WS * t) / WS) + a * (1 - np.cos(WS * t)) / WS**2
    dv = -R * w * (1 - np.cos(WS * t)) + a * np.sin(WS * t) / WS
    lat0 = math.radians(50.0)
    lat = lat0 + speed_mps * t / R
    ref_llh = np.column_stack([lat, np.full(n, math.radians(10.0)), np.full(n, 10_000.0)])
    dpos = np.column_stack([ds, 0.5 * ds, np.zeros(n)]) + rng.normal(0.0, 0.5, (n, 3))
    dvel = np.column_stack([dv, 0.5 * dv, np.zeros(n)]) + rng.normal(0.0, 0.05, (n, 3))
    ins_llh = ref_llh + np.column_stack([dpos[:, 0] / R, dpos[:, 1] / R, -dpos[:, 2]])
    ref_vel = np.tile([speed_mps, 0.0, 0.0], (n, 1))
    offsets = np.linspace(-2.0, 2.0, 81)
    clock = ClockRelation(
        offset_s=0.25,
        sigma_offset_s=0.001,
        drift_ppm=1.5,
        sigma_drift_ppm=0.2,
        t_mid_gps_ns=T0_GPS_NS + int(duration_s / 2 * 1e9),
        method="estimated",
        ambiguity=0.1,
        trial_offsets_s=offsets,
        trial_cost=(offsets - 0.25) ** 2 + 0.01,
    )
    return AlignedPair(
        t_gps_ns=T0_GPS_NS + (t * 1e9).astype(np.int64),
        valid=np.ones(n, dtype=bool),
        ins_llh=ins_llh,
        ref_llh=ref_llh,
        ins_vel_ned_mps=ref_vel + dvel,
        ref_vel_ned_mps=ref_vel,
        dpos_ned_m=dpos,
        dvel_ned_mps=dvel,
        sigma_pos_ned_m=np.tile([0.5, 0.5, 1.0], (n, 1)),
        sigma_vel_ned_mps=np.full((n, 3), 0.05),
        C_nb=None,
        fsp_b_mps2=None,
        rate_b_radps=None,
        clock=clock,
        lever_arm_b_m=np.zeros(3),
        ins_full=pd.DataFrame({"t_gps_ns": T0_GPS_NS + (t * 1e9).astype(np.int64)}),
        warnings=(AlignWarning(AlignWarningKind.GAP, warning_text),),
    )


def make_estimate(
    pair: AlignedPair,
    values: Mapping[str, tuple[float, float, str]] | None = None,
    model: str = "3d",
    nis_verdict: str = "consistent",
    warning_text: str = "tilt and accelerometer bias weakly separable",
) -> Estimate:
    """``values``: source name -> (value, sigma, SI unit)."""
    if values is None:
        values = {
            "gyro_drift_n": (
                0.002 * DEG_PER_H_TO_RAD_PER_S,
                0.001 * DEG_PER_H_TO_RAD_PER_S,
                "rad/s",
            ),
            "gyro_drift_e": (
                0.008 * DEG_PER_H_TO_RAD_PER_S,
                0.001 * DEG_PER_H_TO_RAD_PER_S,
                "rad/s",
            ),
            "accel_bias_n": (40.0 * UG_TO_MPS2, 5.0 * UG_TO_MPS2, "m/s2"),
            "accel_bias_e": (-10.0 * UG_TO_MPS2, 5.0 * UG_TO_MPS2, "m/s2"),
            "tilt_n_final": (4e-6, 1e-6, "rad"),
            "tilt_e_final": (-2e-6, 1e-6, "rad"),
        }
    n = len(pair)
    t_s = pair.t_gps_ns / 1e9
    cols: dict[str, np.ndarray] = {"t_gps_s": t_s}
    for name in ("tilt_n_rad", "tilt_e_rad"):
        cols[name] = np.linspace(0.0, 4e-6, n)
        cols[f"sigma_{name}"] = np.full(n, 1e-6)
    for j, a in enumerate("ned"):
        cols[f"dpos_{a}_m"] = pair.dpos_ned_m[:, j]
        cols[f"sigma_dpos_{a}_m"] = np.full(n, 0.3)
        cols[f"dvel_{a}_mps"] = pair.dvel_ned_mps[:, j]
        cols[f"sigma_dvel_{a}_mps"] = np.full(n, 0.03)
    for a in "ne":
        cols[f"gyro_drift_{a}_radps"] = np.full(n, 0.005 * DEG_PER_H_TO_RAD_PER_S)
        cols[f"sigma_gyro_drift_{a}_radps"] = np.full(n, 0.001 * DEG_PER_H_TO_RAD_PER_S)
        cols[f"accel_bias_{a}_mps2"] = np.full(n, 20 * UG_TO_MPS2)
        cols[f"sigma_accel_bias_{a}_mps2"] = np.full(n, 5 * UG_TO_MPS2)
    rng = np.random.default_rng(2)
    innov = pd.DataFrame(
        {"t_gps_s": t_s, "nu_pos_n": rng.normal(size=n), "nu_vel_n": rng.normal(size=n)}
    )
    sources = {
        name: SourceEstimate(name, v, s, u, observability=0.1, description=f"test {name}")
        for name, (v, s, u) in values.items()
    }
    return Estimate(
        model=model,
        t_gps_ns=pair.t_gps_ns,
        states=pd.DataFrame(cols),
        sources=sources,
        innovations=innov,
        consistency=Consistency(1.02, 6, n, 0.95, 1.05, nis_verdict, 3, 5.0),
        confounds=(Confound("tilt_n", "accel_bias_e", 0.996, "straight flight"),),
        residual_rms={"pos_m": 0.5},
        warnings=(EstimateWarning(EstimateWarningKind.CONFOUNDED, warning_text),),
    )


def make_sources(path: str = "/data/flight.bin") -> tuple[SourceInfo, ...]:
    return (
        SourceInfo(
            path,
            "dataflash",
            1234,
            1800.0,
            {"GPS": 10},
            {"ins": "XKF1", "gnss": "GPS"},
            sha256="ab" * 32,
        ),
    )


def make_ingest_warnings(text: str = "CRC failure") -> tuple[IngestWarning, ...]:
    return (IngestWarning(WarningKind.CRC, text, path="/data/flight.bin", offset=1024),)
