"""The outlets a device (or the emulator, ``python main.py publish``) publishes its
streams through: ``LslPublisher`` declares one LSL stream per sample stream with the
header of ``tracking.sources.lsl_format`` (``sample_header``) and pushes samples;
``publish_realtime`` paces (true time, sample) pairs in real time through it.

Format: ``tracking.sources.lsl_format`` and ``docs/lsl-streams.md``.
"""
from __future__ import annotations

import math
import time
import uuid
from typing import Iterable, Iterator

import numpy as np

from tracking.hal import CameraFrame, Sample, SensorSource, SourceInfo, stream_key
from tracking.sources import lsl_format as F
from tracking.sources.lsl_lib import load_pylsl

START_MARKER_REPEAT_S = 1.0  # the emulator repeats its session-start marker this often


def stream_info(pylsl, header: F.StreamHeader):
    """The pylsl StreamInfo of a stream header (channels, ``desc/rehab``, params)."""
    formats = {"double64": pylsl.cf_double64, "float32": pylsl.cf_float32, "int32": pylsl.cf_int32,
               "string": pylsl.cf_string}
    sinfo = pylsl.StreamInfo(header.name, header.lsl_type, header.channel_count, header.nominal_srate,
                             formats[header.channel_format], header.source_id)
    if header.labels:
        chans = sinfo.desc().append_child("channels")
        for label, unit, kind in zip(header.labels, header.units, header.kinds):
            ch = chans.append_child("channel")
            ch.append_child_value("label", label)
            ch.append_child_value("unit", unit)
            ch.append_child_value("type", kind)
    rehab = sinfo.desc().append_child("rehab")
    for k, v in header.rehab.items():
        rehab.append_child_value(k, v)
    if header.lsl_type in F.DEVICE_TYPES:
        params = rehab.append_child("params")
        for k, v in header.params.items():  # names need not be XML names: name/value pairs
            param = params.append_child("param")
            param.append_child_value("name", k)
            param.append_child_value("value", v)
    return sinfo


class LslPublisher:
    """LSL outlets for the streams of a source. ``declare(sample)`` creates the outlet of
    the sample's stream (``push`` does it on first use); ``push(sample, timestamp)``
    sends one sample with an LSL time stamp (sender's ``local_clock()`` domain).

    session: the id shared by the streams (names ``<session>-<stream>``, source ids
    ``<session>/<stream>``). clock_origin: the local_clock() of the session's time 0,
    published on the device stream so receivers reproduce the sample times.
    source_prefix / device_session: the source ids' prefix and the ``rehab/session`` the
    streams announce, when not the session's (another device under the same stream
    names: ``python main.py publish --device-session``)."""

    def __init__(self, info: SourceInfo, session: str | None = None, clock_origin: float | None = None,
                 max_buffered_s: int = 30, source_prefix: str | None = None, device_session: str | None = None):
        self.pylsl = load_pylsl()
        self.info = info
        self.session = session or f"rehab-{uuid.uuid4().hex[:8]}"
        self.source_prefix, self.device_session = source_prefix, device_session
        self.clock_origin = clock_origin
        self.max_buffered_s = max_buffered_s
        self._outlets: dict[str, tuple[object, tuple[int, int]]] = {}  # key -> (outlet, camera frame size)
        self._events = self.pylsl.StreamOutlet(stream_info(
            self.pylsl, F.events_header(self.session, source_prefix, device_session)))

    def declare(self, sample: Sample) -> None:
        key = stream_key(sample)
        if key in self._outlets:
            return
        header = F.sample_header(self.info, sample, self.session, self.clock_origin, self.source_prefix,
                                 self.device_session)
        shape = tuple(np.asarray(sample.rgb).shape[:2]) if isinstance(sample, CameraFrame) else (0, 0)
        max_buf = 5 if isinstance(sample, CameraFrame) else self.max_buffered_s
        self._outlets[key] = (self.pylsl.StreamOutlet(stream_info(self.pylsl, header), 0, max_buf), shape)

    def push(self, sample: Sample, timestamp: float) -> None:
        key = stream_key(sample)
        if key not in self._outlets:
            self.declare(sample)
        outlet, shape = self._outlets[key]
        if isinstance(sample, CameraFrame) and tuple(np.asarray(sample.rgb).shape[:2]) != shape:
            raise ValueError(f"LSL publisher: camera {sample.camera_id}: frame size changed from {shape} "
                             f"to {np.asarray(sample.rgb).shape[:2]}")
        outlet.push_chunk(F.sample_rows([sample]), float(timestamp))

    def push_event(self, text: str, timestamp: float = 0.0) -> None:
        self._events.push_sample([text], timestamp)

    def mark_start(self, t0: float) -> None:
        """Say that the session's time 0 is local_clock() = t0: a "session-start" marker
        time-stamped t0 (repeat it now and then for receivers that join late)."""
        self.clock_origin = t0
        self.push_event(F.EVENT_START, t0)

    def wait_for_consumers(self, timeout: float) -> bool:
        """Wait until every declared outlet (and the markers outlet) has a consumer, or
        timeout s."""
        deadline = time.monotonic() + timeout
        for outlet in [o for o, _ in self._outlets.values()] + [self._events]:
            if not outlet.wait_for_consumers(max(0.0, deadline - time.monotonic())):
                return False
        return True

    def vanish(self) -> None:
        """Drop every outlet without the session-end marker: what a device that dies (or
        is switched off) does to its receivers (they see the streams lost, not ended)."""
        self._outlets.clear()
        self._events = None

    def close(self) -> None:
        if self._events is None:
            return
        self.push_event(F.EVENT_END)
        time.sleep(0.05)  # let the marker leave before the outlets vanish
        self._outlets.clear()
        self._events = None


