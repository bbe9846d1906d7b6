"""Recording a sensor source as an XDF file, with the streams of ``docs/lsl-streams.md``.

``XdfRecorder(path, info)`` has the recorder's interface (``write(sample)``, ``tick()``,
``flush()``, ``close()``): ``record --out F.xdf`` and ``play --record F.xdf`` use it in
place of the CSV folder (``tracking.sources.recorder.open_recorder``). Each hal stream
becomes one XDF stream with the header ``LslPublisher`` would declare for it
(``lsl_format.sample_header``: channel labels and units, ``desc/rehab`` with the device's
robot kind, arm side, nominal shoulder and params), plus the session's ``Markers``
stream (``session-start`` at the session's time 0, ``session-end`` at the end) and
events written with ``event(text, t)``.

Time stamps: the recorder's clock is the samples' clock (s since the session's time 0,
``clock_origin`` 0 on the device stream); every stream gets a ClockOffset of 0 at its
start and at the end, as LabRecorder measures offsets all along (readers that
synchronise clocks then have something to fit and say nothing).

Samples are buffered per stream and written as one Samples chunk every 0.5 s of sensor
(or wall-clock) time, with a Boundary chunk every 10 s: a killed recording reads back
(pyxdf skips a cut-off last chunk) up to its last half second; only the stream footers
are missing.
"""
from __future__ import annotations

import datetime as _dt
import math
import os
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from tracking.hal import CameraFrame, Sample, SourceInfo, stream_key
from tracking.sources import lsl_format as F
from tracking.sources.recorder import FlushSchedule, ScheduledFlushes
from tracking.sources.xdf_writer import XdfWriter, footer_xml, header_xml

BOUNDARY_INTERVAL_S = 10.0


@dataclass
class _Out:
    stream_id: int
    header: F.StreamHeader
    t: list = field(default_factory=list)
    rows: list = field(default_factory=list)
    first: float = math.nan
    last: float = math.nan
    count: int = 0
    kind: str = ""  # the hal sample type of the stream


def _row(sample: Sample) -> np.ndarray:
    return F.sample_rows([sample])[0]


class XdfRecorder(ScheduledFlushes):
    """Streams samples into a new XDF file ``path`` (an existing file is refused).

    session: the id of the recorded device set (stream names ``<session>-<key>``),
    default a new ``rehab-xxxxxxxx``."""

    def __init__(self, path: str | os.PathLike, info: SourceInfo, session: str | None = None,
                 clock: Callable[[], float] = time.monotonic):
        self.path = Path(path)
        self.info = info
        self.session = session or f"rehab-{uuid.uuid4().hex[:8]}"
        if self.path.exists():
            raise ValueError(f"XDF recorder: {self.path} exists: refusing to overwrite a recording")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = XdfWriter(self.path, _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"))
        self._streams: dict[str, _Out] = {}
        self._max_t = self._boundary_t = -math.inf
        self._schedule = FlushSchedule(clock)
        self._closed = False
        self._events = self._declare("events", F.events_header(self.session))
        self.event(F.EVENT_START, 0.0)

    def _declare(self, key: str, header: F.StreamHeader, kind: str = "") -> _Out:
        out = _Out(len(self._streams) + 1, header, kind=kind)
        self._writer.stream_header(out.stream_id, header_xml(header))
        self._writer.clock_offset(out.stream_id, 0.0, 0.0)
        self._streams[key] = out
        return out

    def write(self, sample: Sample) -> None:
        """Append one sample (any type of tracking.hal) to its stream."""
        if self._closed:
            raise ValueError(f"XDF recorder: {self.path} is closed")
        key = stream_key(sample)
        out = self._streams.get(key)
        if out is None:
            out = self._declare(key, F.sample_header(self.info, sample, self.session, clock_origin=0.0),
                                type(sample).__name__)
        elif out.kind != type(sample).__name__:
            raise ValueError(f"XDF recorder: stream {key!r} holds {out.kind}, got a {type(sample).__name__}")
        if isinstance(sample, CameraFrame) and out.header.channel_count != 2 * np.asarray(sample.rgb)[..., 0].size:
            raise ValueError(f"XDF recorder: camera {sample.camera_id}: frame size changed")
        self._append(out, float(sample.t), _row(sample))
        self._maybe_flush()

    def event(self, text: str, t: float) -> None:
        """A marker on the session's Markers stream at time t (s, samples' clock)."""
        self._append(self._events, float(t), [text])

    def _append(self, out: _Out, t: float, row) -> None:
        out.t.append(t)
        out.rows.append(row)
        if math.isfinite(t):
            self._max_t = max(self._max_t, t)

    def _write_chunk(self, out: _Out) -> None:
        if not out.t:
            return
        t = np.asarray(out.t, dtype=float)
        self._writer.samples(out.stream_id, out.header.channel_format, t,
                             out.rows if out.header.channel_format == "string" else np.asarray(out.rows))
        finite = t[np.isfinite(t)]
        if finite.size:
            out.first = finite[0] if math.isnan(out.first) else out.first
            out.last = finite[-1]
        out.count += len(t)
        out.t, out.rows = [], []

    def flush(self, fsync: bool = True) -> None:
        """Write every buffered sample as chunks and hand them to the OS (and the disk)."""
        for out in self._streams.values():
            self._write_chunk(out)
        if self._max_t - self._boundary_t >= BOUNDARY_INTERVAL_S:
            self._writer.boundary()
            self._boundary_t = self._max_t
        self._writer.flush(fsync)
        self._schedule.flushed(self._max_t, fsync)

    def close(self) -> None:
        """session-end, the last chunks, every stream's footer; idempotent."""
        if self._closed:
            return
        self.event(F.EVENT_END, self._max_t if math.isfinite(self._max_t) else 0.0)
        for out in self._streams.values():
            self._write_chunk(out)
        self._writer.boundary()
        end = max(self._max_t, 1.0) if math.isfinite(self._max_t) else 1.0
        for out in self._streams.values():
            self._writer.clock_offset(out.stream_id, end, 0.0)
            self._writer.stream_footer(out.stream_id, footer_xml(out.first, out.last, out.count,
                                                                 [(0.0, 0.0), (end, 0.0)]))
        self._writer.close()
        self._closed = True

    def __enter__(self) -> "XdfRecorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
