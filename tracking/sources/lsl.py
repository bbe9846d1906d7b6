"""Live Lab Streaming Layer streams: the game's source (``LslSource``) and the outlets a
device (or the emulator) publishes through (``LslPublisher``).

Stream format: ``tracking.sources.lsl_format`` and ``docs/lsl-streams.md``.

``LslSource`` finds the streams (by type, optionally narrowed by a name or source-id
prefix), checks their metadata against the format (and against an expected robot kind or
arm side) and refuses a mismatch saying what was expected; maps every stream's time
stamps into one clock with LSL's time correction; merges the streams into time order,
waiting a bounded time (``max_wait``) for a slower stream; and marks a stream lost when
it has been silent for ``lsl_format.lost_after(rate)`` (0.25 s for the usual rates),
recovering by itself when the stream comes back. A stream still waiting for its first
sample stays "waiting" (it is lost only when none came ``FIRST_SAMPLE_WAIT_S`` after the
session's first sample).

Clocks: ``clock_offsets`` lists every time correction used (local time, stream, offset)
and ``origin`` the local_clock() of time 0, so the raw time stamps can be recovered
(the game keeps both in session.json, ``clock``).

Stream health, for trackers and the game: ``health()`` -> {stream key: "waiting" | "ok"
| "lost"}, and ``events``: the list of ``StreamStatus(t, stream, status)`` transitions,
t on the samples' clock. Sample times are seconds since the session's time 0: the device
stream's ``rehab/clock_origin`` when it publishes one, else the time stamp of the
``session-start`` marker (the emulator's way), else the first sample.

The iteration blocks until samples are ready and ends on the ``session-end`` marker or
after ``end_after`` s of silence of every stream; ``poll()`` never blocks.
"""
from __future__ import annotations

import math
import socket
import time
import uuid
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from typing import Iterator

import numpy as np

from tracking.hal import CameraFrame, ExoSample, ImuSample, RobotSample, Sample, SourceInfo
from tracking.sources import lsl_format as F

PROMISE_FRACTION = 0.9  # a stream at rate f that last sent t sends nothing before t + 0.9/f
TIME_CORRECTION_REFRESH_S = 5.0
START_MARKER_REPEAT_S = 1.0  # the emulator repeats its session-start marker this often
END_GRACE_S = 0.2  # after the session-end marker, samples still in flight may arrive this long
ORIGIN_WAIT_S = 1.5  # how long samples wait for a session-start marker before the first sample sets t = 0
FIRST_SAMPLE_WAIT_S = 2.0  # s after the session's first sample a stream still without any is lost


LSL_LOG_LEVEL = -3  # liblsl's log verbosity: -3 fatal only (its INFO/ERR lines are noise for users)
_configured = False


def _pylsl():
    """pylsl, imported lazily (liblsl starts threads) and configured once."""
    global _configured
    import pylsl

    if not _configured:
        _configured = True
        try:
            pylsl.set_config_content(f"[log]\nlevel = {LSL_LOG_LEVEL}\n")
        except Exception:  # liblsl already initialised by someone else: keep its settings
            pass
    return pylsl


def _clock_offset(inlet, full, timeout: float) -> float:
    """s to add to the stream's time stamps to put them on this machine's clock: LSL's
    time correction, or exactly 0 for a stream of this very host (same clock; LSL's
    estimate would only add its own +-0.1 ms noise)."""
    if full.hostname() == socket.gethostname():
        return 0.0
    return inlet.time_correction(timeout=timeout)


@dataclass(frozen=True)
class StreamStatus:
    """A change of a stream's health: t in s on the source's sample clock."""

    t: float
    stream: str
    status: str  # "ok" or "lost"


def stream_health(source) -> dict[str, str]:
    """Health of a source's streams when it knows it (live sources), else {}."""
    health = getattr(source, "health", None)
    return health() if callable(health) else {}


# -- headers <-> pylsl ------------------------------------------------------------------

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


def header_of(pylsl, full) -> F.StreamHeader:
    """The stream header of a full pylsl StreamInfo (``inlet.info()``)."""
    names = {pylsl.cf_double64: "double64", pylsl.cf_float32: "float32", pylsl.cf_int32: "int32",
             pylsl.cf_string: "string"}
    rehab = full.desc().child("rehab")
    labels, units = _channels(full.desc())
    return F.StreamHeader(full.name(), full.type(), full.channel_count(), full.nominal_srate(),
                          names.get(full.channel_format(), str(full.channel_format())), full.source_id(),
                          _desc_fields(rehab), _params(rehab.child("params")), tuple(labels), tuple(units))