def timed_samples(source: SensorSource) -> Iterator[tuple[float, Sample]]:
    """(true time, sample) pairs of a source whose sample times are the times to send
    them. (``FaultySource.timed()`` gives the pairs of a source with faulty times.)"""
    return ((s.t, s) for s in source)


def publish_realtime(timed: Iterable[tuple[float, Sample]], publisher: LslPublisher, t0: float, stop=None,
                     lookahead: int = 256) -> dict:
    """Push (true time, sample) pairs (``timed_samples``, ``FaultySource.timed``) through
    ``publisher`` in real time: the sample of true time t leaves at local_clock() = t0 + t
    with LSL time stamp t0 + sample.t.

    A producer thread reads the pairs ahead (up to ``lookahead``), so a source that
    computes in bursts (the simulator) does not delay the pushes. ``stop``: a
    threading.Event that ends publishing early. Returns counts and the worst lateness
    of a push, s."""
    import queue
    import threading

    pylsl = publisher.pylsl
    q: queue.Queue = queue.Queue(maxsize=lookahead)
    done = object()
    errors: list[BaseException] = []

    def produce():
        try:
            for item in timed:
                while True:
                    try:
                        q.put(item, timeout=0.1)
                        break
                    except queue.Full:
                        if stop is not None and stop.is_set():
                            return
                if stop is not None and stop.is_set():
                    return
        except BaseException as e:  # re-raised in the publishing thread
            errors.append(e)
        finally:
            q.put(done)

    thread = threading.Thread(target=produce, name="lsl-producer", daemon=True)
    thread.start()
    pushed, worst_late = 0, 0.0
    t_pace = -math.inf
    publisher.mark_start(t0)
    marked = pylsl.local_clock()
    while True:
        if pylsl.local_clock() - marked > START_MARKER_REPEAT_S:
            publisher.mark_start(t0)
            marked = pylsl.local_clock()
        item = q.get()
        if item is done or (stop is not None and stop.is_set()):
            break
        t_true, sample = item
        t_pace = max(t_pace, t_true)
        delay = t0 + t_pace - pylsl.local_clock()
        if delay > 0:
            time.sleep(delay)
        else:
            worst_late = max(worst_late, -delay)
        stamp = t0 + sample.t if math.isfinite(sample.t) else pylsl.local_clock()
        publisher.push(sample, stamp)
        pushed += 1
    if errors:
        raise errors[0]
    return {"pushed": pushed, "worst_late_s": worst_late}
