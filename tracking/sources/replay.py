"""Replay source: reads a recording folder (``tracking.sources.recorder``) back.

The samples come out in the order the recorded source yielded them (column ``seq``),
which for a well-behaved source is time order; a recording of a faulty source replays
its faults (repeated or reordered timestamps) exactly as they happened.

Compatibility rule (``docs/recording-format.md``): this reader reads every format version
up to ``FORMAT_VERSION`` and refuses newer ones with a clear error. Columns are found by
name, so columns or streams added later without a version change are ignored by older
readers; a change of meaning, unit or layout of an existing column raises the version.

Memory: the sensor streams are read from disk block by block as they are replayed
(``tracking.io.table.TableFile``, a few MiB at a time), so a recording of any length
replays in bounded memory; the camera index is read when the source is opened and the
frames one at a time.

Errors: a torn last line (no final newline, what a SIGKILL mid-write leaves) is dropped
with a ``TornRecordingWarning`` when the source is opened (``tracking.io.table``); the
header, the columns and the camera index are checked then too. A defect in a stream's
lines (bad field, wrong field count, decreasing ``seq``) raises ``ValueError`` naming the
file, the line and the field when the replay reaches its block, after every sample before
it was given (so what was replayed so far is kept by whoever consumes it).
"""
from __future__ import annotations

import heapq
import os
import warnings
from functools import cached_property
from pathlib import Path
from typing import Iterator

import numpy as np

from tracking.hal import CameraFrame, ExoSample, ImuSample, RobotSample, Sample, SourceInfo, SourceTruth
from tracking.io.header import read_format_header
from tracking.io.table import TableFile, TornRecordingWarning, read_table
from tracking.sources.recorder import (CAMERA_COLUMNS, FORMAT_NAME, FORMAT_VERSION, HEADER_FILE, IMU_COLUMNS,
                                       ROBOT_COLUMNS, ROBOT_OPTIONAL)
from tracking.truth.folder import read_source_truth


SAMPLE_TYPE_NAMES = ("ImuSample", "RobotSample", "ExoSample", "CameraFrame")


def _read_header(root: Path) -> dict:
    hpath = root / HEADER_FILE
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: no such recording folder")
    if not hpath.exists():
        raise ValueError(f"{hpath}: missing: {root} is not a recording (expected a {HEADER_FILE})")
    header = read_format_header(hpath, FORMAT_NAME, FORMAT_VERSION, "recording format")
    streams = header.get("streams")
    if not isinstance(streams, dict):
        raise ValueError(f"{hpath}: field 'streams': expected an object of stream entries, got {streams!r}")
    for key, entry in streams.items():
        if not isinstance(entry, dict) or entry.get("type") not in SAMPLE_TYPE_NAMES or "file" not in entry:
            raise ValueError(f"{hpath}: streams[{key!r}]: expected an entry with 'type' in {SAMPLE_TYPE_NAMES} "
                             f"and 'file', got {entry!r}")
        if entry["type"] == "CameraFrame" and "data_file" not in entry:
            raise ValueError(f"{hpath}: streams[{key!r}]: camera stream without 'data_file'")
    return header


def _file(root: Path, entry: dict, field: str, key: str) -> Path:
    name = str(entry[field])
    path = root / name
    if Path(name).name != name or not path.is_file():
        raise ValueError(f"{root / HEADER_FILE}: streams[{key!r}].{field}: {name!r} is missing from the recording")
    return path


