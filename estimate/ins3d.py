"""The ``3d`` error-state smoother: :func:`estimate_3d` over an :class:`~align.pair.AlignedPair`.

Model: ``estimate.ins3d_model`` (16 states: δr NED [m], δv NED [m/s], φ NED [rad], gyro bias
body [rad/s], accelerometer bias body [m/s²], the baro-inertial vertical loop's integrator).
The INS's vertical channel is ``options.vertical`` (``estimate.vertical``: given gains, or the
loop identified from the flight by maximum likelihood; free, GNSS-height aided or decoupled);
transitions in ``estimate.ins3d_dynamics``.
Measurements: INS − reference position (with the lever-arm attitude term) and velocity at valid
reference epochs, noise ``pair.sigma_*``, formed as the phi-angle model's errors
(:func:`phi_angle_differences`: curvilinear position, NED components of each velocity).
The run starts at the first valid epoch, whose position (and velocity) difference initialises
the position (velocity) error state; invalid epochs and gaps are predicted through.
Two recorders: when align estimated the clock relation, the residual clock offset and drift
are two more states (``estimate.ins3d_clock``: priors align's σ, rows v·[1, t − t_mid] and
a·[1, t − t_mid]); ``clock_states=False`` leaves them out.
Measurements and prior: ``estimate.ins3d_measure``; packing into the Estimate:
``estimate.ins3d_report``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from align import AlignedPair
from estimate.errors import EstimationError
from estimate.ins3d_clock import ClockStates, clock_states
from estimate.ins3d_dynamics import fixed_channel, interval_slice, intervals, transitions
from estimate.ins3d_measure import measurements
from estimate.ins3d_model import (
    N_STATES,
    STATE_NAMES,
    VerticalChannel,
    llh_offset_m,
    specific_force_from_velocity,
)
from estimate.ins3d_report import mean_rows, pack_estimate
from estimate.kalman import KalmanRun, KalmanSetup, filter_smooth
from estimate.options import SmootherOptions
from estimate.result import Estimate, EstimateWarning, EstimateWarningKind

if TYPE_CHECKING:
    from estimate.vertical import VerticalChoice


@dataclass(frozen=True)
class Inputs3d:
    """The pair's arrays from the first valid epoch on (n epochs), ready for the model."""

    t_gps_ns: np.ndarray  # (n,) int64
    t_s: np.ndarray  # (n,) s since the first epoch
    lat_rad: np.ndarray  # (n,)
    h_m: np.ndarray  # (n,)
    vel_ned_mps: np.ndarray  # (n, 3) INS velocity
    C_nb: np.ndarray  # (n, 3, 3)
    fsp_ned_mps2: np.ndarray  # (n, 3) over the interval ending at each epoch
    z: np.ndarray  # (n, 6) NaN = not used
    sigma: np.ndarray  # (n, 6) measurement 1σ
    lever_arm_b_m: np.ndarray  # (3,)
    warnings: tuple[EstimateWarning, ...]
    clock: ClockStates | None = None  # residual clock states (two-recorder flights)

    @property
    def n_states(self) -> int:
        """16 plus the residual clock states."""
        return N_STATES + (len(self.clock.terms) if self.clock is not None else 0)

    @property
    def state_names(self) -> tuple[str, ...]:
        return STATE_NAMES + (self.clock.names if self.clock is not None else ())


def phi_angle_differences(pair: AlignedPair) -> tuple[np.ndarray, np.ndarray]:
    """The model's measurements (n, 3) each: δr curvilinear NED [m] and δv [m/s].

    δr = ((R_M + h) δL, (R_N + h) cos L δλ, −δh) from ``ins_llh − ref_llh`` (what the phi-angle
    model propagates and the simulator's truth uses; the tangent-plane chord differs by δr²/2R,
    0.1 m at 1.2 km); δv = ``ins_vel_ned_mps − ref_vel_ned_mps``, each in its own local NED
    frame (rotating the INS velocity into the reference's frame would add δθ × v, 0.03 m/s at
    1 km). Where the positions or velocities are missing, the pair's own differences are kept.
    """
    dpos = llh_offset_m(pair.ins_llh, pair.ref_llh)
    no_llh = ~np.all(np.isfinite(dpos), axis=1)
    dpos[no_llh] = pair.dpos_ned_m[no_llh]
    dvel = np.asarray(pair.ins_vel_ned_mps - pair.ref_vel_ned_mps, dtype=np.float64)
    no_v = ~np.all(np.isfinite(dvel), axis=1)
    dvel[no_v] = pair.dvel_ned_mps[no_v]
    return dpos, dvel


