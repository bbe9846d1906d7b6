"""Sensitivity of the improved pipeline to marker drift (section 3.5, Tables 3-4, Figs.
14-17): marker m0 translated along +X, -Y, +Z of the GH CS (q1-q3) and m1 along -X, +Y, -Z of
the elbow CS (q4-q6), 0-20 mm in 2 mm steps.

The drift is applied as its equivalent error in T_G^m0 / T_elw^m1 (the estimate from a moved
marker with the unchanged transform) on the improved pipeline's marker poses; images are not
re-rendered, so the paper's second-order perspective effects (its Figs. 14-17 (b), q5) are
absent there. ``rendered_drift_check`` re-renders with each marker really moved by 20 mm.
S = d ln F / d ln q by backward differences on the grid (Eq. 11).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tracking.evaluation.optical.errors import pipeline_errors, rms
from tracking.evaluation.optical.runs import DatasetRun

Q_AXES = {"q1": ("m0", np.array([1.0, 0, 0])), "q2": ("m0", np.array([0, -1.0, 0])),
          "q3": ("m0", np.array([0, 0, 1.0])), "q4": ("m1", np.array([-1.0, 0, 0])),
          "q5": ("m1", np.array([0, 1.0, 0])), "q6": ("m1", np.array([0, 0, -1.0]))}
Q_LEVELS = np.arange(0, 0.0201, 0.002)  # Table 4: 0 to 20 mm, 2 mm steps


@dataclass(frozen=True)
class DriftSensitivity:
    """F(q) for one q_j over the levels q_m (m): arm position RMS e_pos_m (m), orientation
    RMS e_ori_rad (rad), and their relative sensitivities s_pos, s_ori (NaN at q = 0)."""

    q_m: np.ndarray
    e_pos_m: np.ndarray
    e_ori_rad: np.ndarray
    s_pos: np.ndarray
    s_ori: np.ndarray


def relative_sensitivity(q: np.ndarray, F: np.ndarray) -> np.ndarray:
    """S = d ln F / d ln q (Eq. 11) by backward differences; NaN at the first level."""
    S = np.full(len(q), np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        S[1:] = (np.diff(F) / F[1:]) / (np.diff(q) / q[1:])
    return S


def sensitivity(run: DatasetRun, cal) -> dict[str, DriftSensitivity]:
    """F(q) = (e_pos, e_ori) RMS for each q_j and level (section 3.5), from the improved
    pipeline's marker poses of one dataset; calibration ``cal`` (OpticalCalibration)."""
    from tracking.optical.pose_chain import arm_errors, arm_pose, refer_to_acromion

    poses = run.pipelines["improved"].poses
    tr = run.truth
    T_m0, T_m1 = poses.T_m0_E, poses.T_m1_E
    G = T_m0 @ cal.T_G_m0
    E = T_m1 @ cal.T_elw_m1
    truth = refer_to_acromion(tr.markers["m0"][poses.idx], tr.joints["arm"][poses.idx])
    out = {}
    for qn, (marker, axis) in Q_AXES.items():
        pos, ori = [], []
        for q in Q_LEVELS:
            pG, pE = G[:, :3, 3].copy(), E[:, :3, 3].copy()
            if marker == "m0":
                pG += q * G[:, :3, :3] @ axis
            else:
                pE += q * E[:, :3, :3] @ axis
            T_arm = arm_pose(pG, pE, T_m1[:, :3, :3], cal.T_arm_m1[:3, :3])
            dp, da = arm_errors(truth, refer_to_acromion(T_m0, T_arm))
            pos.append(rms(dp))
            ori.append(rms(da))
        pos, ori = np.array(pos), np.array(ori)
        out[qn] = DriftSensitivity(Q_LEVELS, pos, ori, relative_sensitivity(Q_LEVELS, pos),
                                   relative_sensitivity(Q_LEVELS, ori))
    return out


@dataclass(frozen=True)
class DriftCheck:
    """The improved pipeline with one marker really moved in the rendered scene: arm position
    (mm) and orientation (deg) RMS, frames with a pose, and the marker statuses of the frames
    without one ("m0 status/m1 status")."""

    e_pos_mm: float
    e_ori_deg: float
    frames: int
    failures: list[str]


def rendered_drift_check(name: str, subject, cal, seed: int, samples: int, q: float = 0.02) -> dict[str, DriftCheck]:
    """The drift of section 3.5 with the marker really moved in the rendered scene (the
    article's procedure, perspective effects included), for each q_j at one level ``q`` (m):
    the improved pipeline against the truth referred to the moved m0."""
    from dataclasses import replace

    from tracking.optical.tracker import make_optical_tracker
    from tracking.sources.registry import open_simulated

    out = {}
    for qn, (marker, axis) in Q_AXES.items():
        src = open_simulated("exoskeleton-dataset", name, subject, samples=samples, seed=seed,
                             marker_shift={marker: q * axis})
        trk = make_optical_tracker(src.info, calibration=cal, keep_history=True)
        for smp in src:
            trk.push(smp)
        H, tr = trk.history, src.truth
        statuses = sorted({f"{h.status0}/{h.status1}" for h in H if h.T_arm_E is None})
        moved = replace(tr, markers={**tr.markers, "m0": src.rendered_markers["m0"]})  # truth referred to the moved m0
        r = pipeline_errors(H, moved)
        out[qn] = DriftCheck(1000 * rms(r.e_pos), float(np.degrees(rms(r.e_ori))), len(r.e_pos), statuses)
        trk.close()
        src.close()
    return out
