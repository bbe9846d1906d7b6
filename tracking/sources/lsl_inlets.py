"""Finding and opening the game's LSL streams: ``resolve`` finds one device's streams,
``open_inlets`` opens them, checks their headers (``lsl_format.check_streams``, the one
check of LSL and XDF streams, refusing a mismatch with what was expected) and returns the
``Inlet`` of each stream, the ``SourceInfo`` they describe and the clocks.
``tracking.sources.lsl.LslSource`` runs them.
"""
from __future__ import annotations

import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

from tracking.hal import DeviceIdentity, SourceInfo, StreamState
from tracking.sources import lsl_format as F
from tracking.sources.lsl_lib import clock_offset

RESOLVE_POLL_S = 0.3  # s each look for streams waits
INFO_TIMEOUT_S = 5.0  # s to wait for a stream's full description / its first time correction
BUFFER_S, CAMERA_BUFFER_S = 30, 5  # s an inlet buffers (camera frames are large)


@dataclass(frozen=True, eq=False)
class Connection:
    """One connection of a stream to one outlet: the outlet's identity and the
    connection's number (0 the first; each reconnection the next). Queued samples carry
    the connection they came by, so that none is released before its outlet is announced."""

    identity: DeviceIdentity
    number: int = 0


@dataclass
class Inlet:
    """One received stream: its key (``tracking.hal.stream_key``), hal stream name, LSL
    type, nominal rate (Hz), the pylsl inlet and full description, the camera's id and
    frame size (cameras only), and its running state (samples queued with their arrival
    on ``local_clock()`` and their connection, health, last arrival, last sample time,
    count). conn: the connection pulled from now; pinned: the identity of the first
    connection (the device the session started with); announced: the connection whose
    identity went out with the last "ok" event; dead: the outlet of ``conn`` is gone;
    last_pinned_arrival: the last arrival from the pinned device (local_clock() s)."""

    key: str
    stream: str
    lsl_type: str
    rate: float
    inlet: object
    full: object
    tc: float = 0.0  # s added to the stream's time stamps (clock offset)
    camera_id: str = ""
    shape: tuple[int, int] = (0, 0)
    max_chunk: int = 256
    queue: deque = field(default_factory=deque)  # (sample, arrival local_clock, Connection)
    status: StreamState = StreamState.WAITING
    last_arrival: float = 0.0
    last_t: float | None = None
    lost_after: float = F.LOST_AFTER_S
    received: int = 0
    conn: Connection | None = None
    pinned: DeviceIdentity | None = None
    announced: Connection | None = None
    dead: bool = False
    last_pinned_arrival: float = 0.0

    @property
    def from_pinned(self) -> bool:
        """The current connection is to the device the session started with."""
        return self.conn is not None and self.pinned is not None and not self.pinned.differences(self.conn.identity)

    def connect(self, inlet, full, tc: float, identity: DeviceIdentity) -> None:
        """Pull from now on from a new outlet (the old inlet closed); its samples wait
        for their announcement like the first connection's."""
        try:
            self.inlet.close_stream()
        except Exception:  # an inlet of a vanished outlet may refuse to close
            pass
        self.inlet, self.full, self.tc = inlet, full, tc
        self.conn = Connection(identity, 0 if self.conn is None else self.conn.number + 1)
        self.dead = False


# -- stream descriptions -------------------------------------------------------------

def _desc_fields(elem) -> dict[str, str]:
    """The text children of an XML element of a stream description, by name."""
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


def identity_of(full) -> DeviceIdentity:
    """Who sends the stream of a full pylsl StreamInfo (``inlet.info()``): its name,
    source id, host, the ``desc/rehab/session`` the device announces ("" if none) and the
    outlet's uid (``tracking.hal.DeviceIdentity``)."""
    return DeviceIdentity(full.name(), full.source_id(), full.hostname(),
                          full.desc().child("rehab").child_value("session"), full.uid())


def header_of(pylsl, full) -> F.StreamHeader:
    """The stream header of a full pylsl StreamInfo (``inlet.info()``)."""
    names = {pylsl.cf_double64: "double64", pylsl.cf_float32: "float32", pylsl.cf_int32: "int32",
             pylsl.cf_string: "string"}
    rehab = full.desc().child("rehab")
    labels, units = _channels(full.desc())
    return F.StreamHeader(full.name(), full.type(), full.channel_count(), full.nominal_srate(),
                          names.get(full.channel_format(), str(full.channel_format())), full.source_id(),
                          _desc_fields(rehab), _params(rehab.child("params")), tuple(labels), tuple(units))


# -- finding the streams --------------------------------------------------------------

