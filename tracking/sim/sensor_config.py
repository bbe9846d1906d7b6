"""Sensor-model parameters: the upper-arm IMU and the cable robot, with their faults.

Every magnitude used by the simulated sensors is defined here, once, with its default, its
unit and where the default comes from (issue 2; Passon et al. 2020, "Inertial-Robotic
Motion Tracking in End-Effector-Based Rehabilitation Robots", sections 2-4). Every
evaluation reads these defaults, so a figure is always "with the default faults" unless a
``--sensor-file`` says otherwise.

Each fault is its own small table with an ``enabled`` switch, so tests can run with any
subset of faults (``SensorConfig.ideal()`` switches all of them off).

Units in the file are the units named in the field (``_m``, ``_deg``, ``_dps`` = deg/s,
``_hz``, ``_s``); code converts to SI radians where it uses them.

A TOML file (``load_sensor_config``) may set any subset of fields::

    seed = 3                      # sensor randomness (default: the session seed)
    [imu]
    imu_to_elbow_m = 0.12
    [imu.gyro_bias]
    enabled = false
    [robot.oscillation]
    amplitude_m = 0.02
"""
from __future__ import annotations

import zlib
from dataclasses import dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from tracking.io.toml import (check_flag, check_known, check_number, check_table, check_vector, field_error,
                              read_toml)
from tracking.device_ranges import MAX_RATE_HZ, PARAM_RANGES
from tracking.rope_geometry import DEFAULT_OUTLET_PROXIMAL_M, DEFAULT_OUTLET_WRIST_M


def _f(default, doc: str, lo: float | None = 0.0, hi: float | None = None, lo_open: bool = False):
    """A documented numeric field with bounds (checked by ``validate``)."""
    return field(default=default, metadata={"doc": doc, "lo": lo, "hi": hi, "lo_open": lo_open})


def _switch(doc: str = "fault switched on"):
    return field(default=True, metadata={"doc": doc})


# ----------------------------------------------------------------------------- IMU


@dataclass(frozen=True)
class GyroBiasConfig:
    """Constant per-axis gyroscope bias. Each axis draws a magnitude uniformly in
    [min_dps, max_dps] and a random sign. Default 0.1-0.76 deg/s: the bias magnitudes the
    paper measured a posteriori on its MTx IMU (section 4.3, average 0.34 deg/s)."""

    enabled: bool = _switch()
    min_dps: float = _f(0.1, "smallest per-axis bias magnitude, deg/s")
    max_dps: float = _f(0.76, "largest per-axis bias magnitude, deg/s")


@dataclass(frozen=True)
class GyroNoiseConfig:
    """Gaussian white noise on each gyroscope axis, independent per sample.
    Default 0.005 rad/s standard deviation per sample (issue 2)."""

    enabled: bool = _switch()
    std_rad_s: float = _f(0.005, "standard deviation per axis and sample, rad/s")


@dataclass(frozen=True)
class AccNoiseConfig:
    """Gaussian white noise on each accelerometer axis, independent per sample.
    Default 0.05 m/s^2 standard deviation per sample (issue 2)."""

    enabled: bool = _switch()
    std_m_s2: float = _f(0.05, "standard deviation per axis and sample, m/s^2")


@dataclass(frozen=True)
class SoftTissueConfig:
    """Soft-tissue motion of the sensor against the humerus: a small smooth rotation and
    translation of the sensor in the segment frame, each axis a sum of two sinusoids with
    frequencies drawn in [f_min_hz, f_max_hz], scaled by an envelope that follows the
    arm's angular speed (0 at rest, 1 from ``full_speed_rad_s`` up, smoothed over
    ``smoothing_s``). Bounds: rotation angle <= max_rot_deg, translation <= max_trans_m
    (Euclidean norms). Default up to 2 deg and 3 mm at 1-3 Hz while the arm moves (issue 2)."""

    enabled: bool = _switch()
    max_rot_deg: float = _f(2.0, "largest soft-tissue rotation of the sensor, deg")
    max_trans_m: float = _f(0.003, "largest soft-tissue translation of the sensor, m")
    f_min_hz: float = _f(1.0, "lowest soft-tissue frequency, Hz", lo_open=True)
    f_max_hz: float = _f(3.0, "highest soft-tissue frequency, Hz", lo_open=True)
    full_speed_rad_s: float = _f(1.0, "arm angular speed at which the full amplitude is reached, rad/s", lo_open=True)
    smoothing_s: float = _f(0.3, "time constant of the envelope smoothing, s", lo_open=True)


