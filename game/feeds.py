"""How a session's samples come (``game.runner.SessionRunner`` reads them through one of
these): ``PacedFeed`` iterates a source (a simulation, a recording) up to the game time;
``LiveFeed`` polls a live source (LSL) for what it has now, follows its streams' health
(outages: "device lost, reconnecting") and says why it ended when a fault ended it.
``feed_for`` picks the one that fits a source.

Times in s on the source's sample clock.
"""
from __future__ import annotations

import sys
from typing import Iterator

import numpy as np

from tracking.hal import LiveSource, Sample, SensorSource, StreamState, StreamStatus, live_source
from tracking.state import DEVICE_LOST, LOST, STREAM_REFUSED, TrackingState
from tracking.stream_guard import StreamGuard


class PacedFeed:
    """The samples of a source that is iterated (a simulation, a recording): each
    ``take(t_game)`` yields those up to game time t_game, s since the first sample,
    holding back the first later one. ``exhausted`` once the source has no more.

    guard: the tracker's stream guard. Only a sample whose stamp fits the clocks
    (``StreamGuard.time_plausible``) is held back; one with a stray stamp (inf, a jump of
    1e9 s) goes on at once, to be refused and flagged, and never holds back the rest. A clock
    jump the guard confirms shifts the pacing with it (``clock_shift``)."""

    live = False

    def __init__(self, source: SensorSource, guard: StreamGuard):
        self._it = iter(source)
        self.guard = guard
        self._pending: Sample | None = None
        self.t_first: float | None = None
        self.exhausted = False

    def take(self, t_game: float) -> Iterator[Sample]:
        while not self.exhausted:
            s = self._pending
            if s is None:
                s = next(self._it, None)
                if s is None:
                    self.exhausted = True
                    return
            if self.guard.time_plausible(s):
                if self.t_first is None:
                    self.t_first = s.t
                if s.t - self.guard.clock_shift - self.t_first > t_game:
                    self._pending = s
                    return
            self._pending = None
            yield s

    end_reason = None  # a file or a simulation that runs out ends normally

    def clock_now(self, t_game: float) -> float | None:
        """Game time ``t_game`` on the samples' clock (the guard's, with its clock jumps), s;
        None before the first sample."""
        return None if self.t_first is None else self.t_first + t_game + self.guard.clock_shift

    def stream_events(self) -> list[StreamStatus]:
        return []

    def health(self) -> dict[str, StreamState]:
        return {}

    def clock_record(self) -> None:
        return None

    def outage_before(self, sample: Sample) -> tuple[float, float] | None:
        return None