# -- publishing -----------------------------------------------------------------------

class LslPublisher:
    """LSL outlets for the streams of a source. ``declare(sample)`` creates the outlet of
    the sample's stream (``push`` does it on first use); ``push(sample, timestamp)``
    sends one sample with an LSL time stamp (sender's ``local_clock()`` domain).

    session: the id shared by the streams (names ``<session>-<stream>``, source ids
    ``<session>/<stream>``). clock_origin: the local_clock() of the session's time 0,
    published on the device stream so receivers reproduce the sample times."""

    def __init__(self, info: SourceInfo, session: str | None = None, clock_origin: float | None = None,
                 max_buffered_s: int = 30):
        self.pylsl = _pylsl()
        self.info = info
        self.session = session or f"rehab-{uuid.uuid4().hex[:8]}"
        self.clock_origin = clock_origin
        self.max_buffered_s = max_buffered_s
        self._outlets: dict[str, tuple[object, str, tuple[int, int]]] = {}
        self._events = self.pylsl.StreamOutlet(stream_info(self.pylsl, F.events_header(self.session)))

    def declare(self, sample: Sample) -> None:
        key = F.stream_key(sample)
        if key in self._outlets:
            return
        header = F.sample_header(self.info, sample, self.session, self.clock_origin)
        shape = tuple(np.asarray(sample.rgb).shape[:2]) if isinstance(sample, CameraFrame) else (0, 0)
        max_buf = 5 if isinstance(sample, CameraFrame) else self.max_buffered_s
        self._outlets[key] = (self.pylsl.StreamOutlet(stream_info(self.pylsl, header), 0, max_buf),
                              header.lsl_type, shape)

    def push(self, sample: Sample, timestamp: float) -> None:
        key = F.stream_key(sample)
        if key not in self._outlets:
            self.declare(sample)
        outlet, lsl_type, shape = self._outlets[key]
        if lsl_type == F.TYPE_IMU:
            row = F.imu_rows([sample])
        elif lsl_type == F.TYPE_ROBOT:
            row = F.robot_rows([sample])
        elif lsl_type == F.TYPE_EXO:
            row = F.exo_rows([sample])
        else:
            if tuple(np.asarray(sample.rgb).shape[:2]) != shape:
                raise ValueError(f"LSL publisher: camera {sample.camera_id}: frame size changed from {shape} "
                                 f"to {np.asarray(sample.rgb).shape[:2]}")
            row = F.camera_row(sample)[None, :]
        outlet.push_chunk(row, float(timestamp))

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
        for outlet in [o for o, _, _ in self._outlets.values()] + [self._events]:
            if not outlet.wait_for_consumers(max(0.0, deadline - time.monotonic())):
                return False
        return True

    def close(self) -> None:
        if self._events is None:
            return
        self.push_event(F.EVENT_END)
        time.sleep(0.05)  # let the marker leave before the outlets vanish
        self._outlets.clear()
        self._events = None


# -- receiving ------------------------------------------------------------------------

@dataclass
class _Inlet:
    key: str
    stream: str
    lsl_type: str
    rate: float
    inlet: object
    name: str
    tc: float = 0.0
    camera_id: str = ""
    shape: tuple[int, int] = (0, 0)
    max_chunk: int = 256
    queue: deque = field(default_factory=deque)  # (sample, arrival local_clock)
    status: str = "waiting"
    last_arrival: float = 0.0
    last_t: float | None = None
    lost_after: float = F.LOST_AFTER_S
    received: int = 0


def _desc_fields(elem) -> dict[str, str]:
    out = {}
    child = elem.first_child()
    while not child.empty():
        if not child.first_child().empty() and child.first_child().is_text():
            out[child.name()] = child.child_value()
        child = child.next_sibling()
    return out


def _params(elem) -> dict[str, str]:
    out = {}
    param = elem.child("param")
    while not param.empty():
        out[param.child_value("name")] = param.child_value("value")
        param = param.next_sibling("param")
    return out


def _channels(desc) -> tuple[list[str], list[str]]:
    labels, units = [], []
    ch = desc.child("channels").child("channel")
    while not ch.empty():
        labels.append(ch.child_value("label"))
        units.append(ch.child_value("unit"))
        ch = ch.next_sibling("channel")
    return labels, units


