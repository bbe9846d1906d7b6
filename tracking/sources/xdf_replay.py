"""Replay source over an XDF file (LabRecorder's, or ``record --out F.xdf``): ``XdfSource``.

``--source replay FILE.xdf`` opens it (``tracking.sources.select``). The file is read
with ``pyxdf.load_xdf`` with ``synchronize_clocks=True``: every stream's time stamps are
put on the recorder's clock with the ClockOffset chunks LabRecorder stored (pyxdf fits
offset = a + b * t robustly over each stream's offsets and adds it), which is what
LabRecorder's readers (pyxdf, MNE, EEGLAB's load_xdf) do. ``dejitter_timestamps`` is off:
the samples keep the stamps the device gave them (a dropped or late sample stays so, as
in the live source and the CSV recording).

Choosing the streams: the file's streams of ``docs/lsl-streams.md`` are those whose
``desc/rehab/format`` is ``rehab-lsl`` (others, e.g. an EEG amplifier or a video marker
stream, are listed in ``ignored`` and left alone). Exactly one device stream
(``EndEffector`` or ``Exoskeleton``) must remain after the optional name / source-id
prefixes; the data streams of its session and its ``Markers`` stream go with it. Several
sessions (or none) give an error naming what the file holds. The streams are checked by
the live source's own checks (``lsl_format.check_streams``).

Sample times are s since the session's time 0, as the live source makes them: the
device stream's ``rehab/clock_origin`` (plus its clock offset), else the (first)
``session-start`` marker, else the first sample. Samples of all streams merge in time
order, ties in the order of the streams in the file.
"""
from __future__ import annotations

import logging
import math
import os
from pathlib import Path
from typing import Iterator

import numpy as np

from tracking.hal import Sample, merge_in_time_order
from tracking.sources import lsl_format as F


def _text(node: dict, key: str) -> str:
    """pyxdf's XML dicts hold every element as a list; a text element's value or ""."""
    v = node.get(key) if isinstance(node, dict) else None
    if not v:
        return ""
    v = v[0]
    return v if isinstance(v, str) else ""


def _elements(node, key: str) -> list[dict]:
    v = node.get(key) if isinstance(node, dict) else None
    return [e for e in (v or []) if isinstance(e, dict)]


def header_of_xdf(info: dict) -> F.StreamHeader:
    """The stream header of a pyxdf stream's ``info`` dict."""
    desc = (_elements(info, "desc") or [{}])[0]
    rehab_el = (_elements(desc, "rehab") or [{}])[0]
    rehab = {k: v[0] for k, v in rehab_el.items() if isinstance(v, list) and v and isinstance(v[0], str)}
    params = {}
    for params_el in _elements(rehab_el, "params"):
        for p in _elements(params_el, "param"):
            params[_text(p, "name")] = _text(p, "value")
    labels, units = [], []
    for chans in _elements(desc, "channels"):
        for ch in _elements(chans, "channel"):
            labels.append(_text(ch, "label"))
            units.append(_text(ch, "unit"))
    try:
        count = int(_text(info, "channel_count"))
        rate = float(_text(info, "nominal_srate") or "0")
    except ValueError:
        raise ValueError(f"XDF stream {_text(info, 'name')!r}: channel_count / nominal_srate: expected numbers, got "
                         f"{_text(info, 'channel_count')!r} / {_text(info, 'nominal_srate')!r}") from None
    return F.StreamHeader(_text(info, "name"), _text(info, "type"), count, rate, _text(info, "channel_format"),
                          _text(info, "source_id"), rehab, params, tuple(labels), tuple(units))


def _describe(h: F.StreamHeader) -> str:
    return f"{h.lsl_type} {h.name!r}" + (f" (session {h.session!r})" if h.session else "")


