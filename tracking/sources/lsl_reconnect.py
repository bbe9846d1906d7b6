"""Finding a lost live stream's outlet again, in the background (``Reconnector``).

The game's inlets do not let liblsl recover by itself (``lsl_inlets.open_inlet``):
liblsl would reconnect silently to any outlet with the same name, type, channel count
and source id, on any host, and its metadata would never be read again. Instead, when a
stream's outlet is gone (or silent, or not the device the session started with), worker
threads look among the outlets of the stream's name (``pylsl.resolve_streams``, never
blocking the game), open the best one, check that it sends the same format, and
hand back a ``Found`` connection with the outlet's identity (``lsl_inlets.identity_of``),
which ``LslSource`` announces on its ``StreamStatus`` event before any sample of it.

Which outlet: the pinned device's (the identity of the stream's first connection, all
fields but the uid equal: a restarted device) first; another one only when the stream's
outlet is gone and ``any_device`` is asked (the stream guard then refuses it and says
"different device"; the search for the pinned device goes on while it is connected).
"""
from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

from tracking.hal import DeviceIdentity
from tracking.sources.lsl_inlets import Inlet, StreamFilter, identity_of, open_inlet
from tracking.sources.lsl_lib import clock_offset

CONNECT_TIMEOUT_S = 1.0  # s to wait for a candidate outlet's description (a stale one never answers)
WORKERS = 4  # searches at a time (one stream's search waiting on a stale outlet must not hold up the others)
SEARCH_EVERY_S = 0.5  # s between two searches for one stream
RESOLVE_S = 0.3  # s one look for the outlets on the network waits for their answers


@dataclass(frozen=True)
class Found:
    """A new connection for a stream: the open pylsl inlet, its full description, clock
    offset (s) and the outlet's identity."""

    inlet: object
    full: object
    tc: float
    identity: DeviceIdentity


@dataclass(frozen=True)
class Wanted:
    """What a new outlet of a stream must be: its name, LSL type, channel count and
    format, nominal rate (Hz) and camera frame size ``rehab`` fields (cameras), as the
    first connection's; pinned: the device's identity; exclude_uids: outlets not to take
    (those gone, the one connected now); any_device: take another device's outlet
    when the pinned one is not there."""

    name: str
    lsl_type: str
    channel_count: int
    channel_format: int
    nominal_srate: float
    frame: tuple[str, str]
    pinned: DeviceIdentity
    exclude_uids: frozenset[str]
    any_device: bool


def wanted_for(st: Inlet, any_device: bool, gone: set[str]) -> Wanted:
    """What a new outlet of stream ``st`` must be (see ``Wanted``); gone: uids of outlets
    that vanished."""
    full = st.full
    rehab = full.desc().child("rehab")
    return Wanted(full.name(), full.type(), full.channel_count(), full.channel_format(), full.nominal_srate(),
                  (rehab.child_value("height"), rehab.child_value("width")), st.pinned,
                  frozenset(gone | {st.conn.identity.uid}), any_device)


def format_difference(want: Wanted, full) -> str:
    """How an outlet's stream differs from what the stream sent before ("" if it does not)."""
    rehab = full.desc().child("rehab")
    for what, had, got in (("type", want.lsl_type, full.type()), ("channel count", want.channel_count,
                                                                     full.channel_count()),
                           ("channel format", want.channel_format, full.channel_format()),
                           ("nominal rate", want.nominal_srate, full.nominal_srate()),
                           ("frame size", want.frame, (rehab.child_value("height"), rehab.child_value("width")))):
        if had != got:
            return f"{what} {got!r}, expected {had!r} as before"
    return ""


def ranked(want: Wanted, candidates: list) -> list:
    """The candidate outlets (pylsl StreamInfos of the stream's name) worth trying, the
    pinned device's first (fields that a short description already has: name, source
    id, host); another device's only if ``want.any_device``."""
    def same_device(s) -> bool:
        return (s.source_id(), s.hostname()) == (want.pinned.source_id, want.pinned.hostname)

    usable = [s for s in candidates if s.uid() not in want.exclude_uids and s.type() == want.lsl_type]
    return sorted((s for s in usable if want.any_device or same_device(s)), key=lambda s: not same_device(s))


class Reconnector:
    """Searches outlets for lost streams in one worker thread. ``search(st, any_device)``
    starts a search for stream ``st`` (at most one at a time per stream and one every
    ``SEARCH_EVERY_S``); ``result(key)`` returns the ``Found`` connection once one is
    ready (else None); ``refused`` lists the outlets of a stream's name turned away
    for their format. which: the source's name / source id filter."""

    def __init__(self, pylsl, which: StreamFilter):
        self.pylsl, self.which = pylsl, which
        self.refused: list[str] = []
        self._pool = ThreadPoolExecutor(WORKERS, thread_name_prefix="lsl-reconnect")
        self._gone: set[str] = set()  # uids of outlets that vanished: never tried again
        self._jobs: dict[str, Future] = {}
        self._last: dict[str, float] = {}
        self._closed = False

    def search(self, st: Inlet, any_device: bool, now: float) -> None:
        if self._closed or st.key in self._jobs or now - self._last.get(st.key, -1e9) < SEARCH_EVERY_S:
            return
        self._last[st.key] = now
        if st.dead:
            self._gone.add(st.conn.identity.uid)
        want = wanted_for(st, any_device, self._gone)
        self._jobs[st.key] = self._pool.submit(self._find, st.key, want)

    def result(self, key: str) -> Found | None:
        job = self._jobs.get(key)
        if job is None or not job.done():
            return None
        del self._jobs[key]
        return None if job.cancelled() or job.exception() is not None else job.result()

    def _find(self, key: str, want: Wanted) -> Found | None:
        """The pinned device's outlet if it is there, else (``any_device``) the first other
        one that answers; every other opened inlet is closed again."""
        # a fresh look each time (liblsl's continuous resolver takes 1-1.5 s to see a new outlet)
        seen = [s for s in self.pylsl.resolve_streams(wait_time=RESOLVE_S)
                if s.name() == want.name and self.which.matches(s)]
        other: Found | None = None
        for sinfo in ranked(want, seen):
            if self._closed:
                break
            found = self._connect(want, sinfo)
            if found is None:
                continue
            if not want.pinned.differences(found.identity):
                _close(other)
                return found
            if want.any_device and other is None:
                other = found
            else:
                _close(found)
        return other

    def _connect(self, want: Wanted, sinfo) -> Found | None:
        inlet = open_inlet(self.pylsl, sinfo)
        try:
            full = inlet.info(timeout=CONNECT_TIMEOUT_S)
            problem = format_difference(want, full)
            if problem:
                text = (f"LSL stream {want.name!r}: an outlet on {full.hostname()!r} (source id "
                        f"{full.source_id()!r}) sends {problem}: not used")
                if text not in self.refused:
                    self.refused.append(text)
                inlet.close_stream()
                return None
            tc = clock_offset(inlet, full, CONNECT_TIMEOUT_S)
            inlet.open_stream(timeout=CONNECT_TIMEOUT_S)
            return Found(inlet, full, tc, identity_of(full))
        except Exception:  # gone again, or a stale announcement: the next candidate
            return None

    def close(self) -> None:
        self._closed = True
        self._pool.shutdown(wait=False, cancel_futures=True)


def _close(found: Found | None) -> None:
    if found is not None:
        try:
            found.inlet.close_stream()
        except Exception:
            pass
