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
recovering when the stream comes back. A stream still waiting for its first sample stays
"waiting" (it is lost only when none came ``FIRST_SAMPLE_WAIT_S`` after the session's
first sample).

Reconnection and identity: the inlets do not let liblsl recover by itself (it would take
any outlet of the same name, type, channel count and source id on any host, unchecked).
When a stream's outlet is gone, ``tracking.sources.lsl_reconnect`` finds the outlet of the
stream's name again (the device the session started with first) and checks its format;
every "ok" ``StreamStatus`` (first connection, recovery, new outlet) carries the outlet's
``DeviceIdentity``, and no sample of a connection is released before that event
(``_release``). Deciding whether that outlet is the pinned device is the stream guard's
(``tracking.stream_guard``); here only the session markers of another device are ignored.

Clocks: ``clock_offsets`` lists every time correction used (local time, stream, offset)
and ``origin`` the local_clock() of time 0, so the raw time stamps can be recovered
(the game keeps both in session.json, ``clock``).

Stream health, for trackers and the game: ``health()`` -> {stream key: ``StreamState``
(waiting, ok, lost)}, and ``events``: the list of ``tracking.hal.StreamStatus`` transitions,
t on the samples' clock. Sample times are seconds since the session's time 0: the device
stream's ``rehab/clock_origin`` when it publishes one, else the time stamp of the
``session-start`` marker (the emulator's way), else the first sample.

The session ends normally on the pinned device's ``session-end`` marker, and for a fault
(``ended`` with ``end_reason``) once a data stream has had no sample of its pinned device
for ``max_outage`` s (default 120 s: a wireless IMU's battery swap takes 10-60 s). The
iteration blocks until samples are ready; ``poll()`` never blocks.
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Iterator

from tracking.hal import Sample, StreamState, StreamStatus, polled_samples
from tracking.sources import lsl_format as F
from tracking.sources.lsl_inlets import (INFO_TIMEOUT_S, Connection, Inlet, StreamFilter, identity_of, open_inlets,
                                         resolve)
from tracking.sources.lsl_lib import clock_offset, load_pylsl, lost_error
from tracking.stream_guard import MAX_OUTAGE_S
from tracking.sources.lsl_reconnect import Reconnector

PROMISE_FRACTION = 0.9  # a stream at rate f that last sent t sends nothing before t + 0.9/f
TIME_CORRECTION_REFRESH_S = 5.0
END_GRACE_S = 0.2  # after the session-end marker, samples still in flight may arrive this long
ORIGIN_WAIT_S = 1.5  # how long samples wait for a session-start marker before the first sample sets t = 0
FIRST_SAMPLE_WAIT_S = 2.0  # s after the session's first sample a stream still without any is lost
RESEARCH_AFTER_S = 1.0  # s a stream's outlet may be silent before the pinned device's other outlets are sought


class LslSource:
    """LiveSource over live LSL streams.

    name / source_id: only streams whose name / source id starts with this prefix (the
    emulator's session id selects one emulator's streams). robot_kind / arm_side: refuse a
    device of another kind / arm. timeout: s to wait for the streams. max_wait: s a sample
    waits for a slower stream before it is released anyway. max_outage: s a data stream
    may go without a sample of the device the session started with (lost, reconnecting)
    before the session ends for a fault (``end_reason``; None: never). The session ends
    normally on the device's "session-end" marker. Live streams carry no simulation truth
    (``truth`` None).
    """

    truth = None

    def __init__(self, name: str | None = None, source_id: str | None = None, robot_kind: str | None = None,
                 arm_side: str | None = None, timeout: float = 10.0, max_wait: float = 0.1,
                 max_outage: float | None = MAX_OUTAGE_S, poll_interval: float = 0.0005):
        if max_outage is not None and not (math.isfinite(max_outage) and max_outage > 0):
            raise ValueError(f"LSL: max outage: expected a positive number of seconds, got {max_outage!r}")
        self.pylsl = load_pylsl()
        self._lost_error = lost_error(self.pylsl)
        self.which = StreamFilter(name, source_id)
        self.max_wait, self.max_outage, self.poll_interval = max_wait, max_outage, poll_interval
        self.timeout = timeout
        self.events: list[StreamStatus] = []
        # (local_clock() s, stream key, offset s) at every time correction used: raw stamp + offset = local clock
        self.clock_offsets: list[tuple[float, str, float]] = []
        self.stats = {"late": 0, "received": 0, "reconnections": 0}
        self._ended_at: float | None = None
        self._end_reason: str | None = None
        self._last_released = -math.inf
        self._first_arrival: float | None = None
        self._closed = False
        device, others, events = resolve(self.pylsl, self.which, timeout, robot_kind)
        opened = open_inlets(self.pylsl, device, others, robot_kind, arm_side)
        self.info = opened.info
        self._inlets: list[Inlet] = opened.inlets
        self.clock_offsets += opened.clock_offsets
        # the session's time 0 on this machine's clock: the device's clock origin, else set by
        # the session-start marker or the first sample (``_pull``)
        self._origin: float | None = opened.origin
        self._events: Inlet | None = None if events is None else open_events(self.pylsl, events)
        self._reconnector = Reconnector(self.pylsl, self.which)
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

    @property
    def refused(self) -> list[str]:
        """Outlets of the streams' names that were not used for their format, as texts."""
        return self._reconnector.refused

    def now(self) -> float:
        """The current time on the samples' clock, s."""
        origin = self._origin if self._origin is not None else self.pylsl.local_clock()
        return self.pylsl.local_clock() - origin

    def _lost(self, st: Inlet, now: float) -> None:
        """The stream is lost (markers have no health; after the session-end marker, the
        device closing its streams is the end, not a loss)."""
        if st.status is not StreamState.LOST and st.lsl_type != F.TYPE_EVENTS and self._ended_at is None:
            st.status = StreamState.LOST
            origin = self._origin if self._origin is not None else now
            self.events.append(StreamStatus(now - origin, st.key, StreamState.LOST))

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

    def _refresh_clocks(self, now: float) -> None:
        self._tc_refreshed = now
        for st in self._inlets:
            if st.dead:
                continue
            try:
                st.tc = clock_offset(st.inlet, st.full, 0.0)
                self.clock_offsets.append((now, st.key, st.tc))
            except Exception:  # no fresh estimate yet (stream silent): keep the last one
                pass

    def _reconnect(self, st: Inlet, now: float, silent: bool, any_device: bool = True) -> None:
        """Look after the stream's connection: take a new outlet the search found; search
        for one while the outlet is gone (any device, unless not ``any_device``: the guard
        refuses a stranger), silent for a second or another device's (only the pinned
        device's then)."""
        found = self._reconnector.result(st.key)
        if found is not None and (st.dead or not st.pinned.differences(found.identity)):
            st.connect(found.inlet, found.full, found.tc, found.identity)
            self.clock_offsets.append((now, st.key, found.tc))
            self.stats["reconnections"] += 1
        elif found is not None:
            try:
                found.inlet.close_stream()
            except Exception:
                pass
        if self._ended_at is not None:
            return  # the device said the session is over
        if st.dead or not st.from_pinned or (silent and now - st.last_arrival > RESEARCH_AFTER_S):
            self._reconnector.search(st, any_device=any_device and st.dead, now=now)

    def _pull_rows(self, st: Inlet, now: float):
        """(rows, time stamps) newly arrived on the stream's inlet; empty when none
        came or its outlet is gone (the stream is then lost)."""
        if st.dead:
            return [], []
        try:
            return st.inlet.pull_chunk(timeout=0.0, max_samples=st.max_chunk, as_numpy=st.lsl_type != F.TYPE_EVENTS)
        except self._lost_error:  # the outlet is gone (a device that died or restarts): lost at once
            st.dead = True
            self._lost(st, now)
            return [], []

    def _pull(self, now: float) -> None:
        if now - self._tc_refreshed > TIME_CORRECTION_REFRESH_S:
            self._refresh_clocks(now)
        for st in self._inlets:
            rows, ts = self._pull_rows(st, now)
            if len(ts) == 0:
                if self._silent_too_long(st, now):
                    self._lost(st, now)
                self._reconnect(st, now, silent=True)
                continue
            local = ts + st.tc  # this machine's clock; the origin is subtracted on release
            samples = F.rows_to_samples(st.lsl_type, st.stream, local, rows, st.camera_id, st.shape)
            st.queue.extend((s, now, st.conn) for s in samples)
            st.last_arrival = now
            if st.from_pinned:
                st.last_pinned_arrival = now
            st.last_t = samples[-1].t
            st.received += len(samples)
            if self._first_arrival is None:
                self._first_arrival = now
            self.stats["received"] += len(samples)
            self._reconnect(st, now, silent=False)
        if self._events is not None:
            self._pull_markers(self._events, now)
        if self._origin is None and self._first_arrival is not None and \
                (self._events is None or now - self._first_arrival > ORIGIN_WAIT_S):
            heads = [st.queue[0][0].t for st in self._inlets if st.queue and math.isfinite(st.queue[0][0].t)]
            if heads:
                self._origin = min(heads)  # no clock origin published: the first sample is t = 0

    def _pull_markers(self, st: Inlet, now: float) -> None:
        """The device's session markers; after a reconnection only the pinned device's
        (another outlet of the name could otherwise end the session)."""
        texts, stamps = self._pull_rows(st, now)
        self._reconnect(st, now, silent=False, any_device=False)
        if not st.from_pinned:
            return
        for row, stamp in zip(texts, stamps):
            if row and row[0] == F.EVENT_START and self._origin is None:
                self._origin = stamp + st.tc
            elif row and row[0] == F.EVENT_END and self._ended_at is None:
                self._ended_at = now

    def _release(self, now: float) -> list[Sample]:
        """Samples that may leave: the earliest head of all queues, once every other live
        stream has a later sample queued or, by its rate, cannot send an earlier one; or
        once it has waited max_wait.

        The first sample of a stream after it was waiting or lost, or of a new connection,
        leaves with an "ok" ``StreamStatus`` carrying the outlet's identity, appended to
        ``events`` before this poll returns, at that sample's time; a poll releases a
        stream's samples of one connection only (the next connection's wait for the next
        poll), so every sample a poll returns comes from the outlet of its stream's last
        event."""
        out: list[Sample] = []
        if self._origin is None:
            return out
        switched: set[str] = set()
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
            sample, _, conn = best.queue[0]
            if best.status is not StreamState.OK or conn is not best.announced:
                if best.key in switched:
                    break  # a second connection of this stream in one poll: the next poll
                best.status, best.announced = StreamState.OK, conn
                self.events.append(StreamStatus(sample.t - self._origin if math.isfinite(sample.t) else now - self._origin,
                                                best.key, StreamState.OK, conn.identity))
            switched.add(best.key)
            best.queue.popleft()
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

    def _outage(self, now: float) -> str | None:
        """Why the session must end now for an outage, or None: a data stream has had no
        sample of the pinned device for ``max_outage`` s (before the first sample of all:
        at least ``timeout`` s, for the device to start)."""
        if self.max_outage is None:
            return None
        limit = self.max_outage if self._first_arrival is not None else max(self.max_outage, self.timeout)
        out = [st for st in self._inlets if now - st.last_pinned_arrival > limit]
        if not out:
            return None
        streams = ", ".join(f"{st.key} ({st.pinned.name!r}, source id {st.pinned.source_id!r} on {st.pinned.hostname!r})"
                            for st in out)
        others = [f"{st.key}: {', '.join(st.pinned.differences(st.conn.identity))}" for st in out if not st.from_pinned]
        return (f"device lost: no samples for {limit:g} s (the maximum outage) from {streams}"
                + (f"; meanwhile another device sent ({'; '.join(others)})" if others else ""))

    @property
    def ended(self) -> bool:
        """The session-end marker arrived (and its grace time passed), or a stream has
        been lost longer than the maximum outage (``end_reason`` says so)."""
        if self._end_reason is not None:
            return True
        now = self.pylsl.local_clock()
        if self._ended_at is not None and now - self._ended_at > END_GRACE_S:
            return not any(st.queue for st in self._inlets)
        reason = self._outage(now)
        if reason is not None and not any(st.queue for st in self._inlets):
            self._end_reason = reason
            return True
        return False

    @property
    def end_reason(self) -> str | None:
        """Why the session ended for a fault (the device lost longer than the maximum
        outage), None while it runs or when it ended normally."""
        return self._end_reason

    def __iter__(self) -> Iterator[Sample]:
        return polled_samples(self, self.poll_interval, lambda: self._closed)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._reconnector.close()
        for st in self._inlets + ([self._events] if self._events is not None else []):
            try:
                st.inlet.close_stream()
            except Exception:
                pass


def open_events(pylsl, events) -> Inlet:
    """The device's session-markers stream, opened as the data streams are (its first
    connection pinned)."""
    inlet = pylsl.StreamInlet(events, max_buflen=30, recover=False)
    full = inlet.info(timeout=INFO_TIMEOUT_S)
    st = Inlet("events", "events", F.TYPE_EVENTS, 0.0, inlet, full, tc=clock_offset(inlet, full, INFO_TIMEOUT_S))
    st.conn = Connection(identity_of(full))
    st.pinned = st.conn.identity
    inlet.open_stream(timeout=INFO_TIMEOUT_S)
    return st
