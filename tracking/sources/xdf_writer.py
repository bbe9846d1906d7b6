"""A writer of XDF 1.0 files (Extensible Data Format, the file format of LabRecorder).

No maintained Python XDF writer exists on PyPI (pyxdf only reads), so this is a small
writer of the documented format (https://github.com/sccn/xdf/wiki/Specifications),
tested against ``pyxdf.load_xdf``:

- the file starts with the magic ``XDF:``, then chunks;
- a chunk is ``[NumLengthBytes][Length][Tag][Content]``: Length is a variable-length
  integer (one byte giving its width, 1, 4 or 8, then the little-endian integer) and
  counts the tag (2 bytes) and the content; Tag is a little-endian uint16;
- tags: 1 FileHeader (XML), 2 StreamHeader, 3 Samples, 4 ClockOffset, 5 Boundary,
  6 StreamFooter; 2, 3, 4 and 6 start their content with the uint32 stream id;
- Samples: ``[NumSamples]`` (variable-length integer), then per sample
  ``[TimeStampBytes]`` (0: deduced from the previous one and the nominal rate, 8: a
  float64 follows) and the values, little-endian (strings: a variable-length length,
  then UTF-8 bytes, per channel). This writer always stores the time stamp (8 bytes):
  LabRecorder's "0 means no stamp" would turn a sample at t = 0 into a deduced one;
- ClockOffset: ``[CollectionTime][OffsetValue]`` float64 s: the offset to add to the
  stream's time stamps to put them on the recorder's clock, measured at CollectionTime
  (on the stream's clock; LabRecorder writes ``now - offset``);
- Boundary: a fixed 16-byte UUID, a restart point for readers of damaged files.

Stream headers and footers are LSL's ``<info>`` XML (``header_xml``, ``footer_xml``).
"""
from __future__ import annotations

import os
import struct
import xml.etree.ElementTree as ET
from typing import BinaryIO, Sequence

import numpy as np

from tracking.sources.lsl_format import DEVICE_TYPES, StreamHeader

TAG_FILE_HEADER, TAG_STREAM_HEADER, TAG_SAMPLES, TAG_CLOCK_OFFSET, TAG_BOUNDARY, TAG_STREAM_FOOTER = 1, 2, 3, 4, 5, 6
BOUNDARY_UUID = bytes([0x43, 0xA5, 0x46, 0xDC, 0xCB, 0xF5, 0x41, 0x0F,
                       0xB3, 0x0E, 0xD5, 0x46, 0x73, 0x83, 0xCB, 0xE4])
NUMERIC_DTYPES = {"double64": "<f8", "float32": "<f4", "int32": "<i4", "int16": "<i2", "int8": "i1", "int64": "<i8"}


def varlen_int(n: int) -> bytes:
    """XDF's variable-length integer: width byte (1, 4 or 8), then the little-endian value."""
    if n < 0:
        raise ValueError(f"XDF variable-length integer: expected n >= 0, got {n}")
    if n < 1 << 8:
        return b"\x01" + struct.pack("<B", n)
    if n < 1 << 32:
        return b"\x04" + struct.pack("<I", n)
    return b"\x08" + struct.pack("<Q", n)


def _xml(root: ET.Element) -> bytes:
    return b'<?xml version="1.0"?>' + ET.tostring(root, encoding="utf-8", xml_declaration=False)


def _child(parent: ET.Element, tag: str, text: str | None = None) -> ET.Element:
    el = ET.SubElement(parent, tag)
    if text is not None:
        el.text = text
    return el


def header_xml(header: StreamHeader, created_at: float = 0.0, hostname: str = "") -> bytes:
    """LSL's ``<info>`` of a stream: name, type, channel_count, nominal_srate,
    channel_format, source_id, then ``desc`` with ``channels`` and ``rehab``."""
    info = ET.Element("info")
    for tag, text in (("name", header.name), ("type", header.lsl_type), ("channel_count", str(header.channel_count)),
                      ("nominal_srate", repr(float(header.nominal_srate))), ("channel_format", header.channel_format),
                      ("source_id", header.source_id), ("version", "1.1"), ("created_at", repr(float(created_at))),
                      ("uid", f"{header.source_id}#{header.name}"), ("hostname", hostname)):
        _child(info, tag, text)
    desc = _child(info, "desc")
    if header.labels:
        chans = _child(desc, "channels")
        for label, unit, kind in zip(header.labels, header.units, header.kinds or ("",) * len(header.labels)):
            ch = _child(chans, "channel")
            _child(ch, "label", label)
            _child(ch, "unit", unit)
            _child(ch, "type", kind)
    if header.rehab:
        rehab = _child(desc, "rehab")
        for k, v in header.rehab.items():
            _child(rehab, k, v)
        if header.lsl_type in DEVICE_TYPES:
            params = _child(rehab, "params")
            for k, v in header.params.items():
                p = _child(params, "param")
                _child(p, "name", k)
                _child(p, "value", v)
    return _xml(info)


