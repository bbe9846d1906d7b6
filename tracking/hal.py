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

The protocols a source implements, all of them explicitly (callers call, never probe):
``SensorSource`` (``info``, iteration, ``close``); ``HasTruth`` (a sensor source that says
which simulation truth it carries, ``SourceTruth`` or None; every source of the project);
``LiveSource`` (live streams followed without blocking: ``poll``, ``ended``,
``end_reason``, ``health``, ``events``). Sources are composed at run time (faults injected, recorded as they pass), so
whether one is live is asked in one place, ``live_source``.
"""
from __future__ import annotations

import heapq
import time
from dataclasses import asdict, dataclass, field
from enum import StrEnum
from typing import Callable, Iterable, Iterator, Literal, Protocol, Union, runtime_checkable

import numpy as np

from tracking.device_ranges import check_metadata_value, check_position, check_rate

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
    (about x); see ``tracking.rope_geometry.direction_from_tilt``.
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


def stream_key(sample: Sample) -> str:
    """The name of the sample's stream among a source's streams: the sample's ``stream``
    field, and for camera frames ``<stream>_<camera_id>`` (one stream per camera)."""
    if isinstance(sample, CameraFrame):
        return f"{sample.stream}_{sample.camera_id}"
    return sample.stream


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
        # implausible metadata (a unit error, a typo) is refused naming the field and the
        # range (``tracking.device_ranges``), never believed
        for stream, rate in self.rates.items():
            check_rate("SourceInfo", stream, rate)
        for key, value in self.params.items():
            check_metadata_value("SourceInfo.params", key, value)
        if self.nominal_shoulder is not None:
            check_position("SourceInfo", "nominal_shoulder", self.nominal_shoulder)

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
        except ValueError as e:  # an implausible value: say which file or stream said it
            raise ValueError(f"{where}: {e}") from None


class StreamState(StrEnum):
    """Health of one stream of a live source (``LiveSource.health``)."""

    WAITING = "waiting"  # no sample yet
    OK = "ok"
    LOST = "lost"  # silent for longer than the stream's rate allows


@dataclass(frozen=True)
class DeviceIdentity:
    """Who sends one live stream, as the outlet's stream info says.

    name, source_id, hostname: the LSL stream info's; device_session: the ``desc/rehab``
    session id the device announces ("" when it has none); uid: the outlet's own id, new
    each time an outlet is created, so it tells one connection from the next but not one
    device from another (a device that restarts gets a new uid and is still the device).
    """

    name: str
    source_id: str
    hostname: str
    device_session: str
    uid: str

    def differences(self, other: "DeviceIdentity") -> tuple[str, ...]:
        """The identifying fields (all but ``uid``) in which ``other`` differs, as
        "field: pinned != seen" texts; empty when ``other`` is the same device."""
        pinned, seen = asdict(self), asdict(other)
        return tuple(f"{k}: {pinned[k]!r} != {seen[k]!r}"
                     for k in ("name", "source_id", "hostname", "device_session") if pinned[k] != seen[k])


@dataclass(frozen=True)
class StreamStatus:
    """A change of a live stream's health: t in s on the source's sample clock; stream: the
    stream key ("imu", "robot", "camera_r0", ...). identity: set when the stream
    (re)connected to an outlet (status OK after WAITING or LOST): the outlet that the
    stream's samples come from from ``t`` on, until the next event of that stream. The
    stream guard pins the first identity and refuses samples from any other
    (``tracking.stream_guard``)."""

    t: float
    stream: str
    status: StreamState
    identity: DeviceIdentity | None = None


class SourceTruth(Protocol):
    """What a consumer reads of a simulation's ground truth (``tracking.truth``: the cable
    robot's ``Truth``, a recording's ``OpticalTruthRecord``; the simulated exoskeleton's
    ``OpticalTruth``; the live patient's ``LiveTruth``): t (N,) s; shoulder (N, 3) m, the true shoulder (GH centre) in the
    robot frame at t; nominal_shoulder (3,) m, the true upright shoulder; cycles: the
    labelled motion cycles (``tracking.truth.cycles.Cycle``; empty for a dataset and for the
    live patient, whose laps the player makes)."""

    @property
    def t(self) -> np.ndarray: ...

    @property
    def shoulder(self) -> np.ndarray: ...

    @property
    def nominal_shoulder(self) -> np.ndarray: ...

    @property
    def cycles(self) -> list: ...


@runtime_checkable
class SensorSource(Protocol):
    """A source of time-ordered samples. Iterating yields every stream's samples merged
    in time order; ``close`` releases devices and files (idempotent)."""

    info: SourceInfo

    def __iter__(self) -> Iterator[Sample]: ...

    def close(self) -> None: ...


class HasTruth(SensorSource, Protocol):
    """A sensor source that says whether it carries a simulation's ground truth beside its
    samples (never in them): ``truth`` is it, or None (real sensors, a recording of them).
    Every source of this project is one; the game and the tools record the truth when
    there is one."""

    @property
    def truth(self) -> SourceTruth | None: ...


@runtime_checkable
class LiveSource(SensorSource, Protocol):
    """A source of live streams that is followed without blocking: ``poll`` returns the
    samples that may be released now (time order); ``ended`` once the session is over and
    every sample is out, ``end_reason`` why when it ended for a fault (the device lost
    longer than the maximum outage; None for a normal end); ``health`` the state of each stream key now; ``events`` every
    change of a stream's state so far. Clocks: ``now()`` the local clock's time now on the
    samples' clock (s; the stream guard refuses a sample stamped far from it,
    ``StreamGuard.use_clock``); so that the streams' raw time stamps can be recovered,
    ``origin`` the local clock (s) of the session's time 0 once known, ``clock_offsets``
    (local time s, stream key, offset s) of every time correction used
    (raw stamp = t + origin - offset)."""

    events: list[StreamStatus]
    clock_offsets: list[tuple[float, str, float]]

    @property
    def origin(self) -> float | None: ...

    def now(self) -> float: ...

    def poll(self) -> list[Sample]: ...

    @property
    def ended(self) -> bool: ...

    @property
    def end_reason(self) -> str | None: ...

    def health(self) -> dict[str, StreamState]: ...


def live_source(source: SensorSource) -> LiveSource | None:
    """``source`` as a LiveSource when it is one (live LSL streams, recorded or not as
    they pass), else None (a simulation, a recording, a source with faults injected: these
    are iterated). Sources are composed at run time (``--faults``, ``--record``), so this
    is the one place that asks."""
    return source if isinstance(source, LiveSource) else None


def polled_samples(source: LiveSource, interval_s: float, closed: Callable[[], bool]) -> Iterator[Sample]:
    """A live source iterated: the samples each ``poll`` releases, sleeping ``interval_s``
    between empty polls, until the source has ended or ``closed()`` (the source's own close)."""
    while not closed():
        out = source.poll()
        yield from out
        if not out:
            if source.ended:
                return
            time.sleep(interval_s)


def merge_in_time_order(*streams: Iterable[Sample]) -> Iterator[Sample]:
    """Merge per-stream iterables, each already in time order, into one time-ordered
    stream. Ties keep the order in which the streams were given (stable)."""
    return heapq.merge(*streams, key=lambda s: s.t)


class ListSource:
    """A source over samples held in memory (tests, short synthetic sessions); ``truth``
    the simulation's truth the samples came with, if any."""

    def __init__(self, info: SourceInfo, samples: Iterable[Sample], truth: SourceTruth | None = None):
        self.info = info
        self.truth = truth
        self._samples = sorted(samples, key=lambda s: s.t)

    def __iter__(self) -> Iterator[Sample]:
        return iter(self._samples)

    def close(self) -> None:
        pass