def _fill_from_neighbours(a: np.ndarray, bad: np.ndarray) -> np.ndarray:
    """Rows of ``a`` (n, ...) flagged ``bad`` replaced by the nearest good row (earlier first)."""
    good = np.flatnonzero(~bad)
    j = np.clip(np.searchsorted(good, np.arange(a.shape[0])), 0, good.size - 1)
    prev = good[np.clip(j - 1, 0, good.size - 1)]
    nxt = good[j]
    idx = np.where(
        np.abs(np.arange(a.shape[0]) - prev) <= np.abs(nxt - np.arange(a.shape[0])), prev, nxt
    )
    out: np.ndarray = a[idx]
    return out


def prepare_inputs(
    pair: AlignedPair, options: SmootherOptions, *, with_clock: bool = True
) -> Inputs3d:
    """Check the pair and cut it to the first valid epoch; derive specific force if needed.

    ``with_clock``: add the residual clock states when align estimated the clock relation.
    """
    if pair.C_nb is None:
        raise EstimationError(
            "the 3d model needs the INS attitude (C_nb) and the aligned pair has none; "
            "use model='channel'"
        )
    warnings: list[EstimateWarning] = []
    dpos, dvel = phi_angle_differences(pair)
    ins_ok = (
        np.all(np.isfinite(pair.ins_llh), axis=1)
        & np.all(np.isfinite(pair.ins_vel_ned_mps), axis=1)
        & np.all(np.isfinite(pair.C_nb.reshape(-1, 9)), axis=1)
    )
    usable = pair.valid & np.all(np.isfinite(dpos), axis=1) & ins_ok
    if usable.sum() < 2:
        raise EstimationError(
            f"the aligned pair has {int(usable.sum())} valid position epochs; at least 2 needed"
        )
    i0 = int(np.argmax(usable))
    sl = slice(i0, None)
    t_ns = np.asarray(pair.t_gps_ns[sl], dtype=np.int64)
    dt_ns = np.diff(t_ns)
    if np.any(dt_ns <= 0):
        bad = int(np.argmax(dt_ns <= 0)) + 1 + i0
        raise EstimationError("reference epochs are not strictly increasing in time", epoch=bad)
    t_s = (t_ns - t_ns[0]).astype(np.float64) / 1e9
    llh, vel, C = pair.ins_llh[sl], pair.ins_vel_ned_mps[sl], pair.C_nb[sl]
    no_ins = ~ins_ok[sl]
    if no_ins.any():
        # the model needs an INS state at every epoch: hold the nearest one, measure nothing
        llh, vel, C = (_fill_from_neighbours(a, no_ins) for a in (llh, vel, C))
        warnings.append(
            EstimateWarning(
                EstimateWarningKind.OTHER,
                f"{int(no_ins.sum())} epochs have no INS position, velocity or attitude; "
                "they were predicted through with the neighbouring INS state, unmeasured",
            )
        )
    lat, h = llh[:, 0], llh[:, 2]
    f_from_vel: np.ndarray | None = None
    if pair.fsp_b_mps2 is None:
        f_n = specific_force_from_velocity(t_s, lat, h, vel)
        warnings.append(
            EstimateWarning(
                EstimateWarningKind.DERIVED_INPUT,
                "the log has no specific force; it was derived from the INS velocity "
                "(f = v̇ + (2ω_ie + ω_en) × v − g over each reference interval)",
            )
        )
    else:
        fb = pair.fsp_b_mps2[sl]
        C_mid = C.copy()
        C_mid[1:] = 0.5 * (C[1:] + C[:-1])
        f_n = np.einsum("nij,nj->ni", C_mid, fb)
        bad_f = ~np.all(np.isfinite(f_n), axis=1)
        if bad_f.any():
            f_from_vel = specific_force_from_velocity(t_s, lat, h, vel)
            f_n[bad_f] = f_from_vel[bad_f]
            warnings.append(
                EstimateWarning(
                    EstimateWarningKind.DERIVED_INPUT,
                    f"specific force missing at {int(bad_f.sum())} epochs; derived there from "
                    "the INS velocity",
                )
            )

    valid = pair.valid[sl] & ~no_ins
    z = np.full((t_s.size, 6), np.nan)
    sigma = np.full((t_s.size, 6), np.nan)
    z[valid, 0:3] = dpos[sl][valid]
    sigma[:, 0:3] = pair.sigma_pos_ned_m[sl]
    if options.use_velocity:
        z[valid, 3:6] = dvel[sl][valid]
        sigma[:, 3:6] = pair.sigma_vel_ned_mps[sl]
    no_sigma = np.isfinite(z) & ~(np.isfinite(sigma) & (sigma > 0.0))
    if no_sigma.any():
        z[no_sigma] = np.nan
        warnings.append(
            EstimateWarning(
                EstimateWarningKind.OTHER,
                f"{int(no_sigma.sum())} measurement components have no stated accuracy "
                "(σ missing or ≤ 0) and were not used",
            )
        )
    if not np.all(np.isfinite(z[0, 0:3])):
        raise EstimationError("the first valid epoch has no usable position accuracy", epoch=i0)
    clock, w_clock = clock_states(pair, int(t_ns[0]), with_clock, options)
    warnings += w_clock
    return Inputs3d(
        t_gps_ns=t_ns,
        t_s=t_s,
        lat_rad=lat,
        h_m=h,
        vel_ned_mps=vel,
        C_nb=C,
        fsp_ned_mps2=f_n,
        z=z,
        sigma=sigma,
        lever_arm_b_m=np.asarray(pair.lever_arm_b_m, dtype=np.float64).reshape(3),
        warnings=tuple(warnings),
        clock=clock,
    )


