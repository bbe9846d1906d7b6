"""A session folder's data on uniform time grids, as the exporters need it.

``load_session_data(folder)`` reads ``session.json`` and ``tracking.csv`` (``game.session``)
and, when the session kept its sensors (``--record``, a live session's ``sensors/``, or
the recording a replay followed), the IMU and cuff samples. Every track is put on a
uniform grid ``t0 + k / rate`` (C3D and BIDS motion files have one rate per file) by
taking the nearest sample within half a period, never interpolating: values stay those
the game logged; a grid time without a sample within half a period is NaN.

Times: s on the samples' clock (that of session.json's cycle times); positions: m in
the robot frame R (x right, y forward away from the patient, z up); IMU: rad/s and
m/s^2 in the sensor frame.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from game.session import CSV_NAME, read_session, read_tracking_csv

# tracked point -> (tracking.csv column prefix, description)
TRACKED_POINTS = {
    "shoulder": ("shoulder", "estimated shoulder (gleno-humeral centre)"),
    "elbow": ("elbow", "estimated elbow"),
    "hand": ("hand", "estimated hand (palm)"),
    "nominal_shoulder": ("nominal", "nominal shoulder set at calibration"),
    "true_shoulder": ("truth_shoulder", "true shoulder of the simulated patient (simulation only)"),
}
CUFF_POINTS = {"wrist_cuff": "wrist cuff (measured by the robot)", "proximal_cuff": "proximal forearm cuff (measured)"}


@dataclass(frozen=True)
class Track:
    """Samples on a uniform grid: t (N,) s, rate Hz, columns name -> (N, 3)."""

    t: np.ndarray
    rate: float
    columns: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass(frozen=True)
class SessionData:
    """session: session.json; points: the tracked points (m, R) at the tracking rate;
    imu: gyr/acc at the IMU rate (None without a sensor recording); cuffs: the robot's
    cuff positions at the robot rate (None without one); recording: its path."""

    folder: Path
    session: dict
    points: Track
    imu: Track | None
    cuffs: Track | None
    recording: Path | None
    descriptions: dict[str, str]

    @property
    def simulated(self) -> bool:
        return "true_shoulder" in self.points.columns

    @property
    def task(self) -> str:
        """The level's name as a BIDS label (letters and digits only)."""
        return "".join(c for c in str(self.session["level"]["name"]) if c.isalnum()) or "exercise"


def uniform_rate(t: np.ndarray, where: str) -> float:
    """The nominal rate (Hz) of samples at times t: 1 / median interval, to 1 mHz."""
    finite = t[np.isfinite(t)]
    dt = np.diff(finite)
    dt = dt[dt > 0]
    if dt.size == 0:
        raise ValueError(f"{where}: expected at least two samples at increasing times, got {finite.size}")
    return float(np.round(1.0 / np.median(dt), 3))


def on_grid(t_src: np.ndarray, values: np.ndarray, t_grid: np.ndarray, rate: float) -> np.ndarray:
    """values (N, C) at t_src resampled to t_grid by the nearest sample within half a
    period (NaN where there is none)."""
    order = np.argsort(t_src, kind="stable")
    ts, vs = t_src[order], values[order]
    i = np.clip(np.searchsorted(ts, t_grid), 1, len(ts) - 1)
    nearer = np.where(np.abs(ts[i - 1] - t_grid) <= np.abs(ts[i] - t_grid), i - 1, i)
    out = vs[nearer].astype(float)
    out[np.abs(ts[nearer] - t_grid) > 0.5 / rate] = np.nan
    return out


def grid(t0: float, t_end: float, rate: float) -> np.ndarray:
    return t0 + np.arange(int(np.floor((t_end - t0) * rate + 1e-6)) + 1) / rate


def find_recording(folder: Path, session: dict) -> Path | None:
    """The sensor recording of a session: ``--record`` (source.recording), the live
    session's ``sensors/``, or the recording a replay followed (source.path)."""
    src = session.get("source", {})
    for candidate in (src.get("recording"), folder / "sensors", src.get("path") if src.get("kind") == "replay" else None):
        if not candidate:
            continue
        path = Path(candidate)
        if (path / "header.json").is_file() or (path.suffix.lower() == ".xdf" and path.is_file()):
            return path
    return None


def _sensor_tracks(recording: Path, t0: float, t_end: float) -> tuple[Track | None, Track | None]:
    from tracking.hal import ImuSample, RobotSample
    from tracking.sources.select import open_source

    source = open_source(["replay", str(recording)])
    imu, robot = [], []
    try:
        for s in source:
            if isinstance(s, ImuSample):
                imu.append((s.t, *s.gyr, *s.acc))
            elif isinstance(s, RobotSample):
                robot.append((s.t, *s.wrist_cuff, *s.proximal_cuff))
    finally:
        source.close()
    tracks = []
    for rows, names in ((imu, ("gyr", "acc")), (robot, ("wrist_cuff", "proximal_cuff"))):
        if len(rows) < 2:
            tracks.append(None)
            continue
        a = np.asarray(rows, dtype=float)
        rate = uniform_rate(a[:, 0], str(recording))
        t = grid(t0, t_end, rate)
        v = on_grid(a[:, 0], a[:, 1:], t, rate)
        tracks.append(Track(t, rate, {names[0]: v[:, 0:3], names[1]: v[:, 3:6]}))
    return tracks[0], tracks[1]


def load_session_data(folder: str | Path) -> SessionData:
    """The session in ``folder`` (session.json, tracking.csv, the sensor recording if
    kept). Raises FileNotFoundError / ValueError naming the file."""
    folder = Path(folder)
    session = read_session(folder)
    csv_path = folder / CSV_NAME
    if not csv_path.is_file():
        raise FileNotFoundError(f"{csv_path}: no tracking.csv in this session folder")
    cols = read_tracking_csv(csv_path)
    t_src = cols["t"]
    rate = uniform_rate(t_src, str(csv_path))
    t = grid(float(t_src[0]), float(t_src[-1]), rate)
    points = {}
    for name, (prefix, _) in TRACKED_POINTS.items():
        names = [f"{prefix}_{a}" for a in "xyz"]
        if not all(n in cols for n in names):
            continue
        xyz = np.column_stack([cols[n] for n in names])
        if name == "true_shoulder" and not np.isfinite(xyz).any():
            continue  # not a simulation
        points[name] = on_grid(t_src, xyz, t, rate)
    recording = find_recording(folder, session)
    imu = cuffs = None
    if recording is not None:
        imu, cuffs = _sensor_tracks(recording, float(t[0]), float(t[-1]))
    descriptions = {k: d for k, (_, d) in TRACKED_POINTS.items()} | CUFF_POINTS
    return SessionData(folder, session, Track(t, rate, points), imu, cuffs, recording, descriptions)
