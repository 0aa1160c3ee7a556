"""The keys of the run configuration's own sections: each TOML key, its unit, its field.

The criteria file's sections (``name``, ``[decision]``, ``[ins_class]``, ``[loop]``,
``[criteria]``, ``[solution]``, ``[vertical]``) are parsed by :mod:`report.criteria`; this
module describes the sections the run configuration adds: ``[estimator]``
(:class:`estimate.options.SmootherOptions`), ``[alignment]`` and ``[reference]``
(:class:`align.options.AlignOptions`) and ``[roles]`` (which messages / topics are which).

Every key carries its unit in its name (``gyro_bias_sigma0_deg_per_h``, ``lever_arm_b_m``)
and takes a bare number in that unit; :attr:`Key.factor` turns it into the SI value the
dataclass field holds (radians, rad/s, m/s², s). A key whose unit suffix differs from the one
listed (``gyro_bias_sigma0_rad_per_s``) is an unknown key, and the error names the right one.
"""

from __future__ import annotations

from dataclasses import dataclass

from estimate import ModelChoice, choices
from navbase.units import (
    ARCSEC_TO_RAD,
    DEG_PER_H_TO_RAD_PER_S,
    DEG_PER_SQRT_H_TO_RAD_PER_SQRT_S,
    DEG_TO_RAD,
    UG_TO_MPS2,
)

#: 1 µg/√h of accelerometer bias random walk in (m/s²)/√s
UG_PER_SQRT_H = UG_TO_MPS2 / 60.0
#: 1 °/h/√h of gyro bias random walk in (rad/s)/√s
DEG_PER_H_PER_SQRT_H = DEG_PER_H_TO_RAD_PER_S / 60.0
#: 1 ppm in s/s
PPM = 1e-6

#: the error models ``--model`` chooses from (estimate.ModelChoice)
MODELS: tuple[str, ...] = choices(ModelChoice)
#: the Kalman engines (estimate.kalman.ENGINES)
KALMAN_ENGINES = ("compiled", "numpy")


@dataclass(frozen=True, slots=True)
class Key:
    """One TOML key: ``key`` in the file, ``field`` of the dataclass, the value's ``kind``.

    ``kind``: ``"float"``, ``"int"``, ``"bool"``, ``"str"`` (one of ``choices``), ``"vec3"``
    (three numbers), ``"names"`` (a list of strings). ``factor``: the file's value × factor =
    the field's SI value (``divide``: the file's value / factor, for ppm, so that 5 ppm is the
    literal 5e-6). ``optional``: the field may be None (the key is then absent from the
    file). ``minimum``: the smallest allowed value (None: any); ``positive``: > 0.
    """

    key: str
    field: str
    kind: str
    doc: str
    factor: float = 1.0
    optional: bool = False
    minimum: float | None = 0.0
    positive: bool = False
    choices: tuple[str, ...] = ()
    divide: bool = False

    def to_si(self, value: float) -> float:
        """The file's value in SI."""
        return value / self.factor if self.divide else value * self.factor

    def from_si(self, value: float) -> float:
        """An SI value in the file's unit."""
        return value * self.factor if self.divide else value / self.factor


def _f(key: str, field: str, doc: str, factor: float = 1.0, **kw: object) -> Key:
    return Key(key, field, "float", doc, factor, **kw)  # type: ignore[arg-type]