def build_setup(
    inp: Inputs3d, options: SmootherOptions, vertical: VerticalChannel | None = None
) -> KalmanSetup:
    """Φ, Q_d, H, R and the prior for the 16-state model (plus the residual clock states,
    random constants: Φ = I, Q_d = 0 on their block); see the module docstring.

    ``vertical``: the INS's vertical channel; None: :func:`fixed_channel` of the options (no
    identification: ``estimate_3d`` identifies when the options ask for it).
    """
    n, k = inp.t_s.size, inp.n_states
    k0 = N_STATES
    ch = vertical if vertical is not None else fixed_channel(options, inp)
    Phi = np.empty((n, k, k))
    Qd = np.empty((n, k, k))
    Phi[0], Qd[0] = np.eye(k), 0.0
    if k > k0:  # the clock states: random constants
        Phi[1:, k0:, :], Phi[1:, :k0, k0:], Qd[1:, k0:, :], Qd[1:, :k0, k0:] = 0.0, 0.0, 0.0, 0.0
        Phi[1:, k0:, k0:] = np.eye(k - k0)
    if n > 1:
        transitions(intervals(inp), options, ch, out=(Phi[1:, :k0, :k0], Qd[1:, :k0, :k0]))
    meas = measurements(inp, options)
    z, H, x0, P0 = meas.z, meas.H, meas.x0, meas.P0
    R = meas.R
    return KalmanSetup(
        state_names=inp.state_names,
        x0=x0,
        P0=P0,
        Phi=Phi,
        Qd=Qd,
        z=z,
        H=H,
        R=np.where(np.isfinite(z), R, 1.0),
        gate_sigma=options.gate_sigma,
    )