@dataclass(frozen=True)
class MisalignmentConfig:
    """Constant mounting misalignment between sensor axes and segment axes: a rotation about
    a random axis by an angle drawn uniformly in [0, max_deg]. Default up to 2 deg (issue 2)."""

    enabled: bool = _switch()
    max_deg: float = _f(2.0, "largest mounting misalignment angle, deg")


@dataclass(frozen=True)
class ImuConfig:
    """The upper-arm IMU (gyroscope + accelerometer, no magnetometer) and its placement.

    Placement: on the lateral aspect of the upper arm (paper section 4.2: "approximately
    midway along the longitudinal axis"): the sensor origin lies ``imu_to_elbow_m`` from the
    elbow along the humerus axis x_A and ``lateral_offset_m`` (the arm's radius) lateral of
    it. Sensor axes are nominally the segment axes A (x along the humerus towards the elbow),
    up to the misalignment fault. Default distance 0.15 m (paper section 4.3.3).

    ``diff_step_s``: the ideal readings are central differences of the true pose with this
    step. The patient's motion is only C2 where minimum-jerk strokes join (the corners), so
    the accelerometer's truncation error there is about h |jump of the jerk| / 6; 0.25 ms
    keeps it below 2e-4 m/s^2 (1 ms gave 1.7e-3), with rounding errors still near 1e-8.
    """

    rate_hz: float = _f(100.0, "sample rate, Hz (paper: 100 Hz)", lo_open=True, hi=MAX_RATE_HZ)
    imu_to_elbow_m: float = _f(0.15, "sensor-to-elbow distance along the humerus, m (paper: 15 cm)",
                               hi=PARAM_RANGES["imu_to_elbow_m"][1])
    lateral_offset_m: float = _f(0.04, "sensor origin lateral of the humerus axis (arm radius), m",
                                 hi=PARAM_RANGES["imu_lateral_offset_m"][1])
    diff_step_s: float = _f(2.5e-4, "time step of the central differences that derive the ideal readings, s",
                            lo_open=True, hi=0.01)
    gyro_bias: GyroBiasConfig = field(default_factory=GyroBiasConfig)
    gyro_noise: GyroNoiseConfig = field(default_factory=GyroNoiseConfig)
    acc_noise: AccNoiseConfig = field(default_factory=AccNoiseConfig)
    soft_tissue: SoftTissueConfig = field(default_factory=SoftTissueConfig)
    misalignment: MisalignmentConfig = field(default_factory=MisalignmentConfig)


# ----------------------------------------------------------------------------- robot


@dataclass(frozen=True)
class RopeNoiseConfig:
    """White measurement noise of the drives (rope length) and of the spherical shells at
    the outlets (the two deflection angles), independent per sample and rope. The defaults
    give a cuff position error of about 5 mm RMS (3-D) at the default rope lengths of
    0.7-0.9 m (issue 2: cuff position noise 5 mm): sqrt(2^2 + 2 (0.85 m * 0.0038 rad)^2) mm."""

    enabled: bool = _switch()
    length_std_m: float = _f(0.002, "rope-length noise, standard deviation, m")
    deflection_std_deg: float = _f(0.22, "deflection-angle noise per angle, standard deviation, deg")


