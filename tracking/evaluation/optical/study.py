"""The whole optical evaluation (Cortes et al., sections 3.4-4.3) and its summary.

Runs the virtual patient in the exoskeleton through the four datasets of Table 2 and
compares four pipelines against the simulation's truth, frame by frame at the cameras'
exposure times: the paper's (bounding-box centres, one depth pixel, Eq. 4-5, latest
encoder sample), the improved one (sub-pixel centroids, plate-plane depth, Kabsch,
alpha-beta smoothing in the camera frame, encoder extrapolation), the RGB-only variant
(cv2.solvePnP, IPPE square) and the exoskeleton-angle baseline (encoders only).

Calibration first: camera-to-link transforms from a calibration object (section 3.3.2),
then the functional GH-centre fit of m1 relative to m0 over the CAL movement; its error
against the truth is reported. Tables 5 and 6 use the calibrated camera mounts and, like
the paper, known marker-to-joint transforms; a further row repeats the improved pipeline
with the functionally calibrated GH centre. Then the marker-drift sensitivity
(``tracking.evaluation.optical.sensitivity``) and a check of it with the markers really
moved in the rendered scene.

Writes into DIR: results.json, table5.md, table6.md, sensitivity.csv, fig13_boxplots.png,
fig14_SAbAd.png .. fig17_COMB.png.
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from tracking.evaluation import metrics as M
from tracking.evaluation.optical.errors import PipelineErrors, rms
from tracking.evaluation.optical.runs import PIPELINES, CalibrationReport, DatasetRun, calibrate, run_dataset
from tracking.evaluation.optical.sensitivity import Q_AXES, DriftCheck, rendered_drift_check, sensitivity
from tracking.evaluation.reference import MarkerRms


@dataclass(frozen=True)
class IdealCameras:
    """The paper's pipeline with noise-free cameras, mean over the datasets: marker RMS (mm),
    arm position RMS (mm) and orientation RMS (deg)."""

    marker_rms_mm: MarkerRms
    arm_position_rms_mm: float
    arm_orientation_rms_deg: float


@dataclass(frozen=True)
class OpticalSummary:
    """The figures of the evaluation, means over the Table 2 datasets of the per-dataset RMS:
    the improved pipeline's marker (mm, in E) and arm position (mm, m0 frame) errors, the arm
    orientation error (deg) per pipeline, the largest orientation error of a 20 mm marker
    drift (deg), the calibrated GH centre's error (mm), the same figures per pipeline, per
    drift direction and with the calibrated GH centre, frames with a pose per pipeline, the
    ideal-camera check, the calibration report, the rendered drift check of SFE, whether the
    datasets were shortened (``quick``) and the seconds it all took."""

    marker_rms_mm: MarkerRms
    arm_position_rms_mm: float
    arm_orientation_rms_deg: dict[str, float]
    drift20mm_orientation_rms_deg: float
    calibration_gh_error_mm: float
    marker_rms_mm_by_pipeline: dict[str, MarkerRms]
    arm_position_rms_mm_by_pipeline: dict[str, float]
    arm_orientation_rms_deg_gh_calibrated: float
    drift20mm_orientation_rms_deg_by_q: dict[str, float]
    valid_fraction: dict[str, float]
    paper_ideal_cameras: IdealCameras
    calibration: CalibrationReport
    drift20mm_rendered_check_SFE: dict[str, DriftCheck]
    quick: bool
    wall_s: float

    def as_dict(self) -> dict:
        """The JSON of results.json and ``--json``."""
        out = asdict(self)
        out["calibration"] = self.calibration.as_dict()
        return out


def _summary(results: dict[str, DatasetRun], ideal: dict[str, PipelineErrors], sens: dict, cal: CalibrationReport,
             check: dict[str, DriftCheck], quick: bool, wall_s: float) -> OpticalSummary:
    def mean_over(p, errors, scale):
        return float(np.mean([rms(np.asarray(errors(r.pipelines[p]), float) * scale) for r in results.values()]))

    e_m0, e_m1 = (lambda e: e.e_m0), (lambda e: e.e_m1)
    e_pos, e_ori = (lambda e: e.e_pos), (lambda e: e.e_ori)
    markers = lambda p: MarkerRms(mean_over(p, e_m0, 1000), mean_over(p, e_m1, 1000))
    ideal_mean = lambda errors, scale: float(np.mean([rms(np.asarray(errors(e)) * scale) for e in ideal.values()]))
    drift = {qn: float(np.mean([np.degrees(s[qn].e_ori_rad[-1]) for s in sens.values()])) for qn in Q_AXES}
    return OpticalSummary(
        marker_rms_mm=markers("improved"),
        arm_position_rms_mm=mean_over("improved", e_pos, 1000),
        arm_orientation_rms_deg={p: mean_over(p, e_ori, 180 / np.pi) for p in PIPELINES},
        drift20mm_orientation_rms_deg=max(drift.values()),
        calibration_gh_error_mm=cal.gh_centre_error_mm,
        marker_rms_mm_by_pipeline={p: markers(p) for p in ("paper", "improved", "rgb_only")},
        arm_position_rms_mm_by_pipeline={p: mean_over(p, e_pos, 1000) for p in PIPELINES + ("improved_gh_calibrated",)},
        arm_orientation_rms_deg_gh_calibrated=mean_over("improved_gh_calibrated", e_ori, 180 / np.pi),
        drift20mm_orientation_rms_deg_by_q=drift,
        valid_fraction={p: float(np.mean([r.pipelines[p].valid_fraction for r in results.values()])) for p in PIPELINES},
        paper_ideal_cameras=IdealCameras(
            MarkerRms(ideal_mean(e_m0, 1000), ideal_mean(e_m1, 1000)), ideal_mean(e_pos, 1000),
            float(np.mean([rms(np.degrees(e.e_ori)) for e in ideal.values()]))),
        calibration=cal, drift20mm_rendered_check_SFE=check, quick=quick, wall_s=wall_s)


def evaluate(out: Path, subject: str = "S1", seed: int = 0, quick: bool = False, log=print) -> OpticalSummary:
    """The whole evaluation into the folder ``out``; ``quick``: short datasets (300 samples)
    for a smoke run; ``log``: progress messages."""
    from tracking.evaluation.optical.figures import write_figures
    from tracking.evaluation.optical.report import table5, table6, write_sensitivity_csv
    from tracking.sources.registry import movement_datasets

    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    calibration = calibrate(subject, seed, quick)
    log(f"calibration: {calibration.report.as_dict()}")
    results, sens, ideal = {}, {}, {}
    for name in movement_datasets():
        results[name] = run_dataset(name, subject, calibration, seed, 300 if quick else None)
        sens[name] = sensitivity(results[name], calibration.calibration)
        ideal[name] = run_dataset(name, subject, calibration, seed, 300 if quick else 500, ideal=True).pipelines["paper"]
        log(f"{name}: {results[name].frames} frames in {results[name].wall_s:.1f} s")
    check = rendered_drift_check("SFE", subject, calibration.calibration, seed, 200 if quick else 400)
    log(f"rendered drift check (SFE, 20 mm): { {qn: asdict(d) for qn, d in check.items()} }")
    (out / "table5.md").write_text(table5(results))
    (out / "table6.md").write_text(table6(results, ideal, calibration.report, check, sens["SFE"]))
    write_figures(out, results, sens)
    write_sensitivity_csv(out / "sensitivity.csv", sens)
    summary = _summary(results, ideal, sens, calibration.report, check, quick, time.perf_counter() - t0)
    (out / "results.json").write_text(M.to_json(summary.as_dict()))
    return summary
