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

Pure conversions between samples and LSL rows live here, vectorised over chunks, and
the streams' descriptions: ``sample_header`` (what a publisher declares and the XDF
recorder writes) and ``check_streams`` (the one check of a device set, for live LSL
streams and XDF files alike), both on ``StreamHeader``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from tracking.hal import (ARM_SIDES, ROBOT_KINDS, CameraFrame, ExoSample, ImuSample, RobotSample, Sample, SourceInfo,
                          stream_key)

FORMAT_NAME = "rehab-lsl"
FORMAT_VERSION = 1

TYPE_IMU = "IMU"
TYPE_ROBOT = "EndEffector"
TYPE_EXO = "Exoskeleton"
TYPE_CAMERA = "RGBD"
TYPE_EVENTS = "Markers"
DATA_TYPES = (TYPE_IMU, TYPE_ROBOT, TYPE_EXO, TYPE_CAMERA)
DEVICE_TYPES = {TYPE_ROBOT: "end-effector", TYPE_EXO: "exoskeleton"}  # stream type -> robot kind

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


# -- stream headers: what a stream says about itself, for LSL and XDF alike -------------

@dataclass(frozen=True)
class StreamHeader:
    """One stream's description as a live LSL stream and an XDF file's StreamHeader
    chunk hold it (both are LSL's ``<info>`` XML).

    nominal_srate: Hz (0: irregular). channel_format: LSL's name (``double64``,
    ``float32``, ``int32``, ``string``). rehab: the text fields of ``desc/rehab``; params:
    ``desc/rehab/params/param`` name -> value; labels / units / kinds: ``desc/channels``
    (empty for cameras and markers)."""

    name: str
    lsl_type: str
    channel_count: int
    nominal_srate: float
    channel_format: str
    source_id: str
    rehab: dict[str, str]
    params: dict[str, str] = field(default_factory=dict)
    labels: tuple[str, ...] = ()
    units: tuple[str, ...] = ()
    kinds: tuple[str, ...] = ()

    @property
    def session(self) -> str:
        """The session id: ``rehab/session``, else the source id's part before ``/``."""
        sid = self.source_id
        return self.rehab.get("session") or (sid.split("/", 1)[0] if "/" in sid else "")


@dataclass(frozen=True)
class StreamPlan:
    """How to read one checked data stream: its hal stream key and name, LSL type, rate
    (Hz), camera id and frame shape (cameras)."""

    key: str
    stream: str
    lsl_type: str
    rate: float
    camera_id: str = ""
    shape: tuple[int, int] = (0, 0)


def sample_rate(info: SourceInfo, sample: Sample) -> float:
    """The nominal rate (Hz) of the sample's stream from ``info.rates`` (a camera by its
    key, id or stream name; 30 Hz when none is given)."""
    if isinstance(sample, CameraFrame):
        for key in (f"{sample.stream}_{sample.camera_id}", sample.camera_id, sample.stream):
            if key in info.rates:
                return float(info.rates[key])
        return 30.0
    if sample.stream not in info.rates:
        raise ValueError(f"stream {sample.stream!r} has no rate in SourceInfo.rates {info.rates}")
    return float(info.rates[sample.stream])


def rehab_fields(session: str, stream: str) -> dict[str, str]:
    return {"format": FORMAT_NAME, "version": str(FORMAT_VERSION), "session": session, "stream": stream}


def events_header(session: str, source_prefix: str | None = None, device_session: str | None = None) -> StreamHeader:
    """The session-events stream of a device set (``session-start`` / ``session-end``);
    source_prefix, device_session as for ``sample_header``."""
    return StreamHeader(f"{session}-events", TYPE_EVENTS, 1, 0.0, "string", f"{source_prefix or session}/events",
                        rehab_fields(device_session or session, "events"))


def sample_header(info: SourceInfo, sample: Sample, session: str, clock_origin: float | None = None,
                  source_prefix: str | None = None, device_session: str | None = None) -> StreamHeader:
    """The header of the stream that carries ``sample`` (first sample of its stream) for
    a device set ``session``: what ``LslPublisher`` declares and ``XdfRecorder`` writes.
    Names ``<session>-<stream>``, source ids ``<source_prefix>/<stream>`` and
    ``rehab/session`` ``device_session`` (both default: ``session``): a device keeps all
    three across restarts, which is how a receiver knows it again (``DeviceIdentity``)."""
    key = stream_key(sample)
    kind = KIND_OF_SAMPLE[type(sample)]
    spec, kinds, extra = kind.send(info, sample)
    rehab = {**rehab_fields(device_session or session, sample.stream), **extra}
    params: dict[str, str] = {}
    if spec.lsl_type in DEVICE_TYPES:
        rehab.update(device_metadata(info))
        if clock_origin is not None:
            rehab["clock_origin"] = repr(float(clock_origin))
        params = {str(k): repr(float(v)) for k, v in info.params.items()}
    return StreamHeader(f"{session}-{key}", spec.lsl_type, spec.channel_count, sample_rate(info, sample),
                        kind.formats[0], f"{source_prefix or session}/{key}", rehab, params, spec.labels or (), spec.units or (), kinds)


