"""Session files: ``session.json`` and ``tracking.csv`` in one session folder.

session.json (format "rehab-game-session/1"): the settings used, the level, the source,
per-cycle records (times s, verdict, reason, time outside s, fraction outside, maximal
displacement m, scores, points; in simulation the truth label beside each verdict), the
counts, the total score, the difficulty before/after, and the screenshots taken.

tracking.csv: one row per published TrackingState: t s, status, flags ("|"-joined),
shoulder / nominal / elbow / hand xyz in the robot frame (m), displacement m, inside,
warning, cycle index; in simulation the true shoulder xyz beside it (truth_* columns,
never used by the game).
"""
from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from tracking.io import atomic
from tracking.io.table import read_table
from game.i18n import _, number, status_word

FORMAT = "rehab-game-session/1"
CSV_NAME = "tracking.csv"
JSON_NAME = "session.json"
CSV_COLUMNS = (
    ["t", "status", "flags"]
    + [f"shoulder_{a}" for a in "xyz"] + [f"nominal_{a}" for a in "xyz"]
    + [f"elbow_{a}" for a in "xyz"] + [f"hand_{a}" for a in "xyz"]
    + ["displacement", "inside", "warning", "cycle"]
    + [f"truth_shoulder_{a}" for a in "xyz"] + ["truth_displacement"]
)
TEXT_COLUMNS = ("status", "flags")


def _xyz(v) -> list[float]:
    return [math.nan] * 3 if v is None else [float(x) for x in v]


class TrackingLog:
    """Streams TrackingState rows into tracking.csv, buffered: written out every
    ``flush_every`` rows or ``flush_s`` s of state time, whichever comes first, so a
    crash loses at most about the last second (a torn last line is possible)."""

    def __init__(self, path: str | os.PathLike, flush_every: int = 250, flush_s: float = 1.0):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # private like every file of a session (tracking.io.atomic.PRIVATE): patient data
        self._fh = open(os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, atomic.PRIVATE), "w", newline="",
                        encoding="utf-8")
        self._writer = csv.writer(self._fh)
        self._writer.writerow(CSV_COLUMNS)
        self._fh.flush()
        self._rows: list[list] = []
        self.flush_every = flush_every
        self.flush_s = flush_s
        self._t_flushed: float | None = None

    def add(self, state, displacement: float | None, inside: bool, warning: bool, cycle: int,
            truth_shoulder: np.ndarray | None = None) -> None:
        truth_d = math.nan
        if truth_shoulder is not None and state.nominal_shoulder is not None:
            truth_d = float(np.linalg.norm(np.asarray(truth_shoulder) - state.nominal_shoulder))
        row = ([f"{state.t:.4f}", state.status, "|".join(state.flags)]
               + _xyz(state.shoulder) + _xyz(state.nominal_shoulder) + _xyz(state.elbow) + _xyz(state.hand)
               + [math.nan if displacement is None else displacement, int(inside), int(warning), cycle]
               + _xyz(truth_shoulder) + [truth_d])
        self._rows.append(row)
        if self._t_flushed is None:
            self._t_flushed = state.t
        if len(self._rows) >= self.flush_every or state.t - self._t_flushed >= self.flush_s:
            self.flush()
            self._t_flushed = state.t

    def flush(self) -> None:
        self._writer.writerows([[_fmt(v) for v in r] for r in self._rows])
        self._rows.clear()
        self._fh.flush()

    def close(self) -> None:
        """Write out what is buffered and close the file; the file is closed even when the
        write fails (a full disk: the OSError is raised after closing)."""
        if self._fh.closed:
            return
        try:
            self.flush()
        finally:
            try:
                self._fh.close()
            except OSError:  # its own flush of what could not be written: the error is raised above
                pass


def _fmt(v: Any) -> Any:
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.5f}"
    return v


def read_tracking_csv(path: str | os.PathLike, columns: Iterable[str] = CSV_COLUMNS) -> dict[str, np.ndarray]:
    """Columns of tracking.csv (``columns``, of ``CSV_COLUMNS``; all by default) as arrays:
    numbers as float with NaN for empty cells, status and flags as str arrays. A torn last
    line (a crash) is dropped with a warning; any other defect raises a ValueError naming
    the file, the line and the field (``tracking.io.table.read_table``)."""
    columns = tuple(columns)
    unknown = sorted(set(columns) - set(CSV_COLUMNS))
    if unknown:
        raise ValueError(f"read_tracking_csv: no column(s) {unknown} in {CSV_NAME}; expected some of {CSV_COLUMNS}")
    numbers = tuple(c for c in columns if c not in TEXT_COLUMNS)
    cols = read_table(Path(path), (), optional=numbers, text=tuple(c for c in TEXT_COLUMNS if c in columns))
    return {name: cols[name] for name in columns}