@dataclass(frozen=True)
class RopeOscillationConfig:
    """Rope oscillation after sudden changes of direction (paper section 4.1: the ropes are
    not always taut, especially when the direction of motion changes suddenly). Each peak
    of the hand's jerk magnitude |d^3 p/dt^3| above ``trigger_jerk_m_s3`` while the hand is
    nearly still (speed below ``trigger_max_speed_m_s``), at least ``min_interval_s`` apart
    (the corners of the rectangle, where one minimum-jerk stroke ends and the next begins
    in a new direction; the rectangle level's corners reach 5-13 m/s^3), starts, on each rope, a
    decaying lateral swing of the rope end
    ``c exp(-(t - t0)/decay_s) sin(2 pi f (t - t0))`` perpendicular to the rope, f drawn in
    freq_hz * [0.9, 1.1] and c such that the first swing peaks at A, drawn in
    amplitude_m * [0.7, 1.3]. Default about 1 cm at about 2 Hz (issue 2), decaying within
    about a second."""

    enabled: bool = _switch()
    amplitude_m: float = _f(0.01, "peak swing of the rope end, m")
    freq_hz: float = _f(2.0, "swing frequency, Hz", lo_open=True)
    decay_s: float = _f(0.5, "decay time constant, s", lo_open=True)
    trigger_jerk_m_s3: float = _f(4.0, "hand jerk peak that triggers a swing, m/s^3")
    trigger_max_speed_m_s: float = _f(0.1, "hand speed below which a jerk peak is a turn, m/s")
    min_interval_s: float = _f(0.5, "shortest time between two triggers, s", lo_open=True)


@dataclass(frozen=True)
class RopeSlackConfig:
    """Occasional slack bursts: a rope is briefly not taut, so the drive pays out more rope
    than the straight distance to the cuff. Modelled as a smooth raised-cosine excess of
    the measured rope length (peak ``amplitude_m``, length ``duration_s``) on one rope,
    at Poisson times with ``rate_per_min``. The paper tensioned the ropes at 6 N to keep
    them taut, so the default is rare: 0.5 bursts per minute of 2 cm for 0.5 s."""

    enabled: bool = _switch()
    rate_per_min: float = _f(0.5, "mean number of slack bursts per minute")
    amplitude_m: float = _f(0.02, "peak excess rope length, m")
    duration_s: float = _f(0.5, "duration of one burst, s", lo_open=True)


@dataclass(frozen=True)
class RobotConfig:
    """The cable robot (like Diego): two ropes from fixed outlets above the workspace to a
    wrist cuff and a proximal forearm cuff. Both rope attachment points lie on the forearm
    axis (elbow to wrist centre): the proximal one ``cuff_to_elbow_m`` (l_p of Eq. 13) from
    the elbow, the wrist one ``wrist_cuff_to_wrist_m`` before the wrist centre.

    Outlets are given relative to the nominal shoulder for a right arm (x right, y forward,
    z up, m); for a left arm x is mirrored. Defaults: the wrist-rope outlet 0.70 m above the
    shoulder over the middle of the table workspace, the proximal-rope outlet 0.70 m above
    the shoulder, lateral and slightly forward, over the elbow's workspace.
    """

    rate_hz: float = _f(25.0, "sample rate of lengths, angles, cuff and elbow positions, Hz (paper: 25 Hz)",
                        lo_open=True, hi=MAX_RATE_HZ)
    cuff_to_elbow_m: float = _f(0.07, "l_p of Eq. 13: proximal rope attachment to elbow centre, m", lo_open=True,
                                hi=PARAM_RANGES["cuff_to_elbow_m"][1])
    wrist_cuff_to_wrist_m: float = _f(0.03, "wrist rope attachment before the wrist centre, m", hi=0.15)
    outlet_wrist_m: tuple[float, float, float] = field(
        default=DEFAULT_OUTLET_WRIST_M, metadata={"doc": "wrist-rope outlet relative to the nominal shoulder (right arm), m"})
    outlet_proximal_m: tuple[float, float, float] = field(
        default=DEFAULT_OUTLET_PROXIMAL_M, metadata={"doc": "proximal-rope outlet relative to the nominal shoulder (right arm), m"})
    noise: RopeNoiseConfig = field(default_factory=RopeNoiseConfig)
    oscillation: RopeOscillationConfig = field(default_factory=RopeOscillationConfig)
    slack: RopeSlackConfig = field(default_factory=RopeSlackConfig)