def check_format(rehab: dict[str, str], where: str) -> None:
    """Refuse a stream that is not of this format (``rehab/format``) or of a newer version."""
    if rehab.get("format") != FORMAT_NAME:
        raise ValueError(f"{where}: rehab/format: expected {FORMAT_NAME!r}, got {rehab.get('format')!r}")
    try:
        version = int(rehab.get("version", ""))
    except ValueError:
        version = -1
    if not 1 <= version <= FORMAT_VERSION:
        raise ValueError(f"{where}: rehab/version: expected 1..{FORMAT_VERSION}, got {rehab.get('version')!r}")


def check_streams(device: StreamHeader, others: list[StreamHeader], robot_kind: str | None = None,
                  arm_side: str | None = None, where_kind: str = "LSL stream"
                  ) -> tuple[SourceInfo, list[StreamPlan], float | None]:
    """Check a device stream and the data streams beside it against the format (and an
    expected robot kind / arm side); the one check of live LSL streams and of XDF files.

    Returns the SourceInfo, one StreamPlan per stream (the device's first, then
    ``others`` in order) and the device's ``clock_origin`` (s on its clock, or None).
    Raises ValueError naming the stream (``where_kind`` and its name) and what was
    expected."""
    where = f"{where_kind} {device.name!r}"
    check_format(device.rehab, where)
    dev = parse_device_metadata(device.rehab, device.params, where)
    if DEVICE_TYPES[device.lsl_type] != dev["robot_kind"]:
        raise ValueError(f"{where}: rehab/robot_kind: a stream of type {device.lsl_type!r} must say "
                         f"{DEVICE_TYPES[device.lsl_type]!r}, got {dev['robot_kind']!r}")
    if robot_kind is not None and dev["robot_kind"] != robot_kind:
        raise ValueError(f"{where}: robot kind: expected {robot_kind!r}, got {dev['robot_kind']!r}")
    if arm_side is not None and dev["arm_side"] != arm_side:
        raise ValueError(f"{where}: arm side: expected {arm_side!r}, got {dev['arm_side']!r}")
    rates: dict[str, float] = {}
    exo_joints: tuple[str, ...] = ()
    cameras: list[str] = []
    plans: list[StreamPlan] = []
    for h in [device] + list(others):
        w = f"{where_kind} {h.name!r}"
        check_format(h.rehab, w)
        for k in ("robot_kind", "arm_side"):
            if k in h.rehab and h.rehab[k] != dev[k]:
                raise ValueError(f"{w}: rehab/{k}: expected {dev[k]!r} (as device {device.name!r}), "
                                 f"got {h.rehab[k]!r}")
        rate = h.nominal_srate
        if not rate > 0:
            raise ValueError(f"{w}: nominal rate: expected a regular rate > 0 Hz, got {rate}")
        if h.lsl_type not in STREAM_KINDS:
            raise ValueError(f"{w}: stream type {h.lsl_type!r}: expected one of {DATA_TYPES}")
        kind = STREAM_KINDS[h.lsl_type]
        if h.channel_format not in kind.formats:
            raise ValueError(f"{w}: channel format: expected {' or '.join(kind.formats)}, got {h.channel_format!r}")
        stream = h.rehab.get("stream") or kind.stream
        spec, camera_id, shape = kind.receive(h, w)
        if h.lsl_type == TYPE_EXO:
            exo_joints = tuple(h.labels)
        if camera_id:
            cameras.append(camera_id)
        check_channels(spec, h.channel_count, list(h.labels), list(h.units), w)
        key = f"{stream}_{camera_id}" if camera_id else stream
        if rates.setdefault(stream, rate) != rate:
            rates[key] = rate  # a camera at another rate than its siblings
        plans.append(StreamPlan(key, stream, h.lsl_type, rate, camera_id, shape))
    if dev["cameras"] and sorted(dev["cameras"]) != sorted(cameras):
        raise ValueError(f"{where}: rehab/cameras: the device has cameras {list(dev['cameras'])}, "
                         f"found streams for {cameras}")
    try:
        info = SourceInfo(dev["robot_kind"], dev["arm_side"], rates, name=device.name, exo_joints=exo_joints,
                          cameras=tuple(dev["cameras"]) or tuple(sorted(cameras)), params=dev["params"],
                          nominal_shoulder=dev["nominal_shoulder"])
    except ValueError as e:  # implausible device metadata (tracking.device_ranges): name the stream
        raise ValueError(f"{where}: {e}") from None
    return info, plans, dev["clock_origin"]


