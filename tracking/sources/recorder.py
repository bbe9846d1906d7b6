"""Recorder: writes any sensor source to a recording folder while it runs.

The format (``rehab-recording``, version 1) is documented in ``docs/recording-format.md``:

- ``header.json``: format name and version, creation time (UTC, ISO 8601), the source's
  ``SourceInfo.to_dict()``, and per stream its sample type, file(s), columns and units.
  It is rewritten atomically (temporary file + ``os.replace``) whenever a stream appears.
- one CSV per stream (``imu.csv``, ``robot.csv``, ``exo.csv``): a first line of column
  names, then one line per sample. Column ``seq`` numbers the samples of the whole
  recording in the order the source yielded them (the replay order); ``t`` is the sample
  time in s as the source gave it. Floats are written with ``repr`` (shortest string that
  reads back to the identical double); a value a sample does not carry (a robot without
  rope lengths) is an empty field.
- per camera ``camera_<id>.bin`` (frames appended: rgb (H, W, 3) uint8, then depth
  (H, W) float32 little-endian, metres) with an index ``camera_<id>.csv``
  (seq, t, offset, height, width); the index line is written after the frame's bytes.

Writes are streamed: files are flushed to the operating system at least every
``FLUSH_INTERVAL_S`` of sensor time (and of wall-clock time), and fsync'ed at most every
``FSYNC_INTERVAL_S`` of wall-clock time, so a process killed with SIGKILL loses at most
the last ``FLUSH_INTERVAL_S`` of samples (a torn last line, which the replay drops). A live
consumer calls ``tick()`` (``LiveTeeSource.poll`` does) so that the last samples before a
stream goes silent reach the OS too, not only when the next sample comes. The header is
replaced atomically (``tracking.io.atomic``: temporary file, fsync, ``os.replace``, fsync
of the folder): a crash leaves the old or the new header, never a half-written one.
"""
from __future__ import annotations

import datetime as _dt
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from tracking.hal import (CameraFrame, ExoSample, HasTruth, ImuSample, LiveSource, RobotSample, Sample, SensorSource,
                          SourceInfo, SourceTruth, StreamState, StreamStatus, live_source, stream_key)
from tracking.io.atomic import SHARED, write_json_atomic

FORMAT_NAME = "rehab-recording"
FORMAT_VERSION = 1
HEADER_FILE = "header.json"

FLUSH_INTERVAL_S = 0.5  # sensor (and wall-clock) seconds between flushes to the OS
FSYNC_INTERVAL_S = 1.0  # wall-clock seconds between fsyncs (power-loss safety)

IMU_COLUMNS = ("seq", "t", "gyr_x", "gyr_y", "gyr_z", "acc_x", "acc_y", "acc_z")
IMU_UNITS = ("1", "s", "rad/s", "rad/s", "rad/s", "m/s^2", "m/s^2", "m/s^2")

ROBOT_COLUMNS = ("seq", "t",
                 "wrist_x", "wrist_y", "wrist_z",
                 "proximal_x", "proximal_y", "proximal_z",
                 "elbow_x", "elbow_y", "elbow_z",
                 "rope_len_wrist", "rope_len_proximal",
                 "defl_wrist_az", "defl_wrist_el", "defl_proximal_az", "defl_proximal_el")
ROBOT_UNITS = ("1", "s") + ("m",) * 9 + ("m", "m") + ("rad",) * 4
# Optional groups: all fields empty when the sample carries None.
ROBOT_OPTIONAL = {"rope_length": ROBOT_COLUMNS[11:13], "deflection": ROBOT_COLUMNS[13:17]}

CAMERA_COLUMNS = ("seq", "t", "offset", "height", "width")
CAMERA_UNITS = ("1", "s", "byte", "px", "px")
CAMERA_LAYOUT = "rgb (height, width, 3) uint8 row-major, then depth (height, width) float32 little-endian, m"


class FlushSchedule:
    """When a streamed recording (CSV folder or XDF file) flushes: after
    ``FLUSH_INTERVAL_S`` of sensor time or of wall-clock time since the last flush, with an
    fsync at most every ``FSYNC_INTERVAL_S`` of wall-clock time. clock: the wall clock, s
    (injectable for tests)."""

    def __init__(self, clock: Callable[[], float]):
        self.clock = clock
        self.sensor_t = -math.inf  # sensor time of the last flush, s
        self.wall = self.fsync_wall = clock()  # wall clock of the last flush / fsync, s

    def due(self, max_t: float) -> tuple[bool, bool]:
        """(flush now, fsync too) with ``max_t`` s the latest sensor time written."""
        wall = self.clock()
        due = max_t - self.sensor_t >= FLUSH_INTERVAL_S or wall - self.wall >= FLUSH_INTERVAL_S
        return due, due and wall - self.fsync_wall >= FSYNC_INTERVAL_S

    def flushed(self, max_t: float, fsync: bool) -> None:
        """Note a flush (with an fsync when ``fsync``) up to the sensor time ``max_t`` s."""
        self.sensor_t = max_t
        self.wall = self.clock()
        if fsync:
            self.fsync_wall = self.wall