#: ``[estimator]``: SmootherOptions (the vertical channel is ``[vertical]``'s)
ESTIMATOR: tuple[Key, ...] = (
    Key(
        "model",
        "model",
        "str",
        "error model: auto (3d when the log has attitude), 3d, channel, both",
        choices=MODELS,
    ),
    _f(
        "tilt_sigma0_arcsec",
        "tilt_sigma0_rad",
        "prior 1σ of the tilt",
        ARCSEC_TO_RAD,
        positive=True,
    ),
    _f(
        "heading_sigma0_deg",
        "heading_sigma0_rad",
        "prior 1σ of the heading error (3d)",
        DEG_TO_RAD,
        positive=True,
    ),
    _f(
        "gyro_bias_sigma0_deg_per_h",
        "gyro_bias_sigma0_radps",
        "prior 1σ of each gyro bias",
        DEG_PER_H_TO_RAD_PER_S,
        positive=True,
    ),
    _f(
        "accel_bias_sigma0_ug",
        "accel_bias_sigma0_mps2",
        "prior 1σ of each accelerometer bias",
        UG_TO_MPS2,
        positive=True,
    ),
    _f(
        "pos_sigma0_m",
        "pos_sigma0_m",
        "prior 1σ of the position error (absent: the first measurement's stated accuracy)",
        optional=True,
        positive=True,
    ),
    _f(
        "vel_sigma0_mps",
        "vel_sigma0_mps",
        "prior 1σ of the velocity error (absent: the first measurement's stated accuracy)",
        optional=True,
        positive=True,
    ),
    _f(
        "clock_offset_sigma0_floor_s",
        "clock_offset_sigma0_floor_s",
        "floor of the residual clock offset state's prior 1σ (align's σ, never below this)",
    ),
    _f(
        "clock_drift_sigma0_floor_ppm",
        "clock_drift_sigma0_floor_s_per_s",
        "floor of the residual clock drift state's prior 1σ",
        1.0 / PPM,
        divide=True,
    ),
    _f(
        "angle_random_walk_deg_per_sqrt_h",
        "angle_random_walk_rad_per_sqrt_s",
        "gyro angle random walk",
        DEG_PER_SQRT_H_TO_RAD_PER_SQRT_S,
    ),
    _f(
        "velocity_random_walk_ug_per_sqrt_hz",
        "velocity_random_walk_mps_per_sqrt_s",
        "accelerometer velocity random walk",
        UG_TO_MPS2,
    ),
    _f(
        "gyro_bias_rw_deg_per_h_per_sqrt_h",
        "gyro_bias_rw_radps_per_sqrt_s",
        "gyro bias random walk",
        DEG_PER_H_PER_SQRT_H,
    ),
    _f(
        "accel_bias_rw_ug_per_sqrt_h",
        "accel_bias_rw_mps2_per_sqrt_s",
        "accelerometer bias random walk",
        UG_PER_SQRT_H,
    ),
    _f(
        "gate_sigma",
        "gate_sigma",
        "innovation gate per component [σ of the innovation]",
        positive=True,
    ),
    Key("use_velocity", "use_velocity", "bool", "use the reference velocity as a measurement"),
    _f(
        "fit_variance_factor_tolerance",
        "fit_variance_factor_tolerance",
        "variance factor (mean NIS / dof) above which inconsistency is warned about",
        positive=True,
    ),
    _f(
        "fit_max_variance_factor",
        "fit_max_variance_factor",
        "variance factor above which the model does not fit and no verdict may rest on it",
        positive=True,
    ),
    _f("fit_window_s", "fit_window_s", "window of the per-window variance factors", positive=True),
    _f(
        "fit_max_window_ratio",
        "fit_max_window_ratio",
        "largest / smallest window factor above which the windows show structure",
        positive=True,
    ),
    _f(
        "fit_max_gated_fraction",
        "fit_max_gated_fraction",
        "share of the measurement components the gate may reject [fraction]",
    ),
    _f(
        "fit_max_excursion_sigma",
        "fit_max_excursion_sigma",
        "largest move of a random-walk state in σ of its own random walk",
        positive=True,
    ),
    Key(
        "kalman_engine",
        "kalman_engine",
        "str",
        "compiled (C kernels, or numba's: NAVCERT_KERNELS) or numpy (reference loop)",
        choices=KALMAN_ENGINES,
    ),
    Key(
        "vertical_identify_epochs",
        "vertical_identify_epochs",
        "int",
        "identification: block-averaged epochs of its likelihood",
        minimum=10,
    ),
    _f(
        "vertical_identify_max_block_s",
        "vertical_identify_max_block_s",
        "identification: longest block of reference epochs averaged into one",
        positive=True,
    ),
    _f(
        "vertical_identify_max_rel_sigma",
        "vertical_identify_max_rel_sigma",
        "identification: largest relative 1σ of ω0, ζ for the loop to count as identified",
        positive=True,
    ),
    _f(
        "vertical_decoupled_accel_noise_mps2_per_sqrt_hz",
        "vertical_decoupled_accel_noise_mps2_per_sqrt_hz",
        "decoupled vertical: white acceleration noise driving the vertical velocity error",
        positive=True,
    ),
)

