"""``evaluate optical --motion``: the optical tracker's pipelines on recorded human motion
(docs/real-motion.md): the simulated exoskeleton follows the recorded arm (a left arm
mirrored into the right-arm exoskeleton), its cameras render the markers on it, and every
method runs over the same frames (``evaluate_methods``). Figures per session (arm), per
trial and pooled, with the keys of ``evaluate optical --source``."""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from tracking.evaluation.optical.errors import pipeline_errors, rms
from tracking.evaluation.optical.recording import RecordingResult, evaluate_methods
from tracking.evaluation.optical.runs import calibrate_camera_mounts

METHODS = ("default", "paper", "exoskeleton-angles")
GH_CALIBRATIONS = ("functional", "design")


@dataclass(frozen=True)
class GhCalibrationReport:
    """The session's calibration: method ("functional" or "design"), the camera mounts
    errors (``MountError`` per camera: camera-to-link calibration on the fixture), the end of
    its calibration part (s), the frames it fitted, the fit's RMS residual (mm), and the
    error (mm) of the design and of the used T_G^m0 translation against the recording's
    true one (for the report only; the fit never sees it)."""

    method: str
    mounts: dict
    calibration_end_s: float
    frames: int
    fit_residual_mm: float
    design_error_mm: float
    error_mm: float


def _true_gh_in_m0(truth) -> np.ndarray:
    """The recording's GH centre in the m0 frame (3,) m: the median over the frames (it is
    fixed in the acromion cluster that carries m0)."""
    from tracking.geometry.se3 import inv_T

    return np.median((inv_T(truth.markers["m0"]) @ truth.joints["G"])[:, :3, 3], axis=0)


def session_gh_calibration(source, t_end: float):
    """(OpticalCalibration, GhCalibrationReport): the source's design calibration with T_G^m0's
    translation fitted functionally to the improved tracker's m0/m1 poses of the frames up to
    ``t_end`` s where both markers were seen (module docstring)."""
    from tracking.geometry.optical_calibration import OpticalCalibration
    from tracking.geometry.se3 import inv_T
    from tracking.optical.system_calibration import functional_joint_centre
    from tracking.optical.tracker import GhInMarker1
    from tracking.state import make_tracker

    mounts, mount_errors = calibrate_camera_mounts(source)
    design = OpticalCalibration.from_params(source.info.params).with_(T_cam_link=mounts)
    tracker = make_tracker(source.info, method="default", keep_history=True, calibration=design)
    samples = iter(source)
    try:
        for sample in samples:
            if sample.t > t_end:
                break
            tracker.push(sample)
    finally:
        samples.close()
        tracker.close()
    H = [h for h in tracker.diagnostics() if h.status0 == "ok" and h.T_m1_E is not None]
    if len(H) < 10:
        raise ValueError(f"GH calibration: only {len(H)} frames in the first {t_end:.1f} s see both markers "
                         f"(need 10): give more calibration trials")
    rel = np.stack([inv_T(h.T_m0_E) @ h.T_m1_E for h in H])
    c0, _, residual = functional_joint_centre(rel, prior=(design.T_G_m0[:3, 3], GhInMarker1(design).c))
    T_G = design.T_G_m0.copy()
    T_G[:3, 3] = c0
    true = _true_gh_in_m0(source.truth)
    report = GhCalibrationReport("functional", mount_errors, float(t_end), len(H), 1000 * residual,
                                 1000 * float(np.linalg.norm(design.T_G_m0[:3, 3] - true)),
                                 1000 * float(np.linalg.norm(c0 - true)))
    return design.with_(T_G_m0=T_G), report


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
    """One arm's session: its name, per method the recording figures and the per-trial ones,
    and its GH-centre calibration."""

    name: str
    results: dict[str, RecordingResult]
    trials: dict[str, list[TrialFigures]]
    gh_calibration: GhCalibrationReport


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


def evaluate_session(source, name: str, methods=METHODS, gh_calibration: str = "functional",
                     calibration_trials: int = 1) -> MotionSession:
    """Every method over one recorded-motion exoskeleton source against its own truth, with
    the GH centre calibrated over the first ``calibration_trials`` trials ("functional") or
    the design values ("design")."""
    if gh_calibration not in GH_CALIBRATIONS:
        raise ValueError(f"gh_calibration: expected one of {GH_CALIBRATIONS}, got {gh_calibration!r}")
    cycles = source.truth.cycles
    if not 1 <= calibration_trials <= len(cycles):
        raise ValueError(f"calibration_trials: expected 1..{len(cycles)} (the session's trials), "
                         f"got {calibration_trials}")
    calibration = None
    if gh_calibration == "functional":
        calibration, report = session_gh_calibration(source, cycles[calibration_trials - 1].t_end)
    else:
        from tracking.geometry.optical_calibration import OpticalCalibration

        mounts, mount_errors = calibrate_camera_mounts(source)
        calibration = OpticalCalibration.from_params(source.info.params).with_(T_cam_link=mounts)
        error = 1000 * float(np.linalg.norm(calibration.T_G_m0[:3, 3] - _true_gh_in_m0(source.truth)))
        report = GhCalibrationReport("design", mount_errors, 0.0, 0, float("nan"), error, error)
    histories: dict = {}
    results = evaluate_methods(source, source.truth, methods, calibration, keep=histories,
                               truth_meta=source.truth_meta())
    trials = {m: _trial_figures(histories[m], source.truth, m) for m in methods}
    return MotionSession(name, results, trials, report)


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
    ``evaluate optical --source`` plus ``per_trial``, and the session's ``gh_calibration``;
    ``pooled`` per method."""
    return {"sessions": {s.name: {**{m: {**r.as_dict(), "per_trial": [t.__dict__ for t in s.trials[m]]}
                                     for m, r in s.results.items()},
                                  "gh_calibration": asdict(s.gh_calibration)} for s in sessions},
            "pooled": pooled(sessions)}