class XdfSource:
    """SensorSource over the streams of one session in an XDF file.

    name / source_id: only streams whose name / source id starts with this prefix
    (``--lsl-name`` / ``--lsl-source-id``; picks one session of several).
    ``ignored``: descriptions of the file's streams that are not used (other devices,
    other sessions). ``clock_offsets``: per used stream key, the (time, offset) s pairs
    stored in the file (raw stamp + offset = recorder's clock). An XDF file holds the
    sensors only: ``truth`` is None."""

    truth = None

    def __init__(self, path: str | os.PathLike, name: str | None = None, source_id: str | None = None):
        import pyxdf

        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"{self.path}: no such XDF file")
        # its INFO lines and the "segments and clock-segments differ" warning of streams without
        # offsets are noise here; damaged chunks still log errors
        logging.getLogger("pyxdf.pyxdf").setLevel(logging.ERROR)
        try:
            streams, _ = pyxdf.load_xdf(str(self.path), synchronize_clocks=True, dejitter_timestamps=False)
        except Exception as e:  # pyxdf raises IOError, KeyError, ParseError... on damaged files
            raise ValueError(f"{self.path}: not a readable XDF file ({type(e).__name__}: {e})") from None
        headers = [header_of_xdf(s["info"]) for s in streams]
        where = f"XDF {self.path}: stream"

        def matches(h: F.StreamHeader) -> bool:
            return (name is None or h.name.startswith(name)) and (source_id is None or h.source_id.startswith(source_id))

        ours = [i for i, h in enumerate(headers) if h.rehab.get("format") == F.FORMAT_NAME and matches(h)]
        devices = [i for i in ours if headers[i].lsl_type in F.DEVICE_TYPES]
        if len(devices) != 1:
            found = "; ".join(_describe(h) for h in headers) or "no streams"
            what = "no" if not devices else f"{len(devices)}"
            raise ValueError(f"{self.path}: {what} device streams (EndEffector or Exoskeleton with "
                             f"desc/rehab/format {F.FORMAT_NAME!r}) found; expected one"
                             + ("" if not devices else ": select a session with --lsl-source-id SESSION")
                             + f". The file holds: {found}")
        dev = devices[0]
        session = headers[dev].session
        same = [i for i in ours if i != dev and (not session or headers[i].session == session)]
        data = [i for i in same if headers[i].lsl_type in F.DATA_TYPES]
        events = [i for i in same if headers[i].lsl_type == F.TYPE_EVENTS]
        for t in (F.TYPE_IMU, F.TYPE_EXO, F.TYPE_ROBOT):
            of_type = [i for i in data if headers[i].lsl_type == t]
            if len(of_type) > 1:
                raise ValueError(f"{self.path}: {len(of_type)} streams of type {t!r} in session {session!r} "
                                 f"({', '.join(repr(headers[i].name) for i in of_type)}); expected one")
        if headers[dev].lsl_type == F.TYPE_ROBOT and not any(headers[i].lsl_type == F.TYPE_IMU for i in data):
            raise ValueError(f"{self.path}: device stream {headers[dev].name!r} has no IMU stream beside it "
                             f"(session {session!r}); expected the upper-arm IMU")
        used = [dev] + data
        self.info, plans, clock_origin = F.check_streams(headers[dev], [headers[i] for i in data],
                                                         where_kind=where)
        self.ignored = [_describe(h) for i, h in enumerate(headers) if i not in used + events[:1]]
        self.clock_offsets = {p.key: list(zip(streams[i]["clock_times"], streams[i]["clock_values"]))
                              for p, i in zip(plans, used)}
        self.origin = self._origin(streams, used, events, clock_origin)
        self._per_stream: list[list[Sample]] = []
        self.counts: dict[str, int] = {}
        for plan, i in sorted(zip(plans, used), key=lambda pi: pi[1]):  # ties merge in file order
            ts = np.asarray(streams[i]["time_stamps"], dtype=np.float64)
            rows = np.asarray(streams[i]["time_series"]).reshape(len(ts), -1)
            self._per_stream.append(F.rows_to_samples(plan.lsl_type, plan.stream, ts - self.origin, rows,
                                                      plan.camera_id, plan.shape))
            self.counts[plan.key] = len(ts)

    def _origin(self, streams: list[dict], used: list[int], events: list[int], clock_origin: float | None) -> float:
        """The recorder-clock time of the session's time 0 (see the module's docstring)."""
        if clock_origin is not None:
            values = streams[used[0]]["clock_values"]
            return clock_origin + (float(np.median(values)) if len(values) else 0.0)
        for i in events[:1]:
            for text, stamp in zip(streams[i]["time_series"], streams[i]["time_stamps"]):
                if text and text[0] == F.EVENT_START:
                    return float(stamp)
        heads = [float(streams[i]["time_stamps"][0]) for i in used if len(streams[i]["time_stamps"])]
        heads = [h for h in heads if math.isfinite(h)]
        if not heads:
            raise ValueError(f"{self.path}: the streams of {self.info.name!r} hold no samples")
        return min(heads)

    def __iter__(self) -> Iterator[Sample]:
        return iter(merge_in_time_order(*self._per_stream))

    def close(self) -> None:
        pass