# -- what differs per stream type: one small function each -----------------------------

Layout = tuple[StreamSpec, tuple[str, ...], dict[str, str]]  # spec, channel kinds, extra rehab fields
Received = tuple[StreamSpec, str, tuple[int, int]]  # spec, camera id, frame shape (H, W)


def _imu_send(info: SourceInfo, sample: ImuSample) -> Layout:
    return imu_spec(), IMU_KINDS, {}


def _robot_send(info: SourceInfo, sample: RobotSample) -> Layout:
    return robot_spec(), ROBOT_KINDS_CH, {}


def _exo_send(info: SourceInfo, sample: ExoSample) -> Layout:
    joints = info.exo_joints or tuple(f"j{i}" for i in range(np.asarray(sample.joints).size))
    return exo_spec(tuple(joints)), ("JointPosition",) * len(joints), {}


def _camera_send(info: SourceInfo, frame: CameraFrame) -> Layout:
    h, w = np.asarray(frame.rgb).shape[:2]
    return camera_spec(h, w), (), {"camera_id": frame.camera_id, "height": str(h), "width": str(w),
                                   "depth_unit_m": repr(DEPTH_UNIT_M), "layout": CAMERA_LAYOUT}


def _imu_receive(h: StreamHeader, where: str) -> Received:
    return imu_spec(), "", (0, 0)


def _robot_receive(h: StreamHeader, where: str) -> Received:
    return robot_spec(), "", (0, 0)


def _exo_receive(h: StreamHeader, where: str) -> Received:
    return exo_spec(tuple(h.labels)), "", (0, 0)  # one channel per joint, named by its label


def _camera_receive(h: StreamHeader, where: str) -> Received:
    camera_id = h.rehab.get("camera_id", "")
    try:
        shape = (int(h.rehab["height"]), int(h.rehab["width"]))
        unit = float(h.rehab.get("depth_unit_m", DEPTH_UNIT_M))
    except (KeyError, ValueError):
        raise ValueError(f"{where}: rehab/height, rehab/width: expected the frame size in pixels") from None
    if not camera_id:
        raise ValueError(f"{where}: rehab/camera_id: expected the camera's id")
    if unit != DEPTH_UNIT_M:
        raise ValueError(f"{where}: rehab/depth_unit_m: expected {DEPTH_UNIT_M}, got {unit}")
    return camera_spec(*shape), camera_id, shape


def _camera_rows(frames: list[CameraFrame]) -> np.ndarray:
    return np.stack([camera_row(f) for f in frames])


@dataclass(frozen=True)
class StreamKind:
    """One LSL stream type of the format: its hal sample type; the hal stream name when
    ``rehab/stream`` gives none; the channel formats allowed (the first is the one sent);
    ``rows``: (N, C) rows of samples; ``send``: the layout of the stream a first sample
    opens; ``receive``: the layout a header describes, refused with ``where`` in the
    message when it is not the format's."""

    lsl_type: str
    sample_class: type
    stream: str
    formats: tuple[str, ...]
    rows: Callable[[list], np.ndarray]
    send: Callable[[SourceInfo, Sample], Layout]
    receive: Callable[[StreamHeader, str], Received]


STREAM_KINDS = {k.lsl_type: k for k in (
    StreamKind(TYPE_IMU, ImuSample, "imu", ("double64", "float32"), imu_rows, _imu_send, _imu_receive),
    StreamKind(TYPE_ROBOT, RobotSample, "robot", ("double64", "float32"), robot_rows, _robot_send, _robot_receive),
    StreamKind(TYPE_EXO, ExoSample, "exo", ("double64", "float32"), exo_rows, _exo_send, _exo_receive),
    StreamKind(TYPE_CAMERA, CameraFrame, "camera", ("int32",), _camera_rows, _camera_send, _camera_receive),
)}
KIND_OF_SAMPLE = {k.sample_class: k for k in STREAM_KINDS.values()}


def sample_rows(samples: list[Sample]) -> np.ndarray:
    """(N, C) rows of samples of one stream, as its LSL stream (or XDF file) carries them."""
    return KIND_OF_SAMPLE[type(samples[0])].rows(samples)


def lost_after(rate: float) -> float:
    """Silence (s) after which a stream of nominal rate (Hz) counts as lost."""
    return max(LOST_AFTER_S, LOST_PERIODS / rate) if rate > 0 else LOST_AFTER_S
