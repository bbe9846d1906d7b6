"""A patient's sessions over time: history entries, where each session lives, and the
metrics that compare sessions of different length.

``history.jsonl`` (``game.settings.SettingsStore.history_path``) holds one entry a
session (``history_entry``). The entry locates its session folder twice: ``folder`` is
its absolute path, ``folder_in_data`` (when the folder lies in the data folder) its path
relative to the data folder, so that a data folder moved or mounted elsewhere keeps its
links (``locate_session``). ``complete`` is false for a session cut short (Esc during
calibration, the display lost), whose ``reason`` says how.

``session_metrics`` are shares, medians and means per cycle, never sums, so that a
10-minute session and a 2-minute one compare (the score grows with the session's length
and is left out):

- ``proper_share``: proper cycles / judged cycles (unjudged ones left out), 0..1;
- ``median_displacement_m``: median over the judged cycles of each cycle's maximal
  shoulder displacement from the nominal position, m;
- ``time_outside_share``: time the shoulder spent outside the tolerance / duration of the
  judged cycles, 0..1;
- ``accuracy``, ``smoothness``, ``pace``: means of the cycles' scores 0..1
  (``game.scoring``);
- the thresholds in force: ``tolerance_m``, ``fraction_outside``, ``time_outside_s``, and
  the difficulty.
"""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from game.session import JSON_NAME

METRICS = ("proper_share", "median_displacement_m", "time_outside_share", "accuracy", "smoothness", "pace")


def _finite(values) -> np.ndarray:
    v = np.array([math.nan if x is None else float(x) for x in values], dtype=float)
    return v[np.isfinite(v)]


def _mean(values) -> float | None:
    v = _finite(values)
    return float(v.mean()) if v.size else None


def session_metrics(data: dict) -> dict:
    """The session's comparable metrics (see the module text) from its session.json
    content; None where no judged cycle says anything."""
    judged = [c for c in data["cycles"] if c["verdict"] != "unjudged"]
    s = data["settings"]
    disp = _finite(c.get("max_displacement_m") for c in judged)
    span = sum(c["t_end"] - c["t_start"] for c in judged)
    outside = sum(c.get("time_outside_s") or 0.0 for c in judged)
    return {
        "proper_share": sum(c["verdict"] == "proper" for c in judged) / len(judged) if judged else None,
        "median_displacement_m": float(np.median(disp)) if disp.size else None,
        "time_outside_share": outside / span if span > 0 else None,
        "accuracy": _mean(c.get("accuracy") for c in judged),
        "smoothness": _mean(c.get("smoothness") for c in judged),
        "pace": _mean(c.get("pace") for c in judged),
        "tolerance_m": s["tolerance_m"],
        "fraction_outside": s["fraction_outside"],
        "time_outside_s": s["time_outside_s"],
        "difficulty": data.get("difficulty", {}).get("before"),
    }


def history_entry(data: dict, folder: str | os.PathLike, data_dir: str | os.PathLike) -> dict:
    """One line of the patient's history from a session summary written to ``folder``."""
    c = data["counts"]
    folder = Path(folder).resolve()
    try:
        in_data = folder.relative_to(Path(data_dir).resolve()).as_posix()
    except ValueError:  # --out elsewhere: the absolute path only
        in_data = None
    return {"created": data["created"], "level": data["level"]["name"], "cycles": c["cycles"],
            "proper": c["proper"], "compensatory": c["compensatory"], "score": data["score"],
            "success_rate": data["success_rate"], "difficulty": data["difficulty"]["before"],
            "folder": str(folder), "folder_in_data": in_data,
            "duration_s": data["duration_s"] if math.isfinite(data["duration_s"]) else None,
            "complete": data.get("complete", True), "reason": data.get("reason"),
            "metrics": session_metrics(data)}


def locate_session(entry: dict, data_dir: str | os.PathLike) -> Path | None:
    """The session folder of a history entry (one with session.json), or None when it is
    gone: the path relative to the data folder first, then the stored path (relative
    paths of older entries are tried against the data folder, then the working folder)."""
    candidates = []
    if entry.get("folder_in_data"):
        candidates.append(Path(data_dir) / entry["folder_in_data"])
    if entry.get("folder"):
        p = Path(entry["folder"])
        candidates += [p] if p.is_absolute() else [Path(data_dir) / p, p]
    return next((p for p in candidates if (p / JSON_NAME).exists()), None)
