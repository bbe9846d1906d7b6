"""Reprocessing one recording: the tracker and the cycle judge over a recorded session.

``reprocess_recording(path, method, level)`` replays a recording (a folder of
``docs/recording-format.md`` or an XDF file, opened as ``--source replay`` opens it,
streamed from disk), runs the tracker that ``make_tracker`` selects for the recording's
robot kind and ``method`` (as ``play`` and ``evaluate`` select it), feeds every published
state to the therapist's rule (``tracking.compensation.CycleJudge``, default thresholds)
and returns a ``RecordingResult``: the per-cycle verdicts and a short summary. Nothing of
the recording is kept in memory but the verdicts, so a recording of any length is
reprocessed in bounded memory.

The exercise path that segments the cycles: a simulated recording's own (the level and
subject its truth names, as ``evaluate`` places them:
``tracking.evaluation.inertial.sessions.truth_exercise_path``); for a recording without
truth the level ``level`` (default "rectangle") placed from the recorded nominal shoulder
(``Level.path_from_shoulder``). A recording of recorded human motion (no
path) is judged on its truth's repetitions.

The result depends on the recording and the arguments only (no clock, no randomness), so
reprocessing one recording anywhere (another process, another machine of a Dask cluster)
gives the same verdicts bit for bit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tracking.compensation import CompensationThresholds, CycleJudge, CycleVerdict

# the cohort table's columns (``cycle_rows``), in order
COHORT_COLUMNS: tuple[str, ...] = (
    "recording", "subject", "robot_kind", "method", "cycle", "t_start_s", "t_end_s", "verdict", "reason",
    "fraction_outside", "time_outside_s", "longest_outside_s", "max_displacement_m", "usable_fraction", "idle_s")


@dataclass(frozen=True)
class RecordingResult:
    """One reprocessed recording. recording: the path as given; subject: the truth's
    subject, else the recorded source's name; samples: samples replayed; duration_s: from
    the first to the last sample's time; states: states the tracker published, per status
    in ``status_counts``; verdicts: the judged cycles in time order."""

    recording: str
    subject: str
    robot_kind: str
    method: str
    samples: int
    duration_s: float
    states: int
    status_counts: dict[str, int] = field(default_factory=dict)
    verdicts: tuple[CycleVerdict, ...] = ()

    def summary(self) -> dict:
        """The recording's summary (JSON-ready): what was replayed and the verdict counts."""
        counts: dict[str, int] = {}
        for v in self.verdicts:
            counts[v.verdict] = counts.get(v.verdict, 0) + 1
        return {"recording": self.recording, "subject": self.subject, "robot_kind": self.robot_kind,
                "method": self.method, "samples": self.samples, "duration_s": self.duration_s,
                "states": self.states, "status_counts": dict(sorted(self.status_counts.items())),
                "cycles": len(self.verdicts), "verdict_counts": dict(sorted(counts.items())),
                "verdicts": [v.to_dict() for v in self.verdicts]}

    def cycle_rows(self) -> list[list]:
        """The recording's rows of the cohort table (``COHORT_COLUMNS``), one per cycle."""
        return [[self.recording, self.subject, self.robot_kind, self.method, v.index, v.t_start, v.t_end,
                 v.verdict, v.reason, v.fraction_outside, v.time_outside, v.longest_outside, v.max_displacement,
                 v.usable_fraction, v.idle_s] for v in self.verdicts]


def _cycle_path(truth, info, level: str | None):
    """The exercise path of the recording (module docstring), or NO_PATH."""
    from tracking.evaluation.inertial.sessions import truth_exercise_path
    from tracking.level import load_level

    if truth is not None and level is None:
        return truth_exercise_path(truth, info)
    if info.nominal_shoulder is None:
        raise ValueError("the recording's source info has no nominal shoulder to place the exercise path from")
    side = -1.0 if info.arm_side == "left" else 1.0
    return load_level(level or "rectangle").path_from_shoulder(np.asarray(info.nominal_shoulder, dtype=float), side)


def reprocess_recording(path: str, method: str = "default", level: str | None = None) -> RecordingResult:
    """Replay the recording at ``path`` through the tracker ``method`` and the cycle judge
    (module docstring). level: the exercise to segment the cycles with (None: the one the
    recording's truth names, else "rectangle"). Errors (a missing or corrupt recording, a
    method the robot kind has not) raise ValueError/OSError naming the file."""
    from tracking.evaluation.inertial.runs import judge_truth_cycles
    from tracking.evaluation.inertial.sessions import NO_PATH
    from tracking.sources.select import open_source
    from tracking.state import make_tracker

    if not Path(path).exists():
        raise FileNotFoundError(f"{path}: no such recording")
    source = open_source(("replay", str(path)))
    try:
        info, truth = source.info, source.truth
        cycle_path = _cycle_path(truth, info, level)
        tracker = make_tracker(info, None, method)
        thresholds = CompensationThresholds()
        judge = None if cycle_path is NO_PATH else CycleJudge(thresholds, cycle_path)
        kept: list = []  # only for a session without a path (short recorded-motion trials)
        verdicts: list[CycleVerdict] = []
        status: dict[str, int] = {}
        n, states, t_first, t_last = 0, 0, math.nan, math.nan
        try:
            for sample in source:
                n += 1
                t_first = sample.t if n == 1 else t_first
                t_last = sample.t
                st = tracker.push(sample)
                if st is None:
                    continue
                states += 1
                status[str(st.status)] = status.get(str(st.status), 0) + 1
                if judge is None:
                    kept.append(st)
                elif (v := judge.push(st)) is not None:
                    verdicts.append(v)
        finally:
            tracker.close()
        if judge is None:
            verdicts = list(judge_truth_cycles(kept, truth.cycles, thresholds))
        meta = (truth.meta or {}) if truth is not None else {}
        subject = str(meta.get("subject") or info.name or Path(path).name)
        return RecordingResult(str(path), subject, info.robot_kind, method, n,
                               float(t_last - t_first) if n else 0.0, states, status, tuple(verdicts))
    finally:
        source.close()
