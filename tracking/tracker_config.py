"""What every tracker is told about the patient and the device, typed and validated once.

``TrackerConfig`` holds the patient's lengths (upper arm, sensor to elbow), the priors (the
nominal shoulder set at calibration), the arm side, and the fault thresholds the trackers
share (stream lost, clock jumps, rope slack). It is built once per session, from the
source's ``SourceInfo`` and the therapist's measurements (``TrackerConfig.from_source``;
the game passes its ``PatientSettings`` values through ``PatientSettings.tracker_config``),
and every tracker factory of ``tracking.state.TRACKERS`` takes it. Trackers read what
applies to them; the method's own parameters (e.g. the heading estimation's) stay with the
method.

Units: m and s as the field names say; positions in the robot frame R.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Real

from tracking.hal import ARM_SIDES, SourceInfo

DEFAULT_UPPER_ARM_LENGTH_M = 0.30  # l_A when neither the therapist nor the device gives one
DEFAULT_SENSOR_TO_ELBOW_M = 0.15  # paper section 4.3.3
DEFAULT_UPPER_ARM_LENGTH_SD_M = 0.02  # a tape between skin landmarks: 1 cm sd, twice for margin


def measured_upper_arm_length(info: SourceInfo, upper_arm_length_m: float | None = None) -> float | None:
    """The upper-arm length (m) measured for this session: the therapist's
    ``upper_arm_length_m`` when given, else the device's ``params["upper_arm_length_m"]``,
    else None (not measured)."""
    if upper_arm_length_m is not None:
        return upper_arm_length_m
    return info.params.get("upper_arm_length_m")


@dataclass(frozen=True)
class TrackerConfig:
    """The patient, the device and the fault thresholds, as the trackers use them.

    arm_side: "right" or "left", the arm the device is strapped to.
    upper_arm_length_m: l_A of Eq. 12, GH centre to elbow, m.
    upper_arm_length_sd_m: the uncertainty (sd) of ``upper_arm_length_m``, m: the prior of the
    tracker's own estimate of l_A (``tracking.inertial.body_calibration``, Eq. 15-16).
    sensor_to_elbow_m: upper-arm IMU to the elbow along the humerus, m (p_E of Eq. 1).
    sensor_lateral_m: the IMU's origin lateral of the humerus axis, m (p_E of Eq. 1).
    sensor_to_elbow_sd_m, sensor_lateral_sd_m: their uncertainties (sd), m: the prior of the
    tracker's lever-arm estimate (``tracking.inertial.lever_arm``, Eq. 19-21).
    nominal_shoulder: (x, y, z) m, robot frame: the shoulder measured at calibration (the
    tolerance centre of compensation detection), or None when the game must set it.
    lost_timeout_s: a stream silent this long is lost (flags ``imu_lost`` / ``robot_lost``).
    time_jump_s: a time stamp this far from its stream's clock is a jump (``time_jump``).
    flag_hold_s: a fault flag stays on the published states this long after the fault.
    bridge_gap_s: IMU gaps up to this long keep the heading estimate (re-anchored).
    slack_tolerance_m: cuff-distance deviation flagged as rope slack, m; None: no check.
    """

    arm_side: str = "right"
    upper_arm_length_m: float = DEFAULT_UPPER_ARM_LENGTH_M
    sensor_to_elbow_m: float = DEFAULT_SENSOR_TO_ELBOW_M
    upper_arm_length_sd_m: float = DEFAULT_UPPER_ARM_LENGTH_SD_M
    sensor_lateral_m: float = 0.0
    sensor_to_elbow_sd_m: float = 0.05
    sensor_lateral_sd_m: float = 0.03
    nominal_shoulder: tuple[float, float, float] | None = None
    lost_timeout_s: float = 0.3
    time_jump_s: float = 5.0
    flag_hold_s: float = 1.0
    bridge_gap_s: float = 30.0
    slack_tolerance_m: float | None = 0.015

    def __post_init__(self) -> None:
        if self.arm_side not in ARM_SIDES:
            raise ValueError(f"TrackerConfig.arm_side: expected one of {list(ARM_SIDES)}, got {self.arm_side!r}")
        for name in ("upper_arm_length_m", "sensor_to_elbow_m", "sensor_lateral_m"):
            v = getattr(self, name)
            if not (_is_number(v) and 0.0 <= v < 1.0):
                raise ValueError(f"TrackerConfig.{name}: expected a length in [0, 1) m, got {v!r}")
            object.__setattr__(self, name, float(v))
        for name in ("upper_arm_length_sd_m", "sensor_to_elbow_sd_m", "sensor_lateral_sd_m", "lost_timeout_s", "time_jump_s", "flag_hold_s", "bridge_gap_s", "slack_tolerance_m"):
            v = getattr(self, name)
            if v is None and name == "slack_tolerance_m":
                continue
            if not (_is_number(v) and v > 0.0):
                raise ValueError(f"TrackerConfig.{name}: expected a positive number, got {v!r}")
            object.__setattr__(self, name, float(v))
        nom = self.nominal_shoulder
        if nom is not None:
            try:
                xyz = tuple(nom)
            except TypeError:
                xyz = ()
            if len(xyz) != 3 or not all(_is_number(v) for v in xyz):
                raise ValueError(f"TrackerConfig.nominal_shoulder: expected three finite numbers (x, y, z) m "
                                 f"or None, got {nom!r}")
            object.__setattr__(self, "nominal_shoulder", tuple(float(v) for v in xyz))

    @classmethod
    def from_source(cls, info: SourceInfo, *, upper_arm_length_m: float | None = None,
                    sensor_to_elbow_m: float | None = None) -> "TrackerConfig":
        """The configuration for a session with the source ``info``.

        upper_arm_length_m, sensor_to_elbow_m: the therapist's measurements (m), None to take
        the device's ``params["upper_arm_length_m"]`` / ``params["imu_to_elbow_m"]``, else the
        defaults (0.30 m, 0.15 m). The lateral offset is the device's
        ``params["imu_lateral_offset_m"]`` (default 0); arm side and nominal shoulder are the
        device's."""
        l_a = measured_upper_arm_length(info, upper_arm_length_m)
        d_e = sensor_to_elbow_m if sensor_to_elbow_m is not None else info.params.get("imu_to_elbow_m")
        return cls(arm_side=info.arm_side,
                   upper_arm_length_m=DEFAULT_UPPER_ARM_LENGTH_M if l_a is None else l_a,
                   sensor_to_elbow_m=DEFAULT_SENSOR_TO_ELBOW_M if d_e is None else d_e,
                   sensor_lateral_m=info.params.get("imu_lateral_offset_m", 0.0),
                   nominal_shoulder=info.nominal_shoulder)


def _is_number(v) -> bool:
    """A finite real number (numpy scalars too), not a bool."""
    return not isinstance(v, bool) and isinstance(v, Real) and math.isfinite(v)