class _Stream:
    """One recorded stream; yields (seq, sample). The sensor streams are read block by
    block as they are replayed (``tracking.io.table.TableFile``: memory bounded whatever
    the recording's length), the camera index whole when opened (one short line a frame;
    the frames themselves are read one at a time from the data file)."""

    def __init__(self, root: Path, key: str, entry: dict, info: SourceInfo):
        self.key = key
        self.kind = entry["type"]
        self.name = str(entry.get("stream", key))
        self.path = _file(root, entry, "file", key)
        if self.kind == "ImuSample":
            self.table = TableFile(self.path, IMU_COLUMNS, integer=("seq",), stacklevel=4)
        elif self.kind == "RobotSample":
            opt = ROBOT_OPTIONAL["rope_length"] + ROBOT_OPTIONAL["deflection"]
            self.table = TableFile(self.path, ROBOT_COLUMNS[:11], opt, integer=("seq",), stacklevel=4)
        elif self.kind == "ExoSample":
            names = tuple(entry.get("columns", ()))[2:]
            if not names:
                raise ValueError(f"{root / HEADER_FILE}: streams[{key!r}].columns: expected seq,t and joint names")
            self.joint_names = names
            self.table = TableFile(self.path, ("seq", "t") + names, integer=("seq",), stacklevel=4)
        else:
            self.cols = read_table(self.path, CAMERA_COLUMNS, integer=("seq", "offset", "height", "width"))
            self.camera_id = str(entry.get("camera_id", key.split("_", 1)[-1]))
            self.data_path = _file(root, entry, "data_file", key)
            self._check_frames()

    def _robot_groups(self, first_line: int, c: dict[str, np.ndarray]) -> None:
        """Mark per line whether the rope lengths / deflections are absent (``<group>__none``);
        a group half empty on a line is an error naming it."""
        for group, names in ROBOT_OPTIONAL.items():
            masks = np.stack([c.get(n + "__empty", np.zeros(len(c["seq"]), bool)) for n in names])
            mixed = np.flatnonzero(masks.any(axis=0) & ~masks.all(axis=0))
            if mixed.size:
                raise ValueError(f"{self.path}:{int(mixed[0]) + first_line}: {group} fields {','.join(names)}: "
                                 f"expected all numbers or all empty")
            c[group + "__none"] = masks[0]

    def _check_frames(self) -> None:
        off = self.cols["offset"].astype(np.int64)
        h = self.cols["height"].astype(np.int64)
        w = self.cols["width"].astype(np.int64)
        if (h <= 0).any() or (w <= 0).any():
            i = int(np.flatnonzero((h <= 0) | (w <= 0))[0])
            raise ValueError(f"{self.path}:{i + 2}: expected a positive frame size, got {h[i]}x{w[i]}")
        size = h * w * 7  # 3 bytes rgb + 4 bytes depth per pixel
        expected = np.concatenate([[0], np.cumsum(size)[:-1]])
        bad = np.flatnonzero(off != expected)
        if bad.size:
            i = int(bad[0])
            raise ValueError(f"{self.path}:{i + 2}: field 'offset': expected {expected[i]} "
                             f"(frames are stored back to back), got {off[i]}")
        end = off + size
        have = os.path.getsize(self.data_path)
        torn = np.flatnonzero(end > have)
        if torn.size:
            warnings.warn(f"{self.data_path}: {torn.size} last frame(s) cut off (torn write); dropped",
                          TornRecordingWarning, stacklevel=3)
            keep = slice(0, int(torn[0]))
            self.cols = {k: v[keep] for k, v in self.cols.items()}
        self.size = size[: len(self.cols["seq"])]

    def __len__(self) -> int:
        return len(self.cols["seq"]) if self.kind == "CameraFrame" else self.table.rows

    def __iter__(self) -> Iterator[tuple[int, Sample]]:
        if self.kind == "CameraFrame":
            yield from self._frames()
            return
        for first_line, c in self.table.blocks():
            yield from self._samples(first_line, c)

    def _samples(self, first_line: int, c: dict[str, np.ndarray]) -> Iterator[tuple[int, Sample]]:
        seq = c["seq"].astype(np.int64).tolist()
        t = c["t"].tolist()
        name = self.name
        if self.kind == "ImuSample":
            gyr = np.column_stack([c["gyr_x"], c["gyr_y"], c["gyr_z"]])
            acc = np.column_stack([c["acc_x"], c["acc_y"], c["acc_z"]])
            for i in range(len(seq)):
                yield seq[i], ImuSample(t[i], gyr[i].copy(), acc[i].copy(), stream=name)
        elif self.kind == "RobotSample":
            self._robot_groups(first_line, c)
            pos = np.column_stack([c[n] for n in ROBOT_COLUMNS[2:11]]).reshape(-1, 3, 3)
            rope = np.column_stack([c[n] for n in ROBOT_OPTIONAL["rope_length"]])
            defl = np.column_stack([c[n] for n in ROBOT_OPTIONAL["deflection"]]).reshape(-1, 2, 2)
            no_rope, no_defl = c["rope_length__none"], c["deflection__none"]
            for i in range(len(seq)):
                p = pos[i].copy()
                yield seq[i], RobotSample(t[i], p[0], p[1], p[2],
                                          None if no_rope[i] else rope[i].copy(),
                                          None if no_defl[i] else defl[i].copy(), stream=name)
        else:
            joints = np.column_stack([c[n] for n in self.joint_names])
            for i in range(len(seq)):
                yield seq[i], ExoSample(t[i], joints[i].copy(), stream=name)

    def _frames(self) -> Iterator[tuple[int, Sample]]:
        c = self.cols
        seq = c["seq"].astype(np.int64).tolist()
        t = c["t"].tolist()
        name = self.name
        off = c["offset"].astype(np.int64).tolist()
        h = c["height"].astype(np.int64).tolist()
        w = c["width"].astype(np.int64).tolist()
        with open(self.data_path, "rb") as f:
            for i in range(len(seq)):
                f.seek(off[i])
                n_rgb = h[i] * w[i] * 3
                blob = f.read(n_rgb + h[i] * w[i] * 4)
                rgb = np.frombuffer(blob[:n_rgb], dtype=np.uint8).reshape(h[i], w[i], 3).copy()
                depth = np.frombuffer(blob[n_rgb:], dtype="<f4").reshape(h[i], w[i]).astype(np.float32)
                yield seq[i], CameraFrame(t[i], self.camera_id, rgb, depth, stream=name)


class ReplaySource:
    """SensorSource over a recording folder. ``info`` is the recorded SourceInfo;
    ``header`` the parsed header.json; ``counts`` the samples per stream key."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.header = _read_header(self.path)
        self.info = SourceInfo.from_dict(self.header.get("source", {}), where=str(self.path / HEADER_FILE))
        self._streams = [_Stream(self.path, key, entry, self.info) for key, entry in self.header["streams"].items()]
        self.counts = {s.key: len(s) for s in self._streams}

    @cached_property
    def truth(self) -> SourceTruth | None:
        """The simulation's ground truth when the recording holds one (``DIR/truth/`` of an
        end-effector session or ``DIR/optical_truth/`` of an exoskeleton one, as ``simulate``
        and ``record --source sim`` write them), else None. Never in the samples; read on
        first use."""
        return read_source_truth(self.path)

    def __iter__(self) -> Iterator[Sample]:
        for _, sample in heapq.merge(*self._streams, key=lambda item: item[0]):
            yield sample

    def close(self) -> None:
        pass