#: ``[alignment]``: AlignOptions (the reference's accuracy is ``[reference]``'s)
ALIGNMENT: tuple[Key, ...] = (
    Key(
        "lever_arm_b_m",
        "lever_arm_b_m",
        "vec3",
        "INS reference point → GNSS antenna, body FRD (forward, right, down)",
        minimum=None,
    ),
    _f(
        "given_offset_s",
        "given_offset_s",
        "known INS → reference clock offset (absent: from the clocks / the motion)",
        optional=True,
        minimum=None,
    ),
    _f(
        "given_drift_ppm",
        "given_drift_ppm",
        "known INS clock drift against the reference",
        optional=True,
        minimum=None,
    ),
    _f(
        "max_interp_gap_s",
        "max_interp_gap_s",
        "no INS interpolation across a longer step",
        positive=True,
    ),
    Key(
        "min_fix_type",
        "min_fix_type",
        "int",
        "reference epochs below this fix type are "
        "rejected (3: 3-D, 4: DGPS, 5: RTK float, 6: RTK fixed)",
        minimum=0,
    ),
    _f(
        "max_sigma_h_m",
        "max_sigma_h_m",
        "reference epochs whose stated horizontal 1σ is worse are rejected",
        positive=True,
    ),
    _f(
        "max_offset_search_s",
        "max_offset_search_s",
        "half-width of the clock offset search",
        positive=True,
    ),
    Key("ros_time_is_gps", "ros_time_is_gps", "bool", "ROS stamps are on GPS time (else UTC)"),
    _f(
        "highpass_s",
        "highpass_s",
        "moving average removed before the fine clock fit",
        positive=True,
    ),
    Key(
        "verify_shared_clock",
        "verify_shared_clock",
        "bool",
        "match the motion even when the clocks are known (warns on a GNSS latency)",
    ),
    Key(
        "check_clock_pieces",
        "check_clock_pieces",
        "bool",
        "match each piece of the flight again (an INS clock step)",
    ),
    Key(
        "fit_ins_errors",
        "fit_ins_errors",
        "bool",
        "fit heading-error and bias shapes alongside the clock",
    ),
    Key(
        "estimate_shared_latency",
        "estimate_shared_latency",
        "bool",
        "with known clocks, use the motion-matched offset (a GNSS latency) instead",
    ),
    Key(
        "nominal_clock",
        "nominal_clock",
        "bool",
        "start from the relation the streams' absolute clocks state (nominal_link)",
    ),
    _f(
        "nominal_clock_allowance_s",
        "nominal_clock_allowance_s",
        "1σ allowed for an autopilot's UTC against the receiver's",
    ),
    _f(
        "recorder_link_allowance_s",
        "recorder_link_allowance_s",
        "1σ allowed when the clocks meet only through the recorder's stamps",
    ),
)

#: ``[reference]``: the reference's accuracy, where the log states none (or always)
REFERENCE: tuple[Key, ...] = (
    _f(
        "sigma_h_m",
        "reference_sigma_h_m",
        "horizontal position 1σ (absent: stated, else by fix type)",
        optional=True,
        positive=True,
    ),
    _f("sigma_v_m", "reference_sigma_v_m", "vertical position 1σ", optional=True, positive=True),
    _f(
        "sigma_vel_mps",
        "reference_sigma_vel_mps",
        "velocity 1σ per axis",
        optional=True,
        positive=True,
    ),
    Key(
        "replace_stated",
        "reference_sigma_replace",
        "bool",
        "true: these replace the accuracies the log states; false: used only where it states none",
    ),
)

#: ``[roles]``: message types (DataFlash, tlog) or topics (ROS, MCAP) of each role
ROLES: tuple[Key, ...] = (
    Key("ins_topic", "ins", "names", "the INS (empty: the format's defaults)"),
    Key("gnss_topic", "gnss", "names", "the reference"),
    Key("imu_topic", "imu", "names", "the raw IMU"),
)

#: section name -> its keys
SECTIONS: dict[str, tuple[Key, ...]] = {
    "estimator": ESTIMATOR,
    "alignment": ALIGNMENT,
    "reference": REFERENCE,
    "roles": ROLES,
}
