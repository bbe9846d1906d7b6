"""One exoskeleton recording (or any exoskeleton source) through the online tracker of a
method (``tracking.state.make_tracker``), compared with its optical truth by the same error
computation as the full evaluation (``pipeline_errors``)."""
from __future__ import annotations

import os
import time
from dataclasses import asdict, dataclass, replace

import numpy as np

from tracking.evaluation.optical.errors import pipeline_errors, rms
from tracking.evaluation.optical.runs import CalibrationReport, calibrate
from tracking.evaluation.reference import MarkerRms


@dataclass(frozen=True)
class RecordingResult:
    """The figures of one source (mm, deg): its name, the method, the truth's meta, the
    estimates (all, with a pose), the fraction with a pose, estimates without a truth sample,
    marker m0 / m1 position RMS in E, arm position and orientation RMS in the m0 frame, GH
    angle RMS (alpha, beta, gamma), the states' statuses and flags as counts, the tracker's
    seconds and its speed against real time; for a recording its folder and, with
    ``--calibration sim``, the calibration report."""

    source: str
    method: str
    truth: dict
    estimates: int
    estimates_with_pose: int
    valid_fraction: float
    unmatched_estimates: int
    marker_rms_mm: MarkerRms
    arm_position_rms_mm: float
    arm_orientation_rms_deg: float
    gh_rms_deg: list[float]
    status: dict[str, int]
    flags: dict[str, int]
    wall_s: float
    x_realtime: float
    recording: str | None = None
    calibration: CalibrationReport | None = None

    def as_dict(self) -> dict:
        """The JSON of ``evaluate optical --source``: without recording and calibration where
        there are none."""
        out = {k: v for k, v in asdict(self).items() if k not in ("recording", "calibration")}
        if self.recording is not None:
            out["recording"] = self.recording
        if self.calibration is not None:
            out["calibration"] = self.calibration.as_dict()
        return out


def evaluate_source(source, truth, method: str = "default", calibration=None,
                    truth_meta: dict | None = None) -> RecordingResult:
    """Run the online tracker ``make_tracker(source.info, method=...)`` over ``source`` and
    compare it with ``truth`` (``pipeline_errors``). calibration: an OpticalCalibration, a
    JSON path or None (the source's design values). truth_meta: what the truth says of
    itself (subject, dataset, seed: an ``OpticalTruthRecord``'s ``meta``), kept in the result."""
    return evaluate_methods(source, truth, (method,), calibration, truth_meta=truth_meta)[method]


def evaluate_methods(source, truth, methods, calibration=None, keep: dict | None = None,
                     truth_meta: dict | None = None) -> dict[str, RecordingResult]:
    """``evaluate_source`` for several methods in one pass over ``source`` (each sample to
    every method's tracker: a simulated source renders its frames once). keep: a dict that
    receives each method's estimate history (``FrameEstimate`` list)."""
    from tracking.geometry.optical_calibration import OpticalCalibration
    from tracking.state import make_tracker

    if isinstance(calibration, (str, bytes, os.PathLike)):
        calibration = OpticalCalibration.load(calibration)
    options = {"keep_history": True}
    if calibration is not None:
        options["calibration"] = calibration
    trackers = {m: make_tracker(source.info, method=m, **options) for m in methods}
    status: dict[str, dict[str, int]] = {m: {} for m in methods}
    flags: dict[str, dict[str, int]] = {m: {} for m in methods}
    wall = dict.fromkeys(methods, 0.0)
    try:
        for sample in source:
            for m, tracker in trackers.items():
                t0 = time.perf_counter()
                state = tracker.push(sample)
                wall[m] += time.perf_counter() - t0
                if state is not None:
                    status[m][state.status] = status[m].get(state.status, 0) + 1
                    for f in state.flags:
                        flags[m][f] = flags[m].get(f, 0) + 1
    finally:
        for tracker in trackers.values():
            tracker.close()
    out = {}
    for m, tracker in trackers.items():
        H = tracker.diagnostics()
        if keep is not None:
            keep[m] = H
        r = pipeline_errors(H, truth, exo=m == "exoskeleton-angles")
        span = float(H[-1].t - H[0].t) if len(H) > 1 else 0.0
        out[m] = RecordingResult(
            source=source.info.name, method=m, truth=dict(truth_meta or {}),
            estimates=len(H), estimates_with_pose=sum(h.T_arm_E is not None for h in H),
            valid_fraction=r.valid_fraction, unmatched_estimates=r.unmatched,
            marker_rms_mm=MarkerRms(1000 * rms(r.e_m0), 1000 * rms(r.e_m1)),
            arm_position_rms_mm=1000 * rms(r.e_pos),
            arm_orientation_rms_deg=float(np.degrees(rms(r.e_ori))),
            gh_rms_deg=r.gh_rms_deg if r.gh_rms_deg is not None else [float("nan")] * 3,
            status=dict(sorted(status[m].items())), flags=dict(sorted(flags[m].items())),
            wall_s=wall[m], x_realtime=span / wall[m] if wall[m] > 0 else float("nan"))
    return out


def evaluate_recording(path, method: str = "default", truth_dir=None, calibration=None) -> RecordingResult:
    """``evaluate_source`` over the recording folder ``path`` (``ReplaySource``) against
    its optical truth (``path``/optical_truth/, or ``truth_dir``'s). calibration: as
    ``evaluate_source``, or "sim": ``calibrate`` for the truth's subject and seed (the
    calibration of the full evaluation; its report joins the result)."""
    from tracking.sources.replay import ReplaySource
    from tracking.truth.optical import read_optical_truth

    source = ReplaySource(path)
    try:
        if source.info.robot_kind != "exoskeleton":
            raise ValueError(f"evaluate optical: {path} is a recording of an {source.info.robot_kind} device "
                             f"({source.info.name}); evaluate it with: evaluate inertial --source replay {path}")
        truth = read_optical_truth(truth_dir if truth_dir is not None else path)
        report = None
        if isinstance(calibration, str) and calibration == "sim":
            meta = truth.meta
            if "subject" not in meta or "seed" not in meta:
                raise ValueError(f"--calibration sim: the optical truth of {truth_dir or path} names no simulated "
                                 f"subject and seed (meta {sorted(meta)})")
            calibrated = calibrate(meta["subject"], int(meta["seed"]), quick=False)
            calibration, report = calibrated.calibration, calibrated.report
        result = evaluate_source(source, truth, method, calibration, truth_meta=truth.meta)
    finally:
        source.close()
    return replace(result, recording=str(path), calibration=report)