@dataclass(frozen=True)
class CalibrationConfig:
    """What the set-up measures about the patient, with its errors.

    Nominal shoulder: the therapist holds a rope end onto the shoulder joint (paper
    section 4.1); the robot reports that point with Gaussian error of
    ``nominal_shoulder_noise_m`` RMS (3-D). Upper-arm length l_A of Eq. 12: measured by the
    therapist with a tape ("measured manually", section 4.3.3) between skin landmarks
    (acromion to lateral epicondyle), not between the joint centres: a Gaussian error of
    ``upper_arm_length_sd_m`` (default 1 cm, drawn once per session, limited to 3 sd) plus
    a fixed ``upper_arm_length_error_m`` (default 0; for sensitivity studies). IMU placement:
    the set-up reports ``ImuConfig.imu_to_elbow_m + imu_to_elbow_error_m`` and
    ``ImuConfig.lateral_offset_m + imu_lateral_offset_error_m`` (default 0: as placed), so a
    sensor file can express an IMU strapped elsewhere than configured."""

    enabled: bool = _switch("calibration errors switched on")
    nominal_shoulder_noise_m: float = _f(0.005, "RMS 3-D error of the calibrated nominal shoulder, m")
    upper_arm_length_sd_m: float = _f(0.01, "standard deviation of the tape-measured upper-arm length, m")
    upper_arm_length_error_m: float = _f(0.0, "fixed error of the reported upper-arm length, m", lo=None)
    imu_to_elbow_error_m: float = _f(0.0, "configured minus true sensor-to-elbow distance, m", lo=None)
    imu_lateral_offset_error_m: float = _f(0.0, "configured minus true lateral offset of the sensor, m", lo=None)


@dataclass(frozen=True)
class SensorConfig:
    """All sensor-model parameters of one simulated session.

    seed: the sensors' own random seed; None means the session seed
    (``SimulatedSource(seed=...)``). Every fault draws from its own child stream of the
    seed, so switching one fault off leaves the others' realisations unchanged.
    """

    imu: ImuConfig = field(default_factory=ImuConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    calibration: CalibrationConfig = field(default_factory=CalibrationConfig)
    seed: int | None = field(default=None, metadata={"doc": "sensor random seed (default: session seed)"})

    @classmethod
    def ideal(cls) -> "SensorConfig":
        """Every fault switched off: the readings are the exact ones of the true motion."""
        return set_faults(cls(), False)

    def validate(self, where: str = "sensor config") -> "SensorConfig":
        """Check every field's type and bounds; raise ValueError naming ``where`` and the field."""
        _validate(self, where, "")
        im, rb = self.imu, self.robot
        if im.gyro_bias.min_dps > im.gyro_bias.max_dps:
            raise ValueError(f"{where}: field 'imu.gyro_bias.min_dps': expected at most max_dps "
                             f"({im.gyro_bias.max_dps}), got {im.gyro_bias.min_dps!r}")
        if im.soft_tissue.f_min_hz > im.soft_tissue.f_max_hz:
            raise ValueError(f"{where}: field 'imu.soft_tissue.f_min_hz': expected at most f_max_hz "
                             f"({im.soft_tissue.f_max_hz}), got {im.soft_tissue.f_min_hz!r}")
        if rb.oscillation.enabled and rb.oscillation.freq_hz * 1.1 >= rb.rate_hz / 2:
            raise ValueError(f"{where}: field 'robot.oscillation.freq_hz': expected below {rb.rate_hz / 2 / 1.1:g} Hz "
                             f"(1.1 times it must stay below the robot's Nyquist frequency {rb.rate_hz / 2:g} Hz), "
                             f"got {rb.oscillation.freq_hz!r}")
        return self


def set_faults(cfg: Any, enabled: bool) -> Any:
    """A copy of any (nested) config with every ``enabled`` switch set to ``enabled``."""
    changes = {}
    for f in fields(cfg):
        v = getattr(cfg, f.name)
        if f.name == "enabled":
            changes[f.name] = enabled
        elif is_dataclass(v):
            changes[f.name] = set_faults(v, enabled)
    return replace(cfg, **changes)


def _validate(obj: Any, where: str, prefix: str) -> None:
    for f in fields(obj):
        name = prefix + f.name
        v = getattr(obj, f.name)
        if is_dataclass(v):
            _validate(v, where, name + ".")
        elif f.name == "enabled":
            check_flag(where, name, v)
        elif f.name == "seed":  # a TOML integer (3.0 is refused: the seed is no measurement)
            if v is not None and not (isinstance(v, int) and not isinstance(v, bool) and v >= 0):
                raise field_error(where, name, "a non-negative integer", v)
        elif isinstance(f.default, tuple):
            check_vector(where, name, v, 3, what="[x, y, z]")
        else:
            md = f.metadata
            check_number(where, name, v, md.get("lo"), md.get("hi"), lo_open=md.get("lo_open", False))


def config_from_dict(data: dict, base: Any = None, where: str = "sensor config", prefix: str = "") -> Any:
    """Overlay a (nested) dict onto a config dataclass (default: ``SensorConfig()``).
    Unknown keys, wrong types and out-of-range values raise ValueError naming the field."""
    if base is None:
        base = SensorConfig()
    check_table(where, prefix.rstrip(".") or "top level", data)
    by_name = {f.name: f for f in fields(base)}
    check_known(where, data, by_name, prefix)
    changes = {}
    for key, value in data.items():
        name = prefix + key
        current = getattr(base, key)
        if is_dataclass(current):
            changes[key] = config_from_dict(value, current, where, name + ".")
        elif isinstance(by_name[key].default, tuple):
            changes[key] = check_vector(where, name, value, 3, what="[x, y, z]")
        elif isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool):
            changes[key] = float(value)
        else:
            changes[key] = value
    out = replace(base, **changes)
    if prefix == "":
        out.validate(where)
    return out


