"""Marker trajectories and their file formats: Vicon Nexus CSV, OpenSim TRC, C3D.

A ``MarkerTrajectories`` holds one trial: marker names, frame rate and positions in metres
in the laboratory frame of the file, NaN where a marker was not seen. Readers convert the
file's length unit (mm, cm or m) to metres; writers write millimetres.

Formats:
- Vicon Nexus "Trajectories" CSV: line 1 ``Trajectories``, line 2 the rate, line 3 the
  marker names (``Subject:NAME`` every third column from column 3), line 4 ``Frame,Sub
  Frame,X,Y,Z,...``, line 5 the units, then one row a frame; an empty cell is a marker not
  seen; a UTF-8 byte-order mark may precede line 1.
- OpenSim TRC (``PathFileType 4 (X/Y/Z)``): tab-separated; a header of three lines
  (file type, the keys ``DataRate CameraRate NumFrames NumMarkers Units OrigDataRate
  OrigDataStartFrame OrigNumFrames`` and their values), the marker names (every third
  column from column 3), the coordinate labels ``X1 Y1 Z1 ...``, then ``Frame# Time x y z
  ...``; an empty cell is a marker not seen.
- C3D (read and written by ezc3d): POINT:LABELS, POINT:RATE, POINT:UNITS; points with a
  negative residual are not seen.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

UNIT_TO_M = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}


@dataclass(frozen=True)
class MarkerTrajectories:
    """One trial. names: marker names (the subject prefix ``Subject:`` removed).
    rate_hz: frames per second. positions: (F, M, 3) m, laboratory frame of the file, NaN
    where unseen. source: the file it came from (for messages)."""

    names: tuple[str, ...]
    rate_hz: float
    positions: np.ndarray
    source: str = ""

    def __post_init__(self) -> None:
        p = np.asarray(self.positions, dtype=float)
        if p.ndim != 3 or p.shape[1:] != (len(self.names), 3):
            raise ValueError(f"{self.source or 'marker trajectories'}: positions: expected shape "
                             f"(frames, {len(self.names)}, 3), got {p.shape}")
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"{self.source or 'marker trajectories'}: rate: expected a positive number of "
                             f"frames per second, got {self.rate_hz!r}")
        if len(set(self.names)) != len(self.names):
            dup = sorted({n for n in self.names if self.names.count(n) > 1})
            raise ValueError(f"{self.source or 'marker trajectories'}: marker names appear twice: {dup}")
        object.__setattr__(self, "positions", p)

    @property
    def n_frames(self) -> int:
        return self.positions.shape[0]

    @property
    def t(self) -> np.ndarray:
        """(F,) s from the first frame."""
        return np.arange(self.n_frames) / self.rate_hz

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"{self.source}: no marker {name!r}; the file has {list(self.names)}") from None

    def marker(self, name: str) -> np.ndarray:
        """(F, 3) m, NaN where unseen."""
        return self.positions[:, self.index(name)]


def _strip_prefix(name: str) -> str:
    return name.split(":")[-1].strip()


def _number(cell: str, where: str) -> float:
    if cell.strip() == "":
        return math.nan
    try:
        return float(cell)
    except ValueError:
        raise ValueError(f"{where}: expected a number or an empty cell, got {cell!r}") from None


def _unit_scale(unit: str, where: str) -> float:
    u = unit.strip().lower()
    if u not in UNIT_TO_M:
        raise ValueError(f"{where}: unit {unit!r}: expected one of {sorted(UNIT_TO_M)}")
    return UNIT_TO_M[u]


def _rows_to_positions(rows: list[list[str]], first_col: int, n_markers: int, path: Path, first_line: int) -> np.ndarray:
    width = first_col + 3 * n_markers
    out = np.full((len(rows), n_markers, 3), np.nan)
    for i, row in enumerate(rows):
        cells = (row + [""] * width)[:width]
        where = f"{path}: line {first_line + i}"
        out[i] = np.array([_number(c, where) for c in cells[first_col:]]).reshape(n_markers, 3)
    return out


def read_vicon_csv(path: str | Path) -> MarkerTrajectories:
    """A Vicon Nexus "Trajectories" CSV export (module docstring)."""
    path = Path(path)
    with open(path, encoding="utf-8-sig", newline="") as f:
        rows = list(csv.reader(f))
    if len(rows) < 5 or rows[0][:1] != ["Trajectories"]:
        raise ValueError(f"{path}: not a Vicon Nexus Trajectories CSV (line 1 must be 'Trajectories')")
    rate = _number(rows[1][0] if rows[1] else "", f"{path}: line 2 (rate)")
    names = tuple(_strip_prefix(n) for n in rows[2][2::3] if n.strip())
    units = {u.strip() for u in rows[4][2:2 + 3 * len(names)] if u.strip()}
    if len(units) != 1:
        raise ValueError(f"{path}: line 5: expected one length unit for every column, got {sorted(units)}")
    data = [r for r in rows[5:] if r and r[0].strip()]
    pos = _rows_to_positions(data, 2, len(names), path, 6) * _unit_scale(units.pop(), f"{path}: line 5")
    return MarkerTrajectories(names, rate, pos, str(path))


def read_trc(path: str | Path) -> MarkerTrajectories:
    """An OpenSim TRC file (module docstring)."""
    path = Path(path)
    with open(path, encoding="utf-8-sig", newline="") as f:
        rows = [line.rstrip("\r\n").split("\t") for line in f]
    if len(rows) < 5 or not rows[0][0].startswith("PathFileType"):
        raise ValueError(f"{path}: not a TRC file (line 1 must start with 'PathFileType')")
    header = dict(zip([k.strip() for k in rows[1]], [v.strip() for v in rows[2]]))
    for key in ("DataRate", "NumMarkers", "Units"):
        if key not in header:
            raise ValueError(f"{path}: line 2: missing {key!r}")
    names = tuple(_strip_prefix(n) for n in rows[3][2::3] if n.strip())
    if len(names) != int(header["NumMarkers"]):
        raise ValueError(f"{path}: line 4 names {len(names)} markers, NumMarkers says {header['NumMarkers']}")
    data = [r for r in rows[5:] if r and r[0].strip()]
    pos = _rows_to_positions(data, 2, len(names), path, 6) * _unit_scale(header["Units"], f"{path}: Units")
    return MarkerTrajectories(names, _number(header["DataRate"], f"{path}: DataRate"), pos, str(path))


def write_trc(traj: MarkerTrajectories, path: str | Path) -> Path:
    """Write ``traj`` as an OpenSim TRC file in millimetres; unseen markers as empty cells."""
    path = Path(path)
    n, m = traj.n_frames, len(traj.names)
    lines = [f"PathFileType\t4\t(X/Y/Z)\t{path.name}",
             "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
             f"{traj.rate_hz:g}\t{traj.rate_hz:g}\t{n}\t{m}\tmm\t{traj.rate_hz:g}\t1\t{n}",
             "Frame#\tTime\t" + "\t\t\t".join(traj.names) + "\t\t",
             "\t\t" + "\t".join(f"{a}{k + 1}" for k in range(m) for a in "XYZ")]
    mm = traj.positions * 1e3
    for i in range(n):
        cells = ["" if not np.isfinite(v) else repr(float(v)) for v in mm[i].ravel()]
        lines.append(f"{i + 1}\t{i / traj.rate_hz!r}\t" + "\t".join(cells))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def read_c3d(path: str | Path) -> MarkerTrajectories:
    """A C3D file's 3-D points (ezc3d)."""
    import ezc3d  # optional heavy import: only C3D users pay for it

    path = Path(path)
    try:
        c3d = ezc3d.c3d(str(path))
    except Exception as e:  # ezc3d raises bare RuntimeErrors without the path
        raise ValueError(f"{path}: not a readable C3D file ({e})") from None
    point = c3d["parameters"]["POINT"]
    names = tuple(_strip_prefix(n) for n in point["LABELS"]["value"])
    units = point["UNITS"]["value"][0] if "UNITS" in point and point["UNITS"]["value"] else "mm"
    xyz = np.asarray(c3d["data"]["points"], dtype=float)[:3]  # (3, M, F)
    pos = np.transpose(xyz, (2, 1, 0)) * _unit_scale(units, f"{path}: POINT:UNITS")
    residuals = c3d["data"]["meta_points"]["residuals"] if "meta_points" in c3d["data"] else None
    if residuals is not None:
        pos[np.transpose(np.asarray(residuals)[0]) < 0] = np.nan
    return MarkerTrajectories(names, float(point["RATE"]["value"][0]), pos, str(path))


def write_c3d(traj: MarkerTrajectories, path: str | Path) -> Path:
    """Write ``traj`` as a C3D file in millimetres (ezc3d); unseen markers get residual -1."""
    import ezc3d

    path = Path(path)
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [float(traj.rate_hz)]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = tuple(traj.names)
    c3d.add_parameter("POINT", "UNITS", ["mm"])
    points = np.ones((4, len(traj.names), traj.n_frames))
    points[:3] = np.transpose(traj.positions * 1e3, (2, 1, 0))
    c3d["data"]["points"] = points
    c3d.write(str(path))
    return path


READERS = {".csv": read_vicon_csv, ".trc": read_trc, ".c3d": read_c3d}


def read_trajectories(path: str | Path) -> MarkerTrajectories:
    """Read a marker file by its suffix (.csv Vicon Nexus, .trc OpenSim, .c3d)."""
    path = Path(path)
    reader = READERS.get(path.suffix.lower())
    if reader is None:
        raise ValueError(f"{path}: unknown marker file type {path.suffix!r}; expected one of {sorted(READERS)}")
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such marker file")
    return reader(path)