def streamed_setup(
    inp: Inputs3d, options: SmootherOptions, vertical: VerticalChannel
) -> KalmanSetup:
    """:func:`build_setup`'s model with Φ and Q_d made chunk by chunk on demand
    (``KalmanSetup.transitions``, :mod:`estimate.kalman_stream`): the same matrices, epoch for
    epoch, never held for the whole flight."""
    k, k0 = inp.n_states, N_STATES
    iv = intervals(inp)

    def make(lo: int, hi: int) -> tuple[np.ndarray, np.ndarray]:
        a = max(lo, 1)  # epoch 0: identity, no noise (not a transition)
        if k == k0:  # no clock states: the series writes straight into the chunk's arrays
            Phi, Qd = np.empty((hi - lo, k, k)), np.empty((hi - lo, k, k))
            if lo == 0:
                Phi[0], Qd[0] = np.eye(k), 0.0
            if hi > a:
                out = (Phi[a - lo :], Qd[a - lo :])
                transitions(interval_slice(iv, a - 1, hi - 1), options, vertical, out=out)
            return Phi, Qd
        Phi, Qd = np.zeros((hi - lo, k, k)), np.zeros((hi - lo, k, k))
        Phi[:, k0:, k0:] = np.eye(k - k0)  # the clock states: random constants
        if lo == 0:
            Phi[0] = np.eye(k)
        if hi > a:
            phi, qd = transitions(interval_slice(iv, a - 1, hi - 1), options, vertical)
            Phi[a - lo :, :k0, :k0], Qd[a - lo :, :k0, :k0] = phi, qd
        return Phi, Qd

    meas = measurements(inp, options)
    empty = np.zeros((0, k, k))
    return KalmanSetup(
        state_names=inp.state_names,
        x0=meas.x0,
        P0=meas.P0,
        Phi=empty,
        Qd=empty,
        z=meas.z,
        H=meas.H,
        R=np.where(np.isfinite(meas.z), meas.R, 1.0),
        gate_sigma=options.gate_sigma,
        transitions=make,
    )


def run_3d(
    pair: AlignedPair, options: SmootherOptions, *, clock_states: bool = True
) -> tuple[Inputs3d, KalmanSetup, KalmanRun]:
    """Prepare, resolve the vertical channel (identifying it when the options ask), build and
    run the smoother; the pieces :func:`estimate_3d` packs."""
    inp, setup, run, _ = _run(pair, options, clock_states, keep_filtered=True)
    return inp, setup, run


def _run(
    pair: AlignedPair, options: SmootherOptions, clock_states: bool, *, keep_filtered: bool
) -> tuple[Inputs3d, KalmanSetup, KalmanRun, VerticalChoice]:
    """A lean run (``keep_filtered=False``, compiled engine) is streamed: it keeps neither Φ,
    Q_d nor the smoother gains, and sums the flight means :func:`pack_estimate` reports on the
    way (``KalmanRun.flight_mean``)."""
    from estimate.vertical import resolve_vertical  # vertical builds on this module

    inp = prepare_inputs(pair, options, with_clock=clock_states)
    choice = resolve_vertical(inp, options)
    if keep_filtered or options.kalman_engine != "compiled":
        setup = build_setup(inp, options, choice.channel)
        run = filter_smooth(setup, options.kalman_engine, keep_filtered=keep_filtered)
    else:  # lean: Φ, Q_d and the flight-mean rows made chunk by chunk, never held whole
        setup = streamed_setup(inp, options, choice.channel)

        def rows(lo: int, hi: int) -> np.ndarray:
            return mean_rows(inp, lo, hi)

        run = filter_smooth(setup, options.kalman_engine, keep_filtered=False, mean_rows=rows)
    return inp, setup, run, choice


def estimate_3d(
    pair: AlignedPair, options: SmootherOptions | None = None, *, clock_states: bool = True
) -> Estimate:
    """Run the 16-state error-state smoother over ``pair`` and fill the whole Estimate.

    ``clock_states``: when align estimated the clock relation, also estimate the residual clock
    offset and drift (``sources["clock_offset_residual"]`` [s], ``["clock_drift_residual"]``
    [s/s]; ``derived["clock_offset_refined"]``, ``["clock_drift_refined"]``); False takes
    align's clock as exact (the σ then omit its uncertainty). The vertical channel is
    ``options.vertical`` (``estimate.vertical``): ``Estimate.vertical`` records which, with the
    identified gains; their uncertainty is in the sources' σ.
    """
    from estimate.vertical_inflate import inflate

    opts = options if options is not None else SmootherOptions()
    inp, setup, run, choice = _run(pair, opts, clock_states, keep_filtered=False)
    return inflate(pack_estimate(inp, setup, run, opts, vertical=choice.record), choice)