@dataclass(frozen=True)
class StreamFilter:
    """Only streams whose name / source id starts with this prefix (None: any)."""

    name: str | None = None
    source_id: str | None = None

    def matches(self, s) -> bool:
        return ((self.name is None or s.name().startswith(self.name))
                and (self.source_id is None or s.source_id().startswith(self.source_id)))

    def describe(self) -> str:
        parts = [f"name prefix {self.name!r}" if self.name else "",
                 f"source id prefix {self.source_id!r}" if self.source_id else ""]
        return " and ".join(p for p in parts if p) or "any name"


def _one_of_each_type(dev, data: list) -> None:
    for t in (F.TYPE_IMU, F.TYPE_EXO, F.TYPE_ROBOT):
        of_type = [s for s in data if s.type() == t]
        if len(of_type) > 1:
            listing = ", ".join(repr(s.name()) for s in of_type)
            raise ValueError(f"LSL: {len(of_type)} streams of type {t!r} ({listing}) beside device "
                             f"{dev.name()!r}; expected one: select a session by source id prefix")


def resolve(pylsl, which: StreamFilter, timeout: float, robot_kind: str | None):
    """(device stream, its data streams, its events stream or None) of the one device that
    ``which`` selects, waiting up to ``timeout`` s for it (and for the IMU beside a cable
    robot). Raises ValueError saying what was found and what was expected."""
    deadline = time.monotonic() + timeout
    device_types = [t for t, k in F.DEVICE_TYPES.items() if robot_kind in (None, k)]
    while True:
        found = [s for s in pylsl.resolve_streams(wait_time=RESOLVE_POLL_S) if which.matches(s)]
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
                                     f"{missing[0]!r} beside it ({which.describe()}, session {session!r}) "
                                     f"within {timeout:g} s; expected the upper-arm IMU")
                data = [s for s in same if s.type() in F.DATA_TYPES]
                _one_of_each_type(dev, data)
                events = [s for s in same if s.type() == F.TYPE_EVENTS]
                return dev, data, (events[0] if events else None)
        if time.monotonic() > deadline:
            raise ValueError(f"LSL: no device stream of type {' or '.join(repr(t) for t in device_types)} "
                             f"({which.describe()}) found within {timeout:g} s; is the device (or "
                             f"`python main.py publish`) running?")


# -- opening them -------------------------------------------------------------------------

def open_inlet(pylsl, sinfo):
    """A pylsl inlet of one stream, without liblsl's own recovery (``recover=False``):
    liblsl would reconnect silently to any outlet of the same name, type, channel count
    and source id on any host; the game reconnects itself (``lsl_reconnect``), reads
    the new outlet's identity and announces it before any of its samples."""
    return pylsl.StreamInlet(sinfo, max_buflen=CAMERA_BUFFER_S if sinfo.type() == F.TYPE_CAMERA else BUFFER_S,
                             recover=False)


@dataclass
class Opened:
    """The opened streams of one device: their inlets (device first, open), the SourceInfo
    they describe, the session's time 0 on this machine's clock when the device publishes
    its ``clock_origin`` (else None), and the clock offsets estimated while opening
    (local_clock() s, stream key, offset s)."""

    inlets: list[Inlet]
    info: SourceInfo
    origin: float | None
    clock_offsets: list[tuple[float, str, float]]


def open_inlets(pylsl, device, others, robot_kind: str | None, arm_side: str | None) -> Opened:
    """Open the device stream and the streams beside it, check their headers and estimate
    each one's clock offset."""
    opened = []
    for sinfo in [device] + list(others):
        inlet = open_inlet(pylsl, sinfo)
        opened.append((inlet, inlet.info(timeout=INFO_TIMEOUT_S)))
    info, plans, clock_origin = F.check_streams(header_of(pylsl, opened[0][1]),
                                                [header_of(pylsl, full) for _, full in opened[1:]],
                                                robot_kind, arm_side)
    inlets = [Inlet(plan.key, plan.stream, plan.lsl_type, plan.rate, inlet, full, camera_id=plan.camera_id,
                    shape=plan.shape, max_chunk=8 if plan.camera_id else 256, lost_after=F.lost_after(plan.rate))
              for (inlet, full), plan in zip(opened, plans)]
    with ThreadPoolExecutor(len(inlets)) as pool:  # first estimates take ~0.5 s each
        offsets = list(pool.map(lambda st: clock_offset(st.inlet, st.full, INFO_TIMEOUT_S), inlets))
    used = []
    for st, tc in zip(inlets, offsets):
        st.tc = tc
        st.conn = Connection(identity_of(st.full))
        st.pinned = st.conn.identity
        used.append((pylsl.local_clock(), st.key, tc))
        st.inlet.open_stream(timeout=INFO_TIMEOUT_S)
    now = pylsl.local_clock()
    for st in inlets:
        st.last_arrival = st.last_pinned_arrival = now
    origin = None if clock_origin is None else clock_origin + inlets[0].tc
    return Opened(inlets, info, origin, used)
