"""Live Lab Streaming Layer streams as the game's source (``LslSource``, a
``tracking.hal.LiveSource``). The outlets a device (or the emulator) publishes through are
``tracking.sources.lsl_publish``; finding, opening and checking the streams is
``tracking.sources.lsl_inlets``.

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

Stream health, for trackers and the game: ``health()`` -> {stream key: ``StreamState``
(waiting, ok, lost)}, and ``events``: the list of ``tracking.hal.StreamStatus`` transitions,
t on the samples' clock. Sample times are seconds since the session's time 0: the device
stream's ``rehab/clock_origin`` when it publishes one, else the time stamp of the
``session-start`` marker (the emulator's way), else the first sample.

The iteration blocks until samples are ready and ends on the ``session-end`` marker or
after ``end_after`` s of silence of every stream; ``poll()`` never blocks.
"""
from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Iterator

from tracking.hal import Sample, StreamState, StreamStatus
from tracking.sources import lsl_format as F
from tracking.sources.lsl_inlets import INFO_TIMEOUT_S, Inlet, StreamFilter, open_inlets, resolve
from tracking.sources.lsl_lib import clock_offset, load_pylsl

PROMISE_FRACTION = 0.9  # a stream at rate f that last sent t sends nothing before t + 0.9/f
TIME_CORRECTION_REFRESH_S = 5.0
END_GRACE_S = 0.2  # after the session-end marker, samples still in flight may arrive this long
ORIGIN_WAIT_S = 1.5  # how long samples wait for a session-start marker before the first sample sets t = 0
FIRST_SAMPLE_WAIT_S = 2.0  # s after the session's first sample a stream still without any is lost


class LslSource:
    """LiveSource over live LSL streams.

    name / source_id: only streams whose name / source id starts with this prefix (the
    emulator's session id selects one emulator's streams). robot_kind / arm_side: refuse a
    device of another kind / arm. timeout: s to wait for the streams. max_wait: s a sample
    waits for a slower stream before it is released anyway. end_after: the iteration ends
    when every stream has been silent this long (None: never); it also ends on the
    session's "session-end" marker. Live streams carry no simulation truth (``truth`` None).
    """

    truth = None

    def __init__(self, name: str | None = None, source_id: str | None = None, robot_kind: str | None = None,
                 arm_side: str | None = None, timeout: float = 10.0, max_wait: float = 0.1,
                 end_after: float | None = 5.0, poll_interval: float = 0.0005):
        self.pylsl = load_pylsl()
        self.which = StreamFilter(name, source_id)
        self.max_wait, self.end_after, self.poll_interval = max_wait, end_after, poll_interval
        self.timeout = timeout
        self.events: list[StreamStatus] = []
        # (local_clock() s, stream key, offset s) at every time correction used: raw stamp + offset = local clock
        self.clock_offsets: list[tuple[float, str, float]] = []
        self.stats = {"late": 0, "received": 0}
        self._ended_at: float | None = None
        self._last_released = -math.inf
        self._first_arrival: float | None = None
        self._events_tc = 0.0
        self._closed = False
        device, others, events = resolve(self.pylsl, self.which, timeout, robot_kind)
        opened = open_inlets(self.pylsl, device, others, robot_kind, arm_side)
        self.info = opened.info
        self._inlets: list[Inlet] = opened.inlets
        self.clock_offsets += opened.clock_offsets
        # the session's time 0 on this machine's clock: the device's clock origin, else set by
        # the session-start marker or the first sample (``_pull``)
        self._origin: float | None = opened.origin
        self._events_inlet = None
        if events is not None:
            self._events_inlet = self.pylsl.StreamInlet(events, max_buflen=30, recover=True)
            self._events_tc = clock_offset(self._events_inlet, self._events_inlet.info(timeout=INFO_TIMEOUT_S),
                                           INFO_TIMEOUT_S)
            self._events_inlet.open_stream(timeout=INFO_TIMEOUT_S)
        self._tc_refreshed = self.pylsl.local_clock()

    # -- running ------------------------------------------------------------------------
    def health(self) -> dict[str, StreamState]:
        """Per stream key: waiting (nothing yet), ok or lost."""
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

    def _set_status(self, st: Inlet, status: StreamState, now: float) -> None:
        if st.status != status:
            st.status = status
            origin = self._origin if self._origin is not None else now
            self.events.append(StreamStatus(now - origin, st.key, status))

    def _silent_too_long(self, st: Inlet, now: float) -> bool:
        """A stream that sent samples is lost after ``lost_after`` s of silence; one still
        waiting for its first sample only when none came ``FIRST_SAMPLE_WAIT_S`` + its
        ``lost_after`` after the session's first sample (a 25-Hz stream's first sample comes
        after a 100-Hz one's: it is "waiting" meanwhile, not "lost")."""
        if st.status is StreamState.LOST:
            return False
        if st.received == 0:
            return self._first_arrival is not None and now - self._first_arrival > FIRST_SAMPLE_WAIT_S + st.lost_after
        return now - st.last_arrival > st.lost_after

    def _pull(self, now: float) -> None:
        if now - self._tc_refreshed > TIME_CORRECTION_REFRESH_S:
            self._tc_refreshed = now
            for st in self._inlets:
                try:
                    st.tc = clock_offset(st.inlet, st.full, 0.0)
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
                    self._set_status(st, StreamState.LOST, now)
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
            self._set_status(st, StreamState.OK, now)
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
                    if st is best or st.queue or st.status is StreamState.LOST:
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
