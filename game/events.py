"""The game's events as a Lab Streaming Layer ``Markers`` stream (``rehab-game-events``).

During live play (``--source lsl``) the game publishes what happens in it, so that
LabRecorder records the game beside the sensors (``docs/lsl-streams.md``). One string
channel, irregular rate; each marker is one line ``<kind> key=value ...``:

| kind | fields |
|---|---|
| ``scene`` | ``name`` (start, settings, calibration, play, pause, results) |
| ``pause`` / ``resume`` | |
| ``calibration-done`` | ``nominal_x nominal_y nominal_z`` (m, robot frame) |
| ``cycle-start`` | ``cycle`` (1-based) |
| ``cycle-verdict`` | ``cycle verdict fraction_outside max_displacement_m t_start t_end`` (s, m, 0..1) |
| ``warning-on`` / ``warning-off`` | the biofeedback's strong warning |
| ``stream-lost`` / ``stream-recovered`` | ``stream`` (imu, robot, exo, camera_<id>) |
| ``game-end`` | ``cycles proper compensatory score`` |

Every marker also carries ``t``: s on the samples' clock (the session's time, as in
session.json) when the game knows it; its LSL time stamp is the game's ``local_clock()``
when it was sent. Values never hold spaces; numbers are written with ``repr`` (exact).
"""
from __future__ import annotations

import math
from typing import Protocol

from tracking.sources import lsl_format as F

STREAM_NAME = "rehab-game-events"


def _value(v) -> str:
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else "nan"
    text = str(v)
    if not text or any(c.isspace() for c in text) or "=" in text:
        raise ValueError(f"game event field value {text!r}: expected a non-empty word without spaces or '='")
    return text


def event_text(kind: str, t: float | None = None, **fields) -> str:
    """``kind key=value ...`` (``t`` first when given)."""
    items = ([("t", float(t))] if t is not None else []) + list(fields.items())
    return " ".join([_value(kind)] + [f"{k}={_value(v)}" for k, v in items])


def parse_event(text: str) -> tuple[str, dict[str, str]]:
    """(kind, fields as strings) of a marker written by ``event_text``."""
    kind, *rest = text.split()
    fields = {}
    for item in rest:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"game event {text!r}: field {item!r}: expected key=value")
        fields[key] = value
    return kind, fields


class GameEventSink(Protocol):
    """Where the game's events go (``publish(kind, t, **fields)``, ``close()``)."""

    def publish(self, kind: str, t: float | None = None, **fields) -> None: ...

    def close(self) -> None: ...


class LslGameEvents:
    """The ``rehab-game-events`` outlet. device: the name of the device stream the game
    plays with (source id ``rehab-game-events/<device>``, ``desc/rehab/session``), so a
    recording tells which device set the game followed."""

    def __init__(self, device: str):
        import pylsl

        info = pylsl.StreamInfo(STREAM_NAME, F.TYPE_EVENTS, 1, pylsl.IRREGULAR_RATE, pylsl.cf_string,
                                f"{STREAM_NAME}/{device}")
        rehab = info.desc().append_child("rehab")
        for k, v in F.rehab_fields(device, "game-events").items():
            rehab.append_child_value(k, v)
        self._outlet = pylsl.StreamOutlet(info)
        self.sent: list[str] = []

    def publish(self, kind: str, t: float | None = None, **fields) -> None:
        text = event_text(kind, t, **fields)
        if self._outlet is not None:
            self._outlet.push_sample([text])
            self.sent.append(text)

    def close(self) -> None:
        self._outlet = None