def writable_folder(path: Path, what: str) -> Path:
    """``path`` created (with its parents) and checked writable by writing a probe file;
    else a ValueError naming ``what`` (the option), the folder and why, before anything of
    the session is opened."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except FileExistsError:
        raise ValueError(f"{what} {path}: is a file; expected a folder for the session") from None
    except NotADirectoryError:
        raise ValueError(f"{what} {path}: a part of the path is a file, not a folder") from None
    except OSError as exc:
        raise ValueError(f"{what} {path}: cannot write there ({exc.strerror or exc})") from None
    return path


def write_json_atomic(path: str | os.PathLike, data: dict) -> Path:
    """Write ``data`` as JSON atomically (``tracking.io.atomic``), non-finite numbers as null."""
    return atomic.write_json_atomic(path, _jsonable(data))


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return None if not math.isfinite(f) else f
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def read_session(folder: str | os.PathLike) -> dict:
    path = Path(folder) / JSON_NAME
    if not path.exists():
        raise FileNotFoundError(f"{path}: no session.json in this folder")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from None
    if data.get("format") != FORMAT:
        raise ValueError(f"{path}: field 'format': expected {FORMAT!r}, got {data.get('format')!r}")
    for key in ("cycles", "counts", "settings"):
        if key not in data:
            raise ValueError(f"{path}: missing field {key!r}")
    return data


def counts(cycles: Iterable[dict]) -> dict:
    """Verdict counts, and in simulation the truth counts and the agreement."""
    cycles = list(cycles)
    out: dict[str, Any] = {
        "cycles": len(cycles),
        "proper": sum(c["verdict"] == "proper" for c in cycles),
        "compensatory": sum(c["verdict"] == "compensatory" for c in cycles),
        "unjudged": sum(c["verdict"] == "unjudged" for c in cycles),
    }
    labelled = [c for c in cycles if c.get("truth_label")]
    if labelled:
        truth = {k: sum(c["truth_label"] == k for c in labelled) for k in ("proper", "compensatory", "transition")}
        judged = [c for c in labelled if c["truth_label"] in ("proper", "compensatory") and c["verdict"] != "unjudged"]
        out["truth"] = truth
        out["agreement"] = {
            "judged_against_truth": len(judged),  # unjudged cycles are not compared
            "correct": sum(c["verdict"] == c["truth_label"] for c in judged),
            "transition_proper": sum(c["truth_label"] == "transition" and c["verdict"] == "proper" for c in labelled),
            "transition_compensatory": sum(c["truth_label"] == "transition" and c["verdict"] == "compensatory"
                                           for c in labelled),
        }
    return out


def no_cycles_reason(data: dict, cols: dict | None = None) -> str | None:
    """Why a session has no cycles to show ("calibration not completed: ..."), or None when
    it has cycles. data: the session.json content; cols: its tracking.csv columns
    (``read_tracking_csv``), if read (the span and last status of the states), else the
    calibration record alone. In the session's language (``game.i18n``)."""
    if data["cycles"]:
        return None
    cols = cols or {}
    cal = data.get("calibration") or {}
    n = len(cols.get("t", ()))
    span = float(cols["t"][-1] - cols["t"][0]) if n > 1 else 0.0
    if data.get("calibration_s") is None:
        if cal.get("problem"):  # converged, but against a set-up that cannot be right
            why = _("the calibration is implausible ({problem}); check the device's set-up and calibrate "
                    "again").format(problem=cal["problem"])
        elif n == 0 and not cal.get("states"):
            why = _("the tracker published no state at all (no sensor data reached the game)")
        elif cal.get("step") == "hold" and not data.get("nominal_shoulder"):
            why = _("step 1 (sit upright, hold still) did not finish: {hold} s of the hold, no shoulder estimate to "
                    "set the nominal position").format(hold=number(cal.get("hold_s", span), 1))
        else:
            status = cal.get("last_status") or (str(cols["status"][-1]) if n and "status" in cols else "?")
            why = _("step 2 (keep moving) did not finish: tracking never reported OK in {move} s (last status "
                    "'{status}', progress {progress} %)").format(
                move=number(cal.get("move_s", span), 1), status=status_word(status),
                progress=number(100 * float(cal.get("progress", 0.0)), 0))
        return _("No cycles: calibration not completed - {why}.").format(why=why)
    return _("No cycles: calibration completed after {cal} s, but the session ended after {play} s of play, before "
             "the first complete cycle.").format(cal=number(data["calibration_s"], 1),
                                                 play=number(data.get("duration_s", 0.0), 1))


def match_truth(t_start: float, t_end: float, truth_cycles: list) -> Any | None:
    """The truth cycle (a ``Cycle`` of the simulation's truth: t_start, t_end s, label) overlapping [t_start, t_end)
    the most, or None when none overlaps by at least half of it."""
    best, best_overlap = None, 0.0
    for c in truth_cycles:
        overlap = min(t_end, c.t_end) - max(t_start, c.t_start)
        if overlap > best_overlap:
            best, best_overlap = c, overlap
    if best is None or best_overlap < 0.5 * (t_end - t_start):
        return None
    return best