def _session_of(sinfo) -> str:
    sid = sinfo.source_id()
    return sid.split("/", 1)[0] if "/" in sid else ""


class LslSource:
    """SensorSource over live LSL streams.

    name / source_id: only streams whose name / source id starts with this prefix (the
    emulator's session id selects one emulator's streams). robot_kind / arm_side: refuse a
    device of another kind / arm. timeout: s to wait for the streams. max_wait: s a sample
    waits for a slower stream before it is released anyway. end_after: the iteration ends
    when every stream has been silent this long (None: never); it also ends on the
    session's "session-end" marker.
    """

    def __init__(self, name: str | None = None, source_id: str | None = None, robot_kind: str | None = None,
                 arm_side: str | None = None, timeout: float = 10.0, max_wait: float = 0.1,
                 end_after: float | None = 5.0, poll_interval: float = 0.0005):
        self.pylsl = _pylsl()
        self.name_prefix, self.source_id_prefix = name, source_id
        self.max_wait, self.end_after, self.poll_interval = max_wait, end_after, poll_interval
        self.timeout = timeout
        self.events: list[StreamStatus] = []
        # (local_clock() s, stream key, offset s) at every time correction used: raw stamp + offset = local clock
        self.clock_offsets: list[tuple[float, str, float]] = []
        self.stats = {"late": 0, "received": 0}
        self._origin: float | None = None
        self._ended_at: float | None = None
        self._last_released = -math.inf
        self._first_arrival: float | None = None
        self._events_tc = 0.0
        self._closed = False
        device, others, events = self._resolve(timeout, robot_kind)
        self._inlets: list[_Inlet] = []
        self._events_inlet = None
        self.info = self._open(device, others, robot_kind, arm_side)
        if events is not None:
            self._events_inlet = self.pylsl.StreamInlet(events, max_buflen=30, recover=True)
            self._events_tc = _clock_offset(self._events_inlet, self._events_inlet.info(timeout=5.0), 5.0)
            self._events_inlet.open_stream(timeout=5.0)
        self._tc_refreshed = self.pylsl.local_clock()

    # -- finding and checking streams ---------------------------------------------------
    def _matches(self, s) -> bool:
        return ((self.name_prefix is None or s.name().startswith(self.name_prefix))
                and (self.source_id_prefix is None or s.source_id().startswith(self.source_id_prefix)))

    def _what(self) -> str:
        parts = [f"name prefix {self.name_prefix!r}" if self.name_prefix else "",
                 f"source id prefix {self.source_id_prefix!r}" if self.source_id_prefix else ""]
        return " and ".join(p for p in parts if p) or "any name"

    def _resolve(self, timeout: float, robot_kind: str | None):
        pylsl = self.pylsl
        deadline = time.monotonic() + timeout
        device_types = [t for t, k in F.DEVICE_TYPES.items() if robot_kind in (None, k)]
        while True:
            found = [s for s in pylsl.resolve_streams(wait_time=0.3) if self._matches(s)]
            devices = [s for s in found if s.type() in device_types]
            if len(devices) > 1:
                listing = ", ".join(f"{s.name()!r} (source id {s.source_id()!r})" for s in devices)
                raise ValueError(f"LSL: found {len(devices)} device streams of type {'/'.join(device_types)}: "
                                 f"{listing}; expected one: select it with a name or source id prefix")
            if devices:
                dev = devices[0]
                session = _session_of(dev)
                same = [s for s in found if s is not dev and _session_of(s) == session] if session else \
                    [s for s in found if s is not dev]
                need = [F.TYPE_IMU] if dev.type() == F.TYPE_ROBOT else []
                missing = [t for t in need if not any(s.type() == t for s in same)]
                if not missing or time.monotonic() > deadline:
                    if missing:
                        raise ValueError(f"LSL: device stream {dev.name()!r} found, but no stream of type "
                                         f"{missing[0]!r} beside it ({self._what()}, session {session!r}) "
                                         f"within {timeout:g} s; expected the upper-arm IMU")
                    data = [s for s in same if s.type() in F.DATA_TYPES]
                    for t in (F.TYPE_IMU, F.TYPE_EXO, F.TYPE_ROBOT):
                        of_type = [s for s in data if s.type() == t]
                        if len(of_type) > 1:
                            listing = ", ".join(repr(s.name()) for s in of_type)
                            raise ValueError(f"LSL: {len(of_type)} streams of type {t!r} ({listing}) beside device "
                                             f"{dev.name()!r}; expected one: select a session by source id prefix")
                    events = [s for s in same if s.type() == F.TYPE_EVENTS]
                    return dev, data, (events[0] if events else None)
            if time.monotonic() > deadline:
                raise ValueError(f"LSL: no device stream of type {' or '.join(repr(t) for t in device_types)} "
                                 f"({self._what()}) found within {timeout:g} s; is the device (or "
                                 f"`python main.py publish`) running?")

    def _open(self, device, others, robot_kind, arm_side) -> SourceInfo:
        pylsl = self.pylsl
        opened = []
        for sinfo in [device] + list(others):
            cam = sinfo.type() == F.TYPE_CAMERA
            inlet = pylsl.StreamInlet(sinfo, max_buflen=5 if cam else 30, recover=True)
            full = inlet.info(timeout=5.0)
            opened.append((inlet, full))
        info, plans, clock_origin = F.check_streams(header_of(pylsl, opened[0][1]),
                                                    [header_of(pylsl, full) for _, full in opened[1:]],
                                                    robot_kind, arm_side)
        for (inlet, full), plan in zip(opened, plans):
            self._inlets.append(_Inlet(plan.key, plan.stream, plan.lsl_type, plan.rate, inlet, full.name(),
                                       camera_id=plan.camera_id, shape=plan.shape,
                                       max_chunk=8 if plan.camera_id else 256, lost_after=F.lost_after(plan.rate)))
        fulls = [full for _, full in opened]
        with ThreadPoolExecutor(len(self._inlets)) as pool:  # first estimates take ~0.5 s each
            offsets = list(pool.map(lambda a: _clock_offset(a[0].inlet, a[1], 5.0), zip(self._inlets, fulls)))
        for st, tc in zip(self._inlets, offsets):
            st.tc = tc
            self.clock_offsets.append((pylsl.local_clock(), st.key, tc))
            st.inlet.open_stream(timeout=5.0)
        now = pylsl.local_clock()
        for st in self._inlets:
            st.last_arrival = now
        self._device_tc = self._inlets[0].tc
        self._fulls = fulls
        self._clock_origin = clock_origin
        if self._clock_origin is not None:
            self._origin = self._clock_origin + self._device_tc
        return info

    # -- running ------------------------------------------------------------------------
    def health(self) -> dict[str, str]:
        """Per stream key: "waiting" (nothing yet), "ok" or "lost"."""
        return {st.key: st.status for st in self._inlets}

    @property
    def origin(self) -> float | None:
        """local_clock() (s) of the session's time 0, once known: a sample's raw LSL time
        stamp is ``t + origin - offset`` with its stream's offset in ``clock_offsets``."""
        return self._origin

    def now(self) -> float:
        """The current time on the samples' clock, s."""
        origin = self._origin if self._origin is not None else self.pylsl.local_clock()
        return self.pylsl.local_clock() - origin

    def _set_status(self, st: _Inlet, status: str, now: float) -> None:
        if st.status != status:
            st.status = status
            origin = self._origin if self._origin is not None else now
            self.events.append(StreamStatus(now - origin, st.key, status))

    def _silent_too_long(self, st: _Inlet, now: float) -> bool:
        """A stream that sent samples is lost after ``lost_after`` s of silence; one still
        waiting for its first sample only when none came ``FIRST_SAMPLE_WAIT_S`` + its
        ``lost_after`` after the session's first sample (a 25-Hz stream's first sample comes
        after a 100-Hz one's: it is "waiting" meanwhile, not "lost")."""
        if st.status == "lost":
            return False
        if st.received == 0:
            return self._first_arrival is not None and now - self._first_arrival > FIRST_SAMPLE_WAIT_S + st.lost_after
        return now - st.last_arrival > st.lost_after

    def _pull(self, now: float) -> None:
        if now - self._tc_refreshed > TIME_CORRECTION_REFRESH_S:
            self._tc_refreshed = now
            for st, full in zip(self._inlets, self._fulls):
                try:
                    st.tc = _clock_offset(st.inlet, full, 0.0)
                    self.clock_offsets.append((now, st.key, st.tc))
                except Exception:  # no fresh estimate yet (stream silent): keep the last one
                    pass
        for st in self._inlets:
            try:
                rows, ts = st.inlet.pull_chunk(timeout=0.0, max_samples=st.max_chunk, as_numpy=True)
            except self.pylsl.LostError:  # an outlet without source id vanished: it stays lost
                rows, ts = None, ()
            if len(ts) == 0:
                if self._silent_too_long(st, now):
                    self._set_status(st, "lost", now)
                continue
            local = ts + st.tc  # this machine's clock; the origin is subtracted on release
            samples = F.rows_to_samples(st.lsl_type, st.stream, local, rows, st.camera_id, st.shape)
            st.queue.extend((s, now) for s in samples)
            st.last_arrival = now
            st.last_t = samples[-1].t
            st.received += len(samples)
            if self._first_arrival is None:
                self._first_arrival = now
            self.stats["received"] += len(samples)
            self._set_status(st, "ok", now)
        if self._events_inlet is not None:
            texts, stamps = self._events_inlet.pull_chunk(timeout=0.0)
            for row, stamp in zip(texts, stamps):
                if row and row[0] == F.EVENT_START and self._origin is None:
                    self._origin = stamp + self._events_tc
                elif row and row[0] == F.EVENT_END and self._ended_at is None:
                    self._ended_at = now
        if self._origin is None and self._first_arrival is not None and \
                (self._events_inlet is None or now - self._first_arrival > ORIGIN_WAIT_S):
            heads = [st.queue[0][0].t for st in self._inlets if st.queue and math.isfinite(st.queue[0][0].t)]
            if heads:
                self._origin = min(heads)  # no clock origin published: the first sample is t = 0

    def _release(self, now: float) -> list[Sample]:
        """Samples that may leave: the earliest head of all queues, once every other live
        stream has a later sample queued or, by its rate, cannot send an earlier one; or
        once it has waited max_wait."""
        out: list[Sample] = []
        if self._origin is None:
            return out
        while True:
            best, best_t = None, math.inf
            for st in self._inlets:
                if st.queue:
                    t = st.queue[0][0].t
                    t = t if math.isfinite(t) else -math.inf
                    if best is None or t < best_t:
                        best, best_t = st, t
            if best is None:
                break
            ready = now - best.queue[0][1] >= self.max_wait or self._ended_at is not None
            if not ready:
                ready = True
                for st in self._inlets:
                    if st is best or st.queue or st.status == "lost":
                        continue
                    if st.last_t is None or st.last_t + PROMISE_FRACTION / st.rate <= best_t:
                        ready = False
                        break
            if not ready:
                break
            sample = best.queue.popleft()[0]
            if sample.t < self._last_released:
                self.stats["late"] += 1  # arrived after later samples of other streams had left
            elif math.isfinite(sample.t):
                self._last_released = sample.t
            out.append(replace(sample, t=sample.t - self._origin))
        return out

    def poll(self) -> list[Sample]:
        """Without blocking: the samples that may be released now, in time order."""
        now = self.pylsl.local_clock()
        self._pull(now)
        return self._release(now)

    @property
    def ended(self) -> bool:
        """The session-end marker arrived (and its grace time passed), or every stream has
        been silent for end_after s."""
        now = self.pylsl.local_clock()
        if self._ended_at is not None and now - self._ended_at > END_GRACE_S:
            return not any(st.queue for st in self._inlets)
        if self.end_after is not None:
            # before the first sample, wait at least the resolve timeout for the device to start
            silence = self.end_after if self._first_arrival is not None else max(self.end_after, self.timeout)
            return all(now - st.last_arrival > silence for st in self._inlets)
        return False

    def __iter__(self) -> Iterator[Sample]:
        while not self._closed:
            out = self.poll()
            yield from out
            if not out:
                if self.ended:
                    return
                time.sleep(self.poll_interval)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for st in self._inlets:
            try:
                st.inlet.close_stream()
            except Exception:
                pass


def timed_samples(source) -> Iterator[tuple[float, Sample]]:
    """(true time, sample) pairs: the time at which the sample is to be sent. A source
    whose samples' times may be faulty (``FaultySource``) provides ``timed()``; for any
    other source it is the sample's own time."""
    timed = getattr(source, "timed", None)
    if callable(timed):
        return timed()
    return ((s.t, s) for s in source)


def publish_realtime(source, publisher: LslPublisher, t0: float, stop=None, lookahead: int = 256) -> dict:
    """Push the samples of ``source`` through ``publisher`` in real time: the sample of
    true time t leaves at local_clock() = t0 + t with LSL time stamp t0 + sample.t.

    A producer thread reads the source ahead (up to ``lookahead`` samples), so a source
    that computes in bursts (the simulator) does not delay the pushes. ``stop``: a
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
            for item in timed_samples(source):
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