class ScheduledFlushes:
    """The flushing both streamed recorders share: ``FlushSchedule`` decides, ``flush``
    (each recorder's own) writes. A subclass sets ``_schedule``, ``_max_t`` (latest sensor
    time written, s) and ``_closed``."""

    _schedule: FlushSchedule
    _max_t: float
    _closed: bool

    def tick(self) -> None:
        """Flush what is due by the wall clock even when no sample comes (a live source
        that went silent): call it regularly, e.g. on every poll."""
        if not self._closed:
            self._maybe_flush()

    def _maybe_flush(self) -> None:
        due, fsync = self._schedule.due(self._max_t)
        if due:
            self.flush(fsync=fsync)

    def flush(self, fsync: bool = True) -> None:
        raise NotImplementedError


def exo_columns(info: SourceInfo, n_joints: int) -> tuple[str, ...]:
    """Columns of an exo stream: seq, t, then the joint names of ``info.exo_joints``
    (or j0, j1, ... when the source names none)."""
    names = tuple(info.exo_joints) if len(info.exo_joints) == n_joints else tuple(f"j{i}" for i in range(n_joints))
    return ("seq", "t") + names


def _vec(value, shape: tuple[int, ...], what: str) -> list[float]:
    a = np.asarray(value, dtype=np.float64)
    if a.shape != shape:
        raise ValueError(f"recorder: {what}: expected shape {shape}, got {a.shape}")
    return a.reshape(-1).tolist()


def _fmt(values: list) -> str:
    # repr(float) is the shortest text that reads back to the identical double.
    return ",".join("" if v is None else repr(v) for v in values)


@dataclass
class _StreamFile:
    key: str
    kind: str  # sample type name
    csv: object  # text file
    columns: tuple[str, ...]
    data: object = None  # binary file (cameras)
    offset: int = 0
    n_joints: int = 0
    stream: str = ""
    camera_id: str = ""


