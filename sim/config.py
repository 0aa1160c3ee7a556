"""The simulator's one configuration record, :class:`SimConfig`.

Defaults describe a navigation-grade INS on an An-148-style aircraft at about 50° N. Field
names carry their unit; angles given in degrees (``_deg``, ``_deg_per_h``, ``_arcsec``) are the
user-facing edge and are converted to radians inside the simulator. A ``None`` bias means
"draw it from the stated 1σ with the seed".
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any

from sim.errors import SimConfigError

PROFILES = ("an148", "straight", "racetrack", "plan")
SEGMENT_KINDS = ("straight", "turn", "climb")
MODES = ("free", "corrected", "fused")
VERTICAL_AIDING = ("baro", "gnss", "none")
VERTICAL_LOOP_ORDERS = (2, 3)

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class Segment:
    """One piece of a ``plan`` profile (``sim.legs``), relative to the aircraft's state.

    ``straight``: level flight for ``duration_s``; ``climb``: ``climb_m`` of height change
    (negative: descent) over ``duration_s`` on the current heading; ``turn``: a coordinated
    turn by ``turn_deg`` (positive right) at ``turn_rate_deg_s`` or, when given, at
    ``bank_deg``; its duration follows from the rate and the roll-rate limit.
    """

    kind: str
    duration_s: float = 0.0
    turn_deg: float = 0.0
    turn_rate_deg_s: float | None = None
    bank_deg: float | None = None
    climb_m: float = 0.0


@dataclass(frozen=True, slots=True)
class SimConfig:
    """What to simulate (see the field comments for units and meaning)."""

    profile: str = "an148"
    duration_s: float = 9000.0
    seed: int = 0
    # --- start and flight -------------------------------------------------------------------
    start_lat_deg: float = 50.0
    start_lon_deg: float = 30.0
    start_heading_deg: float = 0.0  # true heading of the first leg, clockwise from north
    ground_alt_m: float = 150.0  # aerodrome ellipsoidal height (an148)
    cruise_alt_m: float = 10_600.0  # ellipsoidal height of the cruise
    speed_mps: float = 230.0  # cruise ground speed (no wind: TAS = ground speed)
    turn_rate_deg_s: float = 1.5  # rate one-half
    roll_rate_max_deg_s: float = 5.0
    leg_s: float = 480.0  # racetrack leg length (time)
    ground_align_s: float = 120.0  # an148: stationary time before the take-off roll
    start_time_utc: str = "2026-06-15T08:00:00"  # true start of the flight (UTC)
    # --- rates ------------------------------------------------------------------------------
    imu_rate_hz: float = 100.0
    ins_rate_hz: float = 50.0  # INS output stream rate; imu_rate / ins_rate must be an integer
    gnss_rate_hz: float = 5.0  # imu_rate / gnss_rate must be an integer
    # --- GNSS reference ---------------------------------------------------------------------
    gnss_sigma_h_m: float = 0.5  # 1σ per horizontal axis (north and east), as reported
    gnss_sigma_v_m: float = 1.0  # 1σ vertical
    gnss_sigma_vel_mps: float = 0.05  # 1σ per velocity axis (N, E, D)
    gnss_noise: bool = True  # False: the reference is exact (its reported σ stay as given)
    gnss_outages_s: tuple[tuple[float, float], ...] = ()  # (start, end) s since flight start
    lever_arm_b_m: Vec3 = (0.0, 0.0, 0.0)  # GNSS antenna position in body FRD from the INS
    # --- IMU errors -------------------------------------------------------------------------
    gyro_bias_deg_per_h: Vec3 | None = None  # constant part, body x/y/z; None: drawn
    gyro_bias_sigma_deg_per_h: float = 0.01
    gyro_bias_rw_deg_per_h_per_sqrt_h: float = 0.001
    angle_random_walk_deg_per_sqrt_h: float = 0.002
    accel_bias_ug: Vec3 | None = None  # constant part, body x/y/z; None: drawn
    accel_bias_sigma_ug: float = 35.0
    accel_bias_rw_ug_per_sqrt_h: float = 5.0
    velocity_random_walk_ug_per_sqrt_hz: float = 20.0
    gyro_scale_ppm: Vec3 = (0.0, 0.0, 0.0)
    accel_scale_ppm: Vec3 = (0.0, 0.0, 0.0)
    # the paper's model errors: the INS's Earth radius and gravity are wrong by these
    radius_error_m: float = 0.0
    gravity_error_mps2: float = 0.0
    # --- the INS ----------------------------------------------------------------------------
    # "free" (baro-damped vertical), "corrected" (K1/K2/K3 on GNSS) or "fused" (an EKF-style
    # output that fuses the GNSS: bounded at its noise, sim.fused)
    mode: str = "free"
    omega0_radps: float | None = None  # corrected: triple pole at −ω0; None: 0.01·ω_s
    gains: tuple[float, float, float] | None = None  # corrected: explicit (K1, K2, K3)
    baro_time_constant_s: float = 100.0  # third-order vertical loop: poles at −1/τ [s]
    baro_noise_m: float = 0.0  # 1σ white noise on the barometric altitude
    # the INS's vertical channel: h' −= k1 e, v_D' += k2 e + a, a' = k3 e, e = h − h_aid
    #: the height the loop is closed on: "baro" (barometric height), "gnss" (the reference
    #: fixes' height at the INS, held between fixes, the loop open after 2 missed fixes),
    #: "none" (free-inertial vertical: only for short flights, it diverges as e^(t/570 s))
    vertical_aiding: str = "baro"
    #: 3: k = 3/τ, 3/τ², 1/τ³ (τ = baro_time_constant_s); 2: k = 2ζω0, ω0², 0 (no integrator)
    vertical_loop_order: int = 3
    vertical_omega0_radps: float = 0.02  # second-order loop: natural frequency
    vertical_zeta: float = 0.707  # second-order loop: damping ratio
    initial_tilt_arcsec: tuple[float, float] = (0.0, 0.0)  # INS − truth tilt N, E at start
    initial_heading_error_deg: float = 0.0
    # --- recorder clocks ----------------------------------------------------------------------
    clock_offset_s: float = 3.25  # add to INS stamps (as GPS time) at mid-flight to get GPS time
    clock_drift_ppm: float = 5.0
    label: str = field(default="")
    #: the ``plan`` profile's pieces, flown in order from the start (``navcert plan`` files)
    segments: tuple[Segment, ...] = ()

    def __post_init__(self) -> None:
        check(self)

    @property
    def imu_per_ins(self) -> int:
        return round(self.imu_rate_hz / self.ins_rate_hz)

    @property
    def imu_per_gnss(self) -> int:
        return round(self.imu_rate_hz / self.gnss_rate_hz)

    @property
    def vertical_gains(self) -> tuple[float, float, float]:
        """The vertical loop's (k1 [1/s], k2 [1/s²], k3 [1/s³]); zeros when free inertial."""
        if self.vertical_aiding == "none":
            return (0.0, 0.0, 0.0)
        if self.vertical_loop_order == 2:
            w, z = self.vertical_omega0_radps, self.vertical_zeta
            return (2.0 * z * w, w * w, 0.0)
        tau = self.baro_time_constant_s
        return (3.0 / tau, 3.0 / tau**2, 1.0 / tau**3)

    def without_errors(self) -> SimConfig:
        """This configuration with perfect sensors, Earth model, initial state and reference."""
        zero = (0.0, 0.0, 0.0)
        return replace(
            self,
            gyro_bias_deg_per_h=zero,
            gyro_bias_rw_deg_per_h_per_sqrt_h=0.0,
            angle_random_walk_deg_per_sqrt_h=0.0,
            accel_bias_ug=zero,
            accel_bias_rw_ug_per_sqrt_h=0.0,
            velocity_random_walk_ug_per_sqrt_hz=0.0,
            gyro_scale_ppm=zero,
            accel_scale_ppm=zero,
            radius_error_m=0.0,
            gravity_error_mps2=0.0,
            baro_noise_m=0.0,
            initial_tilt_arcsec=(0.0, 0.0),
            initial_heading_error_deg=0.0,
            gnss_noise=False,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict of every field."""
        return asdict(self)


def _ratio_ok(a: float, b: float) -> bool:
    r = a / b
    return r >= 1.0 and abs(r - round(r)) < 1e-9


def check(cfg: SimConfig) -> None:
    """Raise :class:`SimConfigError` naming the first inconsistent field."""
    if cfg.profile not in PROFILES:
        raise SimConfigError("profile", f"{cfg.profile!r} is not one of {', '.join(PROFILES)}")
    if cfg.mode not in MODES:
        raise SimConfigError("mode", f"{cfg.mode!r} is not one of {', '.join(MODES)}")
    if not cfg.duration_s > 0:
        raise SimConfigError("duration_s", f"must be positive, got {cfg.duration_s}")
    positive = (
        "imu_rate_hz", "ins_rate_hz", "gnss_rate_hz", "speed_mps", "turn_rate_deg_s",
        "roll_rate_max_deg_s", "leg_s", "baro_time_constant_s",
    )  # fmt: skip
    for name in positive:
        if not getattr(cfg, name) > 0:
            raise SimConfigError(name, f"must be positive, got {getattr(cfg, name)}")
    non_negative = (
        "gnss_sigma_h_m", "gnss_sigma_v_m", "gnss_sigma_vel_mps", "gyro_bias_sigma_deg_per_h",
        "gyro_bias_rw_deg_per_h_per_sqrt_h", "angle_random_walk_deg_per_sqrt_h",
        "accel_bias_sigma_ug", "accel_bias_rw_ug_per_sqrt_h",
        "velocity_random_walk_ug_per_sqrt_hz", "baro_noise_m", "ground_align_s",
    )  # fmt: skip
    for name in non_negative:
        if not getattr(cfg, name) >= 0:
            raise SimConfigError(name, f"must not be negative, got {getattr(cfg, name)}")
    if cfg.vertical_aiding not in VERTICAL_AIDING:
        raise SimConfigError(
            "vertical_aiding", f"{cfg.vertical_aiding!r} is not one of {', '.join(VERTICAL_AIDING)}"
        )
    if cfg.vertical_loop_order not in VERTICAL_LOOP_ORDERS:
        raise SimConfigError(
            "vertical_loop_order", f"must be 2 or 3, got {cfg.vertical_loop_order}"
        )
    for name in ("vertical_omega0_radps", "vertical_zeta"):
        if not getattr(cfg, name) > 0:
            raise SimConfigError(name, f"must be positive, got {getattr(cfg, name)}")
    if cfg.omega0_radps is not None and not cfg.omega0_radps > 0:
        raise SimConfigError("omega0_radps", f"must be positive, got {cfg.omega0_radps}")
    for name in ("ins_rate_hz", "gnss_rate_hz"):
        if not _ratio_ok(cfg.imu_rate_hz, getattr(cfg, name)):
            raise SimConfigError(
                name,
                f"imu_rate_hz ({cfg.imu_rate_hz}) must be an integer multiple of {name} "
                f"({getattr(cfg, name)})",
            )
    if abs(cfg.start_lat_deg) > 80.0:
        raise SimConfigError("start_lat_deg", "must be within ±80° (no polar navigation)")
    for start, end in cfg.gnss_outages_s:
        if not 0 <= start < end:
            raise SimConfigError("gnss_outages_s", f"({start}, {end}) is not 0 ≤ start < end")
    if cfg.profile == "plan" and not cfg.segments:
        raise SimConfigError("segments", "the plan profile needs at least one segment")
    for seg in cfg.segments:
        if seg.kind not in SEGMENT_KINDS:
            raise SimConfigError("segments", f"{seg.kind!r} is not one of {SEGMENT_KINDS}")
        if seg.kind != "turn" and not seg.duration_s > 0:
            raise SimConfigError("segments", f"a {seg.kind} needs a positive duration")
    if cfg.profile == "an148" and cfg.cruise_alt_m <= cfg.ground_alt_m:
        raise SimConfigError("cruise_alt_m", "must be above ground_alt_m")
