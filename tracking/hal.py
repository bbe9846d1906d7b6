"""Hardware-abstraction interface: the sample types every sensor source yields.

Everything above this seam (trackers, the game, the recorder) reads sensors only through
these types, so a simulated patient, a recorded file and a live LSL stream are
interchangeable.

Conventions (see ``DESIGN.md``):

- Robot frame R: right-handed, y forward (away from the patient), z up; metres.
- Times ``t`` are seconds on the source's clock, strictly the time of measurement.
- IMU readings are in the sensor frame: gyroscope in rad/s, accelerometer as specific
  force in m/s^2 (gravity included, i.e. about +9.81 on the up axis at rest).
- Depth images are metric (metres), 0 or NaN where the sensor has no reading.

A source yields samples of all its streams merged in time order (``merge_in_time_order``).
"""
from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field
from typing import Iterable, Iterator, Literal, Protocol, Union, runtime_checkable

import numpy as np

RobotKind = Literal["end-effector", "exoskeleton"]
ArmSide = Literal["right", "left"]

ROBOT_KINDS: tuple[str, ...] = ("end-effector", "exoskeleton")
ARM_SIDES: tuple[str, ...] = ("right", "left")


@dataclass(frozen=True, slots=True)
class ImuSample:
    """One reading of the upper-arm IMU.

    t: s. gyr: angular rate, rad/s, sensor frame, shape (3,).
    acc: specific force, m/s^2, sensor frame, gravity included, shape (3,).
    """

    t: float
    gyr: np.ndarray
    acc: np.ndarray
    stream: str = "imu"


@dataclass(frozen=True, slots=True)
class RobotSample:
    """One reading of an end-effector (cable) robot, all positions in the robot frame, m.

    wrist_cuff, proximal_cuff: rope end points at the wrist and the proximal forearm cuff.
    elbow: elbow position extrapolated from the cuffs (Eq. 13 of Passon et al. 2020).
    rope_length: (2,) m, wrist rope then proximal rope, as the drives measure them.
    deflection: (2, 2) rad, per rope the two deflection angles at the outlet as the spherical
    shells measure them: the rope's tilt from straight down, sideways (about y) then forwards
    (about x); see ``tracking.sim.cable_robot.direction_from_tilt``.
    """

    t: float
    wrist_cuff: np.ndarray
    proximal_cuff: np.ndarray
    elbow: np.ndarray
    rope_length: np.ndarray | None = None
    deflection: np.ndarray | None = None
    stream: str = "robot"


@dataclass(frozen=True, slots=True)
class ExoSample:
    """One reading of the exoskeleton encoders: joint values in rad (revolute) or m
    (prismatic), in the order of ``SourceInfo.exo_joints``."""

    t: float
    joints: np.ndarray
    stream: str = "exo"


@dataclass(frozen=True, slots=True)
class CameraFrame:
    """One RGB-D frame. rgb: (H, W, 3) uint8; depth: (H, W) float32, metres along the
    optical axis, 0 where there is no reading. camera_id names the camera ("r0", "r1")."""

    t: float
    camera_id: str
    rgb: np.ndarray
    depth: np.ndarray
    stream: str = "camera"


Sample = Union[ImuSample, RobotSample, ExoSample, CameraFrame]
SAMPLE_TYPES = (ImuSample, RobotSample, ExoSample, CameraFrame)


@dataclass(frozen=True)
class SourceInfo:
    """What a source is: its robot kind, the arm it is strapped to, its streams and rates.

    rates: nominal sample rate per stream name, Hz (e.g. {"imu": 100.0, "robot": 25.0}).
    exo_joints: joint names of ExoSample.joints (exoskeleton sources only).
    cameras: camera ids (exoskeleton sources only).
    params: further numeric parameters a device reports about itself (e.g. the
    cuff-to-elbow distance ``cuff_to_elbow_m`` a robot uses for Eq. 13). Never ground truth.
    nominal_shoulder: (x, y, z) m, robot frame: the shoulder position measured at
    calibration (the therapist holds a rope end on the acromion, section 4.1 of Passon et
    al. 2020), or None when the source has none and the game's calibration must set it.
    """

    robot_kind: str
    arm_side: str
    rates: dict[str, float]
    name: str = ""
    exo_joints: tuple[str, ...] = ()
    cameras: tuple[str, ...] = ()
    params: dict[str, float] = field(default_factory=dict)
    nominal_shoulder: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if self.robot_kind not in ROBOT_KINDS:
            raise ValueError(f"SourceInfo.robot_kind: expected one of {ROBOT_KINDS}, got {self.robot_kind!r}")
        if self.arm_side not in ARM_SIDES:
            raise ValueError(f"SourceInfo.arm_side: expected one of {ARM_SIDES}, got {self.arm_side!r}")
        for stream, rate in self.rates.items():
            if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
                raise ValueError(f"SourceInfo.rates[{stream!r}]: expected a positive rate in Hz, got {rate!r}")

    def to_dict(self) -> dict:
        return {
            "robot_kind": self.robot_kind,
            "arm_side": self.arm_side,
            "rates": dict(self.rates),
            "name": self.name,
            "exo_joints": list(self.exo_joints),
            "cameras": list(self.cameras),
            "params": dict(self.params),
            "nominal_shoulder": None if self.nominal_shoulder is None else list(self.nominal_shoulder),
        }

    @classmethod
    def from_dict(cls, d: dict, where: str = "SourceInfo") -> "SourceInfo":
        try:
            return cls(
                robot_kind=d["robot_kind"],
                arm_side=d["arm_side"],
                rates={str(k): float(v) for k, v in d["rates"].items()},
                name=str(d.get("name", "")),
                exo_joints=tuple(d.get("exo_joints", ())),
                cameras=tuple(d.get("cameras", ())),
                params={str(k): float(v) for k, v in d.get("params", {}).items()},
                nominal_shoulder=None if d.get("nominal_shoulder") is None
                else tuple(float(v) for v in d["nominal_shoulder"]),
            )
        except KeyError as e:
            raise ValueError(f"{where}: missing field {e.args[0]!r}") from None
        except (TypeError, AttributeError) as e:
            raise ValueError(f"{where}: malformed source info ({e})") from None


@runtime_checkable
class SensorSource(Protocol):
    """A source of time-ordered samples. Iterating yields every stream's samples merged
    in time order; ``close`` releases devices and files (idempotent)."""

    info: SourceInfo

    def __iter__(self) -> Iterator[Sample]: ...

    def close(self) -> None: ...


def merge_in_time_order(*streams: Iterable[Sample]) -> Iterator[Sample]:
    """Merge per-stream iterables, each already in time order, into one time-ordered
    stream. Ties keep the order in which the streams were given (stable)."""
    return heapq.merge(*streams, key=lambda s: s.t)


class ListSource:
    """A source over samples held in memory (tests, short synthetic sessions)."""

    def __init__(self, info: SourceInfo, samples: Iterable[Sample]):
        self.info = info
        self._samples = sorted(samples, key=lambda s: s.t)

    def __iter__(self) -> Iterator[Sample]:
        return iter(self._samples)

    def close(self) -> None:
        pass