def load_sensor_config(path: str | Path | None) -> SensorConfig:
    """Read a sensor TOML file (every field optional) over the defaults; None -> defaults.

    Raises FileNotFoundError for a missing file and ValueError naming the file and field
    for malformed TOML, unknown fields, wrong types or out-of-range values."""
    if path is None:
        return SensorConfig()
    return config_from_dict(read_toml(path, "sensor"), SensorConfig(), where=f"sensor file {path}")


def describe_fields(cfg: Any = None, prefix: str = "") -> list[tuple[str, Any, str]]:
    """(dotted name, default value, doc) of every field, for documentation and --help."""
    if cfg is None:
        cfg = SensorConfig()
    rows = []
    for f in fields(cfg):
        v = getattr(cfg, f.name)
        if is_dataclass(v):
            rows.extend(describe_fields(v, prefix + f.name + "."))
        else:
            rows.append((prefix + f.name, v, f.metadata.get("doc", "")))
    return rows


def fault_rng(seed: int, name: str) -> np.random.Generator:
    """The random stream of one named fault ("imu.gyro_bias", ...) for a seed: independent
    of every other fault's stream, so switching one fault leaves the others unchanged."""
    return np.random.default_rng(np.random.SeedSequence(entropy=int(seed), spawn_key=(zlib.crc32(name.encode()),)))


def default_toml_text() -> str:
    """The text of ``assets/sensors/default.toml``: every field with its default and doc."""
    def fmt(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, tuple):
            return "[" + ", ".join(repr(float(x)) for x in v) + "]"
        return repr(v)

    out = ["# Default sensor models of the simulated session (issue 2; Passon et al. 2020).",
           "# Every field is optional in a --sensor-file; this file lists them all with their defaults.",
           "# Documentation: docs/sensors.md; definitions: tracking/sim/sensor_config.py.",
           "",
           "# seed = 0                           # sensor random seed; default: the session seed (--seed)"]
    table = None
    for name, value, doc in describe_fields():
        if name == "seed":
            continue
        tbl, key = name.rsplit(".", 1)
        if tbl != table:
            out += ["", f"[{tbl}]"]
            table = tbl
        out.append(f"{key} = {fmt(value)}".ljust(37) + f" # {doc}")
    return "\n".join(out) + "\n"
