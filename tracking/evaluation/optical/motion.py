"""``evaluate optical --motion``: the optical tracker's pipelines on recorded human motion
(docs/real-motion.md): the simulated exoskeleton follows the recorded arm (a left arm
mirrored into the right-arm exoskeleton), its cameras render the markers on it, and every
method runs over the same frames (``evaluate_methods``). Figures per session (arm), per
trial and pooled, with the keys of ``evaluate optical --source``."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tracking.evaluation.optical.errors import pipeline_errors, rms
from tracking.evaluation.optical.recording import RecordingResult, evaluate_methods

METHODS = ("default", "paper", "exoskeleton-angles")


@dataclass(frozen=True)
class TrialFigures:
    """One trial (a truth cycle) of one method: times s, its label, arm position RMS mm and
    orientation RMS deg in the m0 frame, share of estimates with a pose."""

    index: int
    t_start: float
    t_end: float
    label: str
    arm_position_rms_mm: float
    arm_orientation_rms_deg: float
    valid_fraction: float


@dataclass(frozen=True)
class MotionSession:
    """One arm's session: its name, per method the recording figures and the per-trial ones."""

    name: str
    results: dict[str, RecordingResult]
    trials: dict[str, list[TrialFigures]]


def _trial_figures(history, truth, method: str) -> list[TrialFigures]:
    out = []
    for c in truth.cycles:
        part = [h for h in history if c.t_start <= h.t < c.t_end]
        if not part:
            continue
        r = pipeline_errors(part, truth, exo=method == "exoskeleton-angles")
        out.append(TrialFigures(c.index, c.t_start, c.t_end, c.label, 1000 * rms(r.e_pos),
                                float(np.degrees(rms(r.e_ori))), r.valid_fraction))
    return out


def evaluate_session(source, name: str, methods=METHODS) -> MotionSession:
    """Every method over one recorded-motion exoskeleton source against its own truth."""
    histories: dict = {}
    results = evaluate_methods(source, source.truth, methods, keep=histories, truth_meta=source.truth_meta())
    trials = {m: _trial_figures(histories[m], source.truth, m) for m in methods}
    return MotionSession(name, results, trials)


def pooled(sessions: list[MotionSession]) -> dict[str, dict]:
    """Per method, RMS over every session's estimates with a pose (weighted by their count)."""
    out = {}
    for m in sessions[0].results:
        rs = [s.results[m] for s in sessions]
        n = np.array([r.estimates_with_pose for r in rs], dtype=float)

        def pool(values) -> float:
            v = np.array(values, dtype=float)
            ok = np.isfinite(v) & (n > 0)
            return float(np.sqrt(np.sum(n[ok] * v[ok] ** 2) / np.sum(n[ok]))) if ok.any() else float("nan")

        out[m] = {"arm_position_rms_mm": pool([r.arm_position_rms_mm for r in rs]),
                  "arm_orientation_rms_deg": pool([r.arm_orientation_rms_deg for r in rs]),
                  "marker_rms_mm": {"m0": pool([r.marker_rms_mm.m0 for r in rs]),
                                    "m1": pool([r.marker_rms_mm.m1 for r in rs])},
                  "gh_rms_deg": [pool([r.gh_rms_deg[i] for r in rs]) for i in range(3)],
                  "estimates": int(sum(r.estimates for r in rs)),
                  "estimates_with_pose": int(n.sum()),
                  "valid_fraction": float(n.sum() / max(sum(r.estimates for r in rs), 1))}
    return out


def as_json(sessions: list[MotionSession]) -> dict:
    """The JSON of ``evaluate optical --motion``: per session (arm) and method the keys of
    ``evaluate optical --source`` plus ``per_trial``; ``pooled`` per method."""
    return {"sessions": {s.name: {m: {**r.as_dict(), "per_trial": [t.__dict__ for t in s.trials[m]]}
                                  for m, r in s.results.items()} for s in sessions},
            "pooled": pooled(sessions)}
