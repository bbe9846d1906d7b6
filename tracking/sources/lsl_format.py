"""The Lab Streaming Layer stream format of the game (``rehab-lsl``, version 1).

One LSL stream per sample stream of ``tracking.hal``; documented in ``docs/lsl-streams.md``.
A device driver that publishes these streams works with the game.

| hal sample   | LSL type      | format  | channels                                   | units          |
|--------------|---------------|---------|--------------------------------------------|----------------|
| ImuSample    | ``IMU``       | double  | gyr_x gyr_y gyr_z acc_x acc_y acc_z         | rad/s, m/s^2   |
| RobotSample  | ``EndEffector``| double | wrist xyz, proximal xyz, elbow xyz, 2 rope lengths, 4 deflections | m, m, rad |
| ExoSample    | ``Exoskeleton``| double | one per joint, labelled with the joint name | rad or m       |
| CameraFrame  | ``RGBD``      | int32   | H*W packed 0xRRGGBB, then H*W depth in um  | -, um          |
| (events)     | ``Markers``   | string  | "session-start", "session-end"             | -              |

Every stream's ``desc()`` holds ``channels/channel`` (label, unit, type) for the numeric
streams and a ``rehab`` element with the format name and version, the session id, the hal
stream name and, on the device stream (EndEffector or Exoskeleton), the robot kind, arm
side, nominal shoulder, device parameters and optionally the clock origin (the sender's
``local_clock()`` at the session's time 0).

Pure conversions between samples and LSL rows live here, vectorised over chunks.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tracking.hal import ARM_SIDES, ROBOT_KINDS, CameraFrame, ExoSample, ImuSample, RobotSample, Sample, SourceInfo

FORMAT_NAME = "rehab-lsl"
FORMAT_VERSION = 1

TYPE_IMU = "IMU"
TYPE_ROBOT = "EndEffector"
TYPE_EXO = "Exoskeleton"
TYPE_CAMERA = "RGBD"
TYPE_EVENTS = "Markers"
DATA_TYPES = (TYPE_IMU, TYPE_ROBOT, TYPE_EXO, TYPE_CAMERA)
DEVICE_TYPES = {TYPE_ROBOT: "end-effector", TYPE_EXO: "exoskeleton"}  # stream type -> robot kind
SAMPLE_CLASS = {TYPE_IMU: ImuSample, TYPE_ROBOT: RobotSample, TYPE_EXO: ExoSample, TYPE_CAMERA: CameraFrame}

EVENT_START = "session-start"
EVENT_END = "session-end"

IMU_LABELS = ("gyr_x", "gyr_y", "gyr_z", "acc_x", "acc_y", "acc_z")
IMU_UNITS = ("rad/s",) * 3 + ("m/s^2",) * 3
IMU_KINDS = ("AngularVelocity",) * 3 + ("Acceleration",) * 3

ROBOT_LABELS = ("wrist_x", "wrist_y", "wrist_z", "proximal_x", "proximal_y", "proximal_z",
                "elbow_x", "elbow_y", "elbow_z", "rope_len_wrist", "rope_len_proximal",
                "defl_wrist_az", "defl_wrist_el", "defl_proximal_az", "defl_proximal_el")
ROBOT_UNITS = ("m",) * 11 + ("rad",) * 4
ROBOT_KINDS_CH = ("Position",) * 9 + ("Length",) * 2 + ("Angle",) * 4

DEPTH_UNIT_M = 1e-6  # depth channels are integer micrometres; 0 = no reading
CAMERA_LAYOUT = "height*width packed rgb (r<<16|g<<8|b), row-major; then height*width depth in micrometres"

# Lost-stream detection: silent for this long (and at least LOST_PERIODS sample periods).
LOST_AFTER_S = 0.25
LOST_PERIODS = 3.0


@dataclass(frozen=True)
class StreamSpec:
    """What one LSL stream must look like. ``labels``/``units`` are None for camera
    streams (their layout is given by width and height instead)."""

    lsl_type: str
    labels: tuple[str, ...] | None
    units: tuple[str, ...] | None
    channel_count: int


def imu_spec() -> StreamSpec:
    return StreamSpec(TYPE_IMU, IMU_LABELS, IMU_UNITS, 6)


def robot_spec() -> StreamSpec:
    return StreamSpec(TYPE_ROBOT, ROBOT_LABELS, ROBOT_UNITS, 15)


def exo_spec(joints: tuple[str, ...]) -> StreamSpec:
    return StreamSpec(TYPE_EXO, tuple(joints), ("rad",) * len(joints), len(joints))


def camera_spec(height: int, width: int) -> StreamSpec:
    return StreamSpec(TYPE_CAMERA, None, None, 2 * height * width)


# -- sample <-> row conversions (pure) ------------------------------------------------

def imu_rows(samples: list[ImuSample]) -> np.ndarray:
    """(N, 6) float64 rows gyr, acc."""
    return np.array([np.concatenate([s.gyr, s.acc]) for s in samples], dtype=np.float64).reshape(-1, 6)


def robot_rows(samples: list[RobotSample]) -> np.ndarray:
    """(N, 15) float64 rows; rope lengths / deflections NaN when the sample has none."""
    nan2, nan4 = np.full(2, np.nan), np.full(4, np.nan)
    return np.array([np.concatenate([
        s.wrist_cuff, s.proximal_cuff, s.elbow,
        nan2 if s.rope_length is None else np.asarray(s.rope_length, float).reshape(2),
        nan4 if s.deflection is None else np.asarray(s.deflection, float).reshape(4)]) for s in samples],
        dtype=np.float64).reshape(-1, 15)


def exo_rows(samples: list[ExoSample]) -> np.ndarray:
    return np.array([np.asarray(s.joints, float) for s in samples], dtype=np.float64)


def camera_row(frame: CameraFrame) -> np.ndarray:
    """(2*H*W,) int32: packed rgb then depth in micrometres (non-finite or negative -> 0)."""
    rgb = np.asarray(frame.rgb, dtype=np.int32)
    packed = (rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2]
    depth = np.asarray(frame.depth, dtype=np.float64)
    um = np.where(np.isfinite(depth) & (depth > 0), np.round(depth / DEPTH_UNIT_M), 0.0)
    um = np.minimum(um, np.iinfo(np.int32).max)
    return np.concatenate([packed.reshape(-1), um.astype(np.int32).reshape(-1)])


def rows_to_samples(lsl_type: str, stream: str, t: np.ndarray, rows: np.ndarray,
                    camera_id: str = "", shape: tuple[int, int] = (0, 0)) -> list[Sample]:
    """Samples of hal from an (N, C) chunk with times t (N,), s."""
    t = np.asarray(t, dtype=np.float64).tolist()
    if lsl_type == TYPE_IMU:
        rows = np.asarray(rows, dtype=np.float64)
        return [ImuSample(t[i], rows[i, :3].copy(), rows[i, 3:6].copy(), stream=stream) for i in range(len(t))]
    if lsl_type == TYPE_ROBOT:
        rows = np.asarray(rows, dtype=np.float64)
        out = []
        for i in range(len(t)):
            r = rows[i]
            rope = None if np.isnan(r[9:11]).all() else r[9:11].copy()
            defl = None if np.isnan(r[11:15]).all() else r[11:15].reshape(2, 2).copy()
            out.append(RobotSample(t[i], r[0:3].copy(), r[3:6].copy(), r[6:9].copy(), rope, defl, stream=stream))
        return out
    if lsl_type == TYPE_EXO:
        rows = np.asarray(rows, dtype=np.float64)
        return [ExoSample(t[i], rows[i].copy(), stream=stream) for i in range(len(t))]
    if lsl_type == TYPE_CAMERA:
        h, w = shape
        rows = np.asarray(rows, dtype=np.int32).reshape(len(t), 2, h, w)
        packed = rows[:, 0]
        rgb = np.stack([(packed >> 16) & 255, (packed >> 8) & 255, packed & 255], axis=-1).astype(np.uint8)
        depth = (rows[:, 1] * DEPTH_UNIT_M).astype(np.float32)
        return [CameraFrame(t[i], camera_id, rgb[i], depth[i], stream=stream) for i in range(len(t))]
    raise ValueError(f"LSL stream type {lsl_type!r}: expected one of {DATA_TYPES}")


# -- metadata -------------------------------------------------------------------------

def device_metadata(info: SourceInfo) -> dict[str, str]:
    """The ``rehab`` fields a device stream carries (all strings, as LSL stores them)."""
    md = {"robot_kind": info.robot_kind, "arm_side": info.arm_side}
    if info.nominal_shoulder is not None:
        md["nominal_shoulder"] = " ".join(repr(float(v)) for v in info.nominal_shoulder)
    if info.cameras:
        md["cameras"] = " ".join(info.cameras)
    return md


def parse_device_metadata(md: dict[str, str], params: dict[str, str], where: str) -> dict:
    """Check and convert the device stream's ``rehab`` fields. Raises ValueError saying
    what was expected."""
    kind = md.get("robot_kind", "")
    if kind not in ROBOT_KINDS:
        raise ValueError(f"{where}: rehab/robot_kind: expected one of {ROBOT_KINDS}, got {kind!r}")
    side = md.get("arm_side", "")
    if side not in ARM_SIDES:
        raise ValueError(f"{where}: rehab/arm_side: expected one of {ARM_SIDES}, got {side!r}")
    shoulder = None
    if md.get("nominal_shoulder"):
        try:
            shoulder = tuple(float(v) for v in md["nominal_shoulder"].split())
        except ValueError:
            shoulder = ()
        if len(shoulder) != 3 or not all(math.isfinite(v) for v in shoulder):
            raise ValueError(f"{where}: rehab/nominal_shoulder: expected 'x y z' in metres, "
                             f"got {md['nominal_shoulder']!r}")
    out_params = {}
    for k, v in params.items():
        try:
            out_params[k] = float(v)
        except ValueError:
            raise ValueError(f"{where}: rehab/params/param {k!r}: expected a number, got {v!r}") from None
    origin = None
    if md.get("clock_origin"):
        try:
            origin = float(md["clock_origin"])
        except ValueError:
            raise ValueError(f"{where}: rehab/clock_origin: expected a number (s), got {md['clock_origin']!r}") from None
    return {"robot_kind": kind, "arm_side": side, "nominal_shoulder": shoulder, "params": out_params,
            "cameras": tuple(md.get("cameras", "").split()), "clock_origin": origin}


def check_channels(spec: StreamSpec, count: int, labels: list[str], units: list[str], where: str) -> None:
    """Refuse a stream whose channels are not those of ``spec``."""
    if count != spec.channel_count:
        raise ValueError(f"{where}: expected {spec.channel_count} channels, got {count}")
    if spec.labels is None:
        return
    if tuple(labels) != spec.labels:
        raise ValueError(f"{where}: channel labels: expected {list(spec.labels)}, got {labels}")
    if spec.lsl_type != TYPE_EXO and tuple(units) != spec.units:
        raise ValueError(f"{where}: channel units: expected {list(spec.units)}, got {units}")


def lost_after(rate: float) -> float:
    """Silence (s) after which a stream of nominal rate (Hz) counts as lost."""
    return max(LOST_AFTER_S, LOST_PERIODS / rate) if rate > 0 else LOST_AFTER_S