class Recorder(ScheduledFlushes):
    """Streams samples into a recording folder (created; must be empty or new).

    ``write(sample)`` appends one sample; ``close()`` flushes, fsyncs and closes
    (idempotent). Usable as a context manager.
    """

    def __init__(self, out_dir: str | os.PathLike, info: SourceInfo, clock: Callable[[], float] = time.monotonic):
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        if (self.out_dir / HEADER_FILE).exists():
            raise ValueError(f"recorder: {self.out_dir / HEADER_FILE} exists: refusing to overwrite a recording")
        self.info = info
        self._created = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="milliseconds")
        self._streams: dict[str, _StreamFile] = {}
        self._seq = 0
        self._max_t = -math.inf
        self._schedule = FlushSchedule(clock)
        self._closed = False
        self._write_header()

    # -- header ------------------------------------------------------------------------
    def _stream_entry(self, sf: _StreamFile) -> dict:
        entry: dict = {"type": sf.kind, "stream": sf.stream, "file": Path(sf.csv.name).name,
                       "columns": list(sf.columns)}
        if sf.kind == "ImuSample":
            entry["units"] = list(IMU_UNITS)
        elif sf.kind == "RobotSample":
            entry["units"] = list(ROBOT_UNITS)
        elif sf.kind == "ExoSample":
            entry["units"] = ["1", "s"] + ["rad or m (see the device)"] * sf.n_joints
        else:
            entry["units"] = list(CAMERA_UNITS)
            entry["camera_id"] = sf.camera_id
            entry["data_file"] = Path(sf.data.name).name
            entry["layout"] = CAMERA_LAYOUT
        return entry

    def _write_header(self) -> None:
        header = {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "created": self._created,
            "source": self.info.to_dict(),
            "streams": {key: self._stream_entry(sf) for key, sf in self._streams.items()},
        }
        write_json_atomic(self.out_dir / HEADER_FILE, header, mode=SHARED)

    def _open_stream(self, sample: Sample) -> _StreamFile:
        key = stream_key(sample)
        if not key or "/" in key or key.startswith("."):
            raise ValueError(f"recorder: stream name {key!r} is not usable as a file name")
        kind = type(sample).__name__
        if isinstance(sample, ImuSample):
            columns, n_joints = IMU_COLUMNS, 0
        elif isinstance(sample, RobotSample):
            columns, n_joints = ROBOT_COLUMNS, 0
        elif isinstance(sample, ExoSample):
            n_joints = int(np.asarray(sample.joints).size)
            columns = exo_columns(self.info, n_joints)
        elif isinstance(sample, CameraFrame):
            columns, n_joints = CAMERA_COLUMNS, 0
        else:
            raise ValueError(f"recorder: unknown sample type {kind}")
        csv = open(self.out_dir / f"{key}.csv", "w", encoding="utf-8", newline="\n")
        csv.write(",".join(columns) + "\n")
        data = open(self.out_dir / f"{key}.bin", "wb") if isinstance(sample, CameraFrame) else None
        sf = _StreamFile(key, kind, csv, columns, data, 0, n_joints, sample.stream,
                         sample.camera_id if isinstance(sample, CameraFrame) else "")
        self._streams[key] = sf
        csv.flush()
        self._write_header()
        return sf

    # -- writing -----------------------------------------------------------------------
    def write(self, sample: Sample) -> None:
        """Append one sample (any type of tracking.hal) to its stream's file."""
        if self._closed:
            raise ValueError(f"recorder: {self.out_dir} is closed")
        key = stream_key(sample)
        sf = self._streams.get(key)
        if sf is None:
            sf = self._open_stream(sample)
        elif sf.kind != type(sample).__name__:
            raise ValueError(f"recorder: stream {key!r} holds {sf.kind}, got a {type(sample).__name__}")
        t = float(sample.t)
        row: list = [self._seq, t]
        if isinstance(sample, ImuSample):
            row += _vec(sample.gyr, (3,), f"{key}.gyr") + _vec(sample.acc, (3,), f"{key}.acc")
        elif isinstance(sample, RobotSample):
            row += _vec(sample.wrist_cuff, (3,), f"{key}.wrist_cuff")
            row += _vec(sample.proximal_cuff, (3,), f"{key}.proximal_cuff")
            row += _vec(sample.elbow, (3,), f"{key}.elbow")
            row += [None] * 2 if sample.rope_length is None else _vec(sample.rope_length, (2,), f"{key}.rope_length")
            row += [None] * 4 if sample.deflection is None else _vec(sample.deflection, (2, 2), f"{key}.deflection")
        elif isinstance(sample, ExoSample):
            row += _vec(sample.joints, (sf.n_joints,), f"{key}.joints")
        else:
            self._write_frame(sf, sample, row)
        sf.csv.write(_fmt(row) + "\n")
        self._seq += 1
        if math.isfinite(t):
            self._max_t = max(self._max_t, t)
        self._maybe_flush()

    def _write_frame(self, sf: _StreamFile, frame: CameraFrame, row: list) -> None:
        rgb = np.asarray(frame.rgb)
        depth = np.asarray(frame.depth)
        if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
            raise ValueError(f"recorder: {sf.key}.rgb: expected (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
        if depth.shape != rgb.shape[:2]:
            raise ValueError(f"recorder: {sf.key}.depth: expected shape {rgb.shape[:2]}, got {depth.shape}")
        blob = np.ascontiguousarray(rgb).tobytes() + np.ascontiguousarray(depth, dtype="<f4").tobytes()
        sf.data.write(blob)
        row += [sf.offset, rgb.shape[0], rgb.shape[1]]
        sf.offset += len(blob)

    def flush(self, fsync: bool = True) -> None:
        """Hand every written byte to the OS (and to the disk when ``fsync``)."""
        for sf in self._streams.values():
            for f in (sf.data, sf.csv):  # frame bytes before their index lines
                if f is not None:
                    f.flush()
                    if fsync:
                        os.fsync(f.fileno())
        self._schedule.flushed(self._max_t, fsync)

    def close(self) -> None:
        if self._closed:
            return
        self.flush(fsync=True)
        for sf in self._streams.values():
            sf.csv.close()
            if sf.data is not None:
                sf.data.close()
        self._closed = True

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def open_recorder(out: str | os.PathLike, info: SourceInfo):
    """The recorder of ``out``: an XDF file when it ends in ``.xdf``
    (``tracking.sources.xdf_recorder.XdfRecorder``), else a recording folder."""
    if str(out).lower().endswith(".xdf"):
        from tracking.sources.xdf_recorder import XdfRecorder

        return XdfRecorder(out, info)
    return Recorder(out, info)


def record(source: SensorSource, out_dir: str | os.PathLike,
           truth_writer: Callable[[Path], None] | None = None,
           duration: float | None = None) -> dict:
    """Record ``source`` into ``out_dir`` until it ends (or ``duration`` s of sensor time
    past its first sample). ``truth_writer(out_dir)``, when given, is called first (a
    simulation knows its whole truth up front, so a killed recording keeps it).
    Returns a summary: ``samples`` per stream key, ``t_first`` and ``t_last`` of all
    samples, and ``spans``: per stream key its (first, last) finite sample time, s."""
    out = Path(out_dir)
    counts: dict[str, int] = {}
    spans: dict[str, list[float]] = {}
    t_first = t_last = None
    with open_recorder(out, source.info) as rec:
        if truth_writer is not None:
            truth_writer(out)
        for sample in source:
            if t_first is None:
                t_first = sample.t
            if duration is not None and sample.t - t_first > duration:
                break
            rec.write(sample)
            key = stream_key(sample)
            counts[key] = counts.get(key, 0) + 1
            t_last = sample.t
            if math.isfinite(sample.t):
                span = spans.setdefault(key, [sample.t, sample.t])
                span[0], span[1] = min(span[0], sample.t), max(span[1], sample.t)
    return {"out": str(out), "samples": counts, "t_first": t_first, "t_last": t_last,
            "spans": {k: (v[0], v[1]) for k, v in spans.items()}}


STOPPED_EARLY_S = 1.0  # s: a stream whose last sample is this much before the recording's last stopped early


def streams_stopped_early(spans: dict[str, tuple[float, float]], slack: float = STOPPED_EARLY_S) -> dict[str, float]:
    """Per stream key that stopped early, how many seconds before the recording's last sample
    (over all streams) its own last sample came: more than ``slack`` s. spans: ``record``'s."""
    if not spans:
        return {}
    end = max(last for _, last in spans.values())
    return {k: end - last for k, (_, last) in spans.items() if end - last > slack}


class TeeSource:
    """A source that yields the samples of ``source`` unchanged and records each one to
    ``out_dir`` (a folder or FILE.xdf, ``open_recorder``) as it passes (the game records its
    sessions through it); its ``info`` and ``truth`` are the wrapped source's.
    ``tee_source`` makes the live variant for a live source."""

    def __init__(self, source: HasTruth, out_dir: str | os.PathLike):
        self.source = source
        self.info = source.info
        self.recorder = open_recorder(out_dir, source.info)

    @property
    def truth(self) -> SourceTruth | None:
        return self.source.truth

    def __iter__(self) -> Iterator[Sample]:
        for sample in self.source:
            self.recorder.write(sample)
            yield sample

    def close(self) -> None:
        self.recorder.close()
        self.source.close()


class LiveTeeSource(TeeSource):
    """A ``TeeSource`` of a live source, itself live (``tracking.hal.LiveSource``): the
    polled samples are recorded, and each poll lets the recorder flush by the wall clock
    (``Recorder.tick``) while the streams are silent. Health, events and clocks are the
    wrapped source's; live streams carry no truth."""

    def __init__(self, source: LiveSource, out_dir: str | os.PathLike):
        super().__init__(source, out_dir)
        self.live = source

    @property
    def truth(self) -> None:
        return None

    @property
    def events(self) -> list[StreamStatus]:
        return self.live.events

    @property
    def clock_offsets(self) -> list[tuple[float, str, float]]:
        return self.live.clock_offsets

    @property
    def origin(self) -> float | None:
        return self.live.origin

    @property
    def ended(self) -> bool:
        return self.live.ended

    @property
    def end_reason(self) -> str | None:
        return self.live.end_reason

    def health(self) -> dict[str, StreamState]:
        return self.live.health()

    def now(self) -> float:
        return self.live.now()

    def poll(self) -> list[Sample]:
        samples = self.live.poll()
        for sample in samples:
            self.recorder.write(sample)
        self.recorder.tick()
        return samples


def tee_source(source: HasTruth, out_dir: str | os.PathLike) -> TeeSource:
    """``source`` recorded to ``out_dir`` as it is used: a ``LiveTeeSource`` when it is live."""
    live = live_source(source)
    return TeeSource(source, out_dir) if live is None else LiveTeeSource(live, out_dir)
