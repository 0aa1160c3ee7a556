"""The names the stages share: error sources, models, vertical channels, solution kinds.

Every name is a :class:`~enum.StrEnum` whose value is the string report.json, plan.json, the
configuration files, the catalog and the command line use; those strings are a contract, so a
value never changes (a member compares and hashes as its string: ``Source.TILT_N_FINAL ==
"tilt_n_final"``). estimate produces them; report, plan and navcert import them from the
``estimate`` face. This module imports nothing (it is read at start-up).

Units of the sources (SI; ``SourceEstimate.unit`` says which): drifts and gyro biases rad/s,
accelerometer biases m/s², tilts and heading rad, the residual clock offset s and drift s/s.
"""

from __future__ import annotations

from enum import StrEnum


class Source(StrEnum):
    """The smoothers' estimated error sources: the keys of ``Estimate.sources`` and of
    report.json's ``estimates`` (and each verdict's ``criterion``).

    Both models: the navigation-frame components (C_nb times the body-frame ones, flight mean)
    of the gyro drift [rad/s] and the accelerometer bias [m/s²], and the tilt φ at the last
    epoch [rad] (C_nb(INS) = (I − [φ×]) C_nb(true)). The ``3d`` model also: the body-frame
    (FRD) gyro [rad/s] and accelerometer [m/s²] biases, the heading error at the last epoch
    [rad] and, when align estimated the clock of two recorders, the residual clock offset [s]
    and drift [s/s] (the correction to align's clock relation).
    """

    GYRO_DRIFT_N = "gyro_drift_n"
    GYRO_DRIFT_E = "gyro_drift_e"
    ACCEL_BIAS_N = "accel_bias_n"
    ACCEL_BIAS_E = "accel_bias_e"
    TILT_N_FINAL = "tilt_n_final"
    TILT_E_FINAL = "tilt_e_final"
    GYRO_BIAS_X = "gyro_bias_x"
    GYRO_BIAS_Y = "gyro_bias_y"
    GYRO_BIAS_Z = "gyro_bias_z"
    ACCEL_BIAS_X = "accel_bias_x"
    ACCEL_BIAS_Y = "accel_bias_y"
    ACCEL_BIAS_Z = "accel_bias_z"
    HEADING_ERROR_FINAL = "heading_error_final"
    CLOCK_OFFSET_RESIDUAL = "clock_offset_residual"
    CLOCK_DRIFT_RESIDUAL = "clock_drift_residual"


class Derived(StrEnum):
    """Quantities derived from the sources (``Estimate.derived``, report.json ``derived``):
    the drift-minus-heading-rate combinations a straight flight determines [rad/s] and the
    refined clock relation, align's estimate plus the residual (offset [s], drift [s/s])."""

    GYRO_DRIFT_N_MINUS_HEADING_RATE = "gyro_drift_n_minus_heading_rate"
    GYRO_DRIFT_E_MINUS_HEADING_RATE = "gyro_drift_e_minus_heading_rate"
    CLOCK_OFFSET_REFINED = "clock_offset_refined"
    CLOCK_DRIFT_REFINED = "clock_drift_refined"


class ModelSource(StrEnum):
    """The error sources of the seed paper's single-channel model (MODEL.md §1), in the column
    order of its input matrix G: gyro drift ω_dr [rad/s], accelerometer bias Δa [m/s²], Earth
    radius error ΔR [m], gravity error Δg [m/s²], reference velocity error ΔVc [m/s] and
    position error ΔSc [m]. They are the criteria file's ``[ins_class]`` keys and the sources
    of report.json's ``contributions``."""

    GYRO_DRIFT = "gyro_drift"
    ACCEL_BIAS = "accel_bias"
    RADIUS_ERROR = "radius_error"
    GRAVITY_ERROR = "gravity_error"
    GNSS_VEL_ERROR = "gnss_vel_error"
    GNSS_POS_ERROR = "gnss_pos_error"


class Model(StrEnum):
    """The error-state models a smoother runs (``Estimate.model``, report.json ``model``)."""

    #: the 16-state error-state model (needs the INS attitude)
    THREE_D = "3d"
    #: the paper's two horizontal channels
    CHANNEL = "channel"


class ModelChoice(StrEnum):
    """Which models to run (``--model``, ``[estimator] model``): one of :class:`Model`, or
    ``auto`` (every model the flight allows, the headline from ``3d`` when it has attitude) or
    ``both`` (insist on both)."""

    AUTO = "auto"
    THREE_D = "3d"
    CHANNEL = "channel"
    BOTH = "both"


class VerticalMode(StrEnum):
    """What the INS's vertical channel is said to be (``SmootherOptions.vertical``,
    ``--vertical``, ``[vertical] model``; docs/model.md, "The vertical channel")."""

    #: the loop's gains by maximum likelihood from the flight (an unknown INS; the default)
    IDENTIFY = "identify"
    #: a baro-inertial loop with the stated gains, else the third-order loop of a time constant
    LOOP = "loop"
    #: free inertial (short flights)
    FREE = "free"
    #: a loop closed on a GNSS height (stated gains, else identified)
    GNSS_HEIGHT = "gnss_height"
    #: a pure barometric height: the vertical errors decoupled from the inertial ones
    BARO = "baro"


class VerticalKind(StrEnum):
    """The vertical channel the ``3d`` model used (``VerticalModel.kind``, report.json
    ``vertical_model.kind``): as :class:`VerticalMode` minus ``identify``, plus ``decoupled``
    (the flight could not identify the loop)."""

    FREE = "free"
    LOOP = "loop"
    GNSS_HEIGHT = "gnss_height"
    BARO = "baro"
    DECOUPLED = "decoupled"


class SolutionKind(StrEnum):
    """What kind of navigation solution the INS stream is (judged before any verdict).

    - ``free``: free-inertial horizontal channels (the vertical may be baro- or GNSS-height-
      aided): the error model applies and every criterion can be judged.
    - ``corrected``: the paper's GNSS-corrected loop with known gains K1..K3.
    - ``fused``: a solution that already fuses the reference it is judged against (ArduPilot /
      PX4 EKF outputs, ROS fusion nodes): criteria that assume an unaided INS do not apply.
    """

    FREE = "free"
    CORRECTED = "corrected"
    FUSED = "fused"


def choices(kind: type[StrEnum]) -> tuple[str, ...]:
    """The plain strings of an enum's members, in order (choices for click and messages)."""
    return tuple(m.value for m in kind)