def footer_xml(first: float, last: float, count: int, offsets: Sequence[tuple[float, float]]) -> bytes:
    """A StreamFooter's ``<info>``: first/last time stamp, sample count, clock offsets."""
    info = ET.Element("info")
    _child(info, "first_timestamp", repr(float(first)))
    _child(info, "last_timestamp", repr(float(last)))
    _child(info, "sample_count", str(int(count)))
    offs = _child(info, "clock_offsets")
    for t, v in offsets:
        o = _child(offs, "offset")
        _child(o, "time", repr(float(t)))
        _child(o, "value", repr(float(v)))
    return _xml(info)


class XdfWriter:
    """Chunks into an XDF file, in the order they are written (the file is created).

    ``stream_header(sid, xml)`` once per stream before its samples; ``samples(sid, fmt,
    t, values)``; ``clock_offset(sid, collection_time, offset)``; ``boundary()``;
    ``stream_footer(sid, xml)``; ``close()`` (fsyncs). Usable as a context manager."""

    def __init__(self, path: str | os.PathLike, datetime: str = ""):
        self.path = os.fspath(path)
        self._f: BinaryIO = open(self.path, "xb")
        self._f.write(b"XDF:")
        info = ET.Element("info")
        _child(info, "version", "1.0")
        if datetime:
            _child(info, "datetime", datetime)
        self._chunk(TAG_FILE_HEADER, _xml(info))

    def _chunk(self, tag: int, content: bytes, stream_id: int | None = None) -> None:
        sid = b"" if stream_id is None else struct.pack("<I", stream_id)
        self._f.write(varlen_int(2 + len(sid) + len(content)) + struct.pack("<H", tag) + sid + content)

    def stream_header(self, stream_id: int, xml: bytes) -> None:
        self._chunk(TAG_STREAM_HEADER, xml, stream_id)

    def stream_footer(self, stream_id: int, xml: bytes) -> None:
        self._chunk(TAG_STREAM_FOOTER, xml, stream_id)

    def clock_offset(self, stream_id: int, collection_time: float, offset: float) -> None:
        self._chunk(TAG_CLOCK_OFFSET, struct.pack("<dd", collection_time, offset), stream_id)

    def boundary(self) -> None:
        self._chunk(TAG_BOUNDARY, BOUNDARY_UUID)

    def samples(self, stream_id: int, channel_format: str, t: np.ndarray, values) -> None:
        """One Samples chunk. t: (N,) s on the stream's clock; values: (N, C) numbers
        of ``channel_format``, or N lists of C strings for ``string`` streams."""
        t = np.asarray(t, dtype="<f8").reshape(-1)
        if len(t) == 0:
            return
        if channel_format == "string":
            parts = []
            for stamp, row in zip(t.tolist(), values):
                parts.append(b"\x08" + struct.pack("<d", stamp))
                for text in row:
                    raw = str(text).encode("utf-8")
                    parts.append(varlen_int(len(raw)) + raw)
            body = b"".join(parts)
        else:
            rows = np.asarray(values, dtype=NUMERIC_DTYPES[channel_format]).reshape(len(t), -1)
            rec = np.empty(len(t), dtype=[("n", "u1"), ("t", "<f8"), ("v", rows.dtype, (rows.shape[1],))])
            rec["n"], rec["t"], rec["v"] = 8, t, rows
            body = rec.tobytes()
        self._chunk(TAG_SAMPLES, varlen_int(len(t)) + body, stream_id)

    def flush(self, fsync: bool = False) -> None:
        self._f.flush()
        if fsync:
            os.fsync(self._f.fileno())

    def close(self) -> None:
        if not self._f.closed:
            self.flush(fsync=True)
            self._f.close()

    def __enter__(self) -> "XdfWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
