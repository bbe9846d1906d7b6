"""Calibration (section 3.3.2) and the Table 2 datasets of the virtual patient in the
exoskeleton through every pipeline of the optical evaluation."""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from tracking.evaluation.optical.errors import PipelineErrors, pipeline_errors

PIPELINES = ("paper", "improved", "rgb_only", "exoskeleton")
CAMERAS = ("r0", "r1")


@dataclass(frozen=True)
class MountError:
    """One camera's calibrated mount against the true one: position error mm, rotation
    error deg; and the design mount's position error mm (what the calibration removes)."""

    mount_error_mm: float
    mount_error_deg: float
    design_mount_error_mm: float


@dataclass(frozen=True)
class CalibrationReport:
    """Errors of the calibration: the camera mounts (per camera), the functionally fitted GH
    centre against the true one (mm), the fit's residual (mm) and the frames it used."""

    mounts: dict[str, MountError]
    gh_centre_error_mm: float
    gh_fit_residual_mm: float
    calibration_frames: int

    def as_dict(self) -> dict:
        """Flat, as results.json holds it: "r0_mount_error_mm", ..., "calibration_frames"."""
        out = {}
        for cam, m in self.mounts.items():
            out[f"{cam}_mount_error_mm"] = m.mount_error_mm
            out[f"{cam}_mount_error_deg"] = m.mount_error_deg
            out[f"{cam}_design_mount_error_mm"] = m.design_mount_error_mm
        return out | {"gh_centre_error_mm": self.gh_centre_error_mm, "gh_fit_residual_mm": self.gh_fit_residual_mm,
                      "calibration_frames": self.calibration_frames}


@dataclass(frozen=True)
class Calibration:
    """The calibration of the evaluation: ``calibration`` with the calibrated camera mounts and
    the known marker transforms (Tables 5-6), ``gh_calibrated`` the same with the functionally
    fitted GH centre, and the report of both."""

    calibration: object
    gh_calibrated: object
    report: CalibrationReport


def calibrate_camera_mounts(src) -> tuple[dict, dict[str, MountError]]:
    """Camera-to-link calibration of a simulated exoskeleton source from the calibration
    object on its fixture (20 frames a camera): ({camera: T_r^l}, {camera: MountError}
    against the as-built mounts)."""
    from tracking.geometry.se3 import inv_T
    from tracking.optical.markers import detect_marker_improved
    from tracking.optical.system_calibration import camera_to_link
    from tracking.sources.registry import calibration_object_frames

    tr = src.truth
    mounts, errors = {}, {}
    for cam in CAMERAS:
        frames, T_obj_link = calibration_object_frames(src, cam, n=20)
        dets = [detect_marker_improved(f.rgb, f.depth, src.intr) for f in frames]
        Ts = np.stack([d.T for d in dets if d.T is not None])
        mounts[cam] = camera_to_link(Ts, T_obj_link)
        err = inv_T(tr.cam_link[cam]) @ mounts[cam]
        design = inv_T(tr.cam_link[cam]) @ src.design.T_cam_link[cam]
        errors[cam] = MountError(
            mount_error_mm=1000 * float(np.linalg.norm(err[:3, 3])),
            mount_error_deg=float(np.degrees(np.arccos(np.clip((np.trace(err[:3, :3]) - 1) / 2, -1, 1)))),
            design_mount_error_mm=1000 * float(np.linalg.norm(design[:3, 3])))
    return mounts, errors


def calibrate(subject, seed: int, quick: bool) -> Calibration:
    """Camera-to-link calibration from a calibration object, then the functional GH-centre
    fit of m1 relative to m0 over the CAL movement."""
    from tracking.geometry.se3 import inv_T
    from tracking.optical.system_calibration import functional_joint_centre
    from tracking.optical.tracker import make_optical_tracker
    from tracking.sources.registry import open_simulated

    src = open_simulated("exoskeleton-dataset", "CAL", subject, samples=200 if quick else None, seed=seed + 100)
    tr = src.truth
    mounts, errors = calibrate_camera_mounts(src)
    cal = src.design.with_(T_cam_link=mounts)
    trk = make_optical_tracker(src.info, calibration=cal, keep_history=True)
    for s in src:
        trk.push(s)
    H = [h for h in trk.history if h.T_m0_E is not None and h.T_m1_E is not None]
    rel = np.stack([inv_T(h.T_m0_E) @ h.T_m1_E for h in H])
    c0, c1, res = functional_joint_centre(rel)
    true_c0 = tr.mounts["T_G_m0"][:3, 3]
    report = CalibrationReport(errors, gh_centre_error_mm=1000 * float(np.linalg.norm(c0 - true_c0)),
                               gh_fit_residual_mm=1000 * res, calibration_frames=len(H))
    T_G = cal.T_G_m0.copy()
    T_G[:3, 3] = c0
    trk.close()
    src.close()
    return Calibration(cal, cal.with_(T_G_m0=T_G), report)


@dataclass(frozen=True)
class DatasetRun:
    """One dataset through the pipelines: frames (truth samples), wall_s (seconds for all
    pipelines), the errors per pipeline (``PIPELINES`` and "improved_gh_calibrated"; the
    improved one with its marker poses) and the truth."""

    frames: int
    wall_s: float
    pipelines: dict[str, PipelineErrors]
    truth: object


def run_dataset(name: str, subject, calibration: Calibration, seed: int, samples: int | None,
                ideal: bool = False) -> DatasetRun:
    """One dataset through every pipeline. ``ideal``: noise-free cameras (the article's
    V-REP sensors) and only the paper's pipeline, as a check of the simulation."""
    from tracking.optical.tracker import make_exoskeleton_angle_tracker, make_optical_tracker, make_paper_tracker
    from tracking.sources.registry import open_simulated

    src = open_simulated("exoskeleton-dataset", name, subject, samples=samples, seed=seed, ideal_cameras=ideal)
    tr = src.truth
    cal, cal_gh = calibration.calibration, calibration.gh_calibrated
    trackers = {"paper": make_paper_tracker(src.info, calibration=cal, keep_history=True)} if ideal else {
        "paper": make_paper_tracker(src.info, calibration=cal, keep_history=True),
        "improved": make_optical_tracker(src.info, calibration=cal, keep_history=True),
        "rgb_only": make_optical_tracker(src.info, calibration=cal, keep_history=True, detector="pnp"),
        "exoskeleton": make_exoskeleton_angle_tracker(src.info, calibration=cal, keep_history=True),
        "improved_gh_calibrated": make_optical_tracker(src.info, calibration=cal_gh, keep_history=True),
    }
    t0 = time.perf_counter()
    for s in src:
        for k in trackers.values():
            k.push(s)
    wall = time.perf_counter() - t0
    errors = {}
    for pname, k in trackers.items():
        errors[pname] = pipeline_errors(k.history, tr, exo=pname == "exoskeleton", keep_poses=pname == "improved")
        k.close()
    src.close()
    return DatasetRun(len(tr.t), wall, errors, tr)