class LiveFeed:
    """The samples of a live source (LSL): each ``take`` yields what ``source.poll()`` has
    now, without blocking, whatever the game time; ``exhausted`` once ``source.ended``,
    ``end_reason`` the source's when it ended for a fault (the device lost longer than
    its maximum outage). A live session cannot be played again (``live``: session.json is
    kept current).

    guard: the tracker's stream guard. The feed hands it the source's stream events (device
    identities) as a poll brings them, before the samples they concern, and words its
    notices from the guard's decision (``StreamGuard.observe``: the one pinning rule); the
    guard checks every stamp against the source's clock (``LiveSource.now``,
    ``StreamGuard.use_clock``), so a sample stamped far from it is refused, never taken
    for a new clock.

    Outages: while every stream is lost (or sent by another device than the pinned one,
    which the stream guard refuses) the device is out; each stream lost or back is
    said on stderr ("device lost, reconnecting"; ``notify``), and ``outage_before(sample)``
    gives the first sample after an outage the time span the device was out (s, samples'
    clock), which the runner fills with unusable states so that the cycles of the gap are
    not judged on the last state before it."""

    live = True

    def __init__(self, source: LiveSource, guard: StreamGuard, notify=None):
        self.source = source
        self.guard = guard
        guard.use_clock(source.now)
        self.t_first: float | None = None
        self.exhausted = False
        self.notify = notify if notify is not None else _to_stderr
        self._seen = 0  # source.events read so far
        self._lost: set[str] = set()
        self._out_since: float | None = None  # every stream lost since (s)
        self._gap: tuple[float, float] | None = None  # an outage over, for the next sample

    def take(self, t_game: float) -> Iterator[Sample]:
        samples = self.source.poll()
        self._follow_events()
        for s in samples:
            if self.t_first is None:
                self.t_first = s.t
            yield s
        if self.source.ended:
            self.exhausted = True

    @property
    def end_reason(self) -> str | None:
        return self.source.end_reason

    def clock_now(self, t_game: float) -> float:
        """The live source's time now on the samples' clock, s (``LiveSource.now``)."""
        return self.source.now()

    def _follow_events(self) -> None:
        events = self.source.events
        streams = set(self.source.health())
        for e in events[self._seen:]:
            foreign = self.guard.observe(e)  # how the outlet differs from the pinned device
            if e.status is StreamState.LOST:
                self._lost.add(e.stream)
                self.notify(f"live: {e.stream} stream lost at {e.t:.1f} s: device lost, reconnecting")
                if self._out_since is None and streams and self._lost >= streams:
                    self._out_since = e.t
            elif e.status is StreamState.OK and foreign:
                self.notify(f"live: {e.stream} stream at {e.t:.1f} s from a different device "
                            f"({'; '.join(foreign)}): waiting for the device")
            elif e.status is StreamState.OK and e.stream in self._lost:
                self._lost.discard(e.stream)
                who = "" if e.identity is None else \
                    f" from {e.identity.name!r} (source id {e.identity.source_id!r} on {e.identity.hostname!r})"
                self.notify(f"live: {e.stream} stream back at {e.t:.1f} s{who}")
                if self._out_since is not None:
                    self._gap, self._out_since = (self._out_since, e.t), None
        self._seen = len(events)

    def outage_before(self, sample: Sample) -> tuple[float, float] | None:
        """(start, end) s of the outage that ``sample`` is the first sample after, else None."""
        gap, self._gap = self._gap, None
        return gap

    def stream_events(self) -> list[StreamStatus]:
        return self.source.events

    def health(self) -> dict[str, StreamState]:
        return self.source.health()

    def clock_record(self) -> dict:
        return {"origin_local_s": self.source.origin,
                "offsets": [{"t_local_s": t, "stream": k, "offset_s": v} for t, k, v in self.source.clock_offsets]}


def _to_stderr(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


# s between the unusable states that stand for a device outage: the trackers' usual state
# rate (the IMU's 100 Hz), so that a cycle's reason weighs the outage as the tracker's own flags
OUTAGE_STATE_S = 0.01


def outage_states(t_start: float, t_end: float) -> list[TrackingState]:
    """States without estimate ("device_lost") every ``OUTAGE_STATE_S`` from t_start to
    before t_end (s): what the game knew while the device was out."""
    return [TrackingState(float(t), None, None, None, status=LOST, flags=(DEVICE_LOST,))
            for t in np.arange(t_start, t_end, OUTAGE_STATE_S)]


def refused_state(t: float, refused: dict[str, str], identity: tuple[tuple[str, str], ...] = ()) -> TrackingState:
    """The state at t (s) while every sample of the streams left is refused (``refused``:
    stream -> why, ``StreamGuard.refusing``): no estimate, untrusted (``stream_refused``:
    shown, never judged), the detail naming each stream and why; with the guard's identity
    flags and details (``StreamGuard.identity_flags``: ``foreign_device`` while an outlet is
    not the pinned device, so that the state says a different device is refused)."""
    details = ((STREAM_REFUSED, "; ".join(refused.values())),) + tuple(identity)
    return TrackingState(float(t), None, None, None, status=LOST, flags=tuple(f for f, _ in details),
                         flag_details=details)


def feed_for(source: SensorSource, guard: StreamGuard) -> PacedFeed | LiveFeed:
    """A live source is polled, any other iterated (paced by the tracker's ``guard``)."""
    live = live_source(source)
    return PacedFeed(source, guard) if live is None else LiveFeed(live, guard)
