"""Errors of one optical tracker's estimates against the optical truth, each estimate
matched to the truth sample at its time."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

TIME_TOLERANCE_S = 1e-3  # s: an estimate and a truth sample this close in time are the same frame


def rms(x) -> float:
    """Root mean square of ``x`` (NaN when empty)."""
    x = np.asarray(x, float)
    return float(np.sqrt(np.mean(x ** 2))) if x.size else float("nan")


def match_times(t_est, t_true, tol: float = TIME_TOLERANCE_S) -> np.ndarray:
    """Per estimate time, the index of the nearest truth time (t_true increasing), or -1
    where none lies within ``tol`` s (a frame the truth does not cover)."""
    t_est = np.asarray(t_est, float)
    t_true = np.asarray(t_true, float)
    if not len(t_true) or not len(t_est):
        return np.full(len(t_est), -1, dtype=np.int64)
    j = np.clip(np.searchsorted(t_true, t_est), 1, max(len(t_true) - 1, 1))
    lo = np.clip(j - 1, 0, len(t_true) - 1)
    hi = np.clip(j, 0, len(t_true) - 1)
    k = np.where(np.abs(t_true[hi] - t_est) < np.abs(t_true[lo] - t_est), hi, lo)
    return np.where(np.abs(t_true[k] - t_est) <= tol, k, -1)


def _empty() -> np.ndarray:
    return np.zeros(0)


@dataclass(frozen=True)
class MarkerPoses:
    """The estimated marker poses (K, 4, 4) in E of the estimates with an arm pose, and the
    truth index of each (K,)."""

    idx: np.ndarray
    T_m0_E: np.ndarray
    T_m1_E: np.ndarray


@dataclass(frozen=True)
class PipelineErrors:
    """The errors of one tracker's estimates. valid_fraction: estimates with an arm pose /
    all estimates; unmatched: estimates without a truth sample; e_m0, e_m1 (m): marker
    position errors in E (m0 only where it was seen, not held; empty for the
    exoskeleton-angle baseline); e_pos (m), e_ori (rad): arm pose errors in the m0 frame
    (section 3.4.2, ``arm_errors``); gh_rms_deg: RMS of the GH angle errors (alpha, beta,
    gamma), None without an arm pose; poses: the marker poses (``keep_poses``)."""

    valid_fraction: float
    unmatched: int
    e_m0: np.ndarray = field(default_factory=_empty)
    e_m1: np.ndarray = field(default_factory=_empty)
    e_pos: np.ndarray = field(default_factory=_empty)
    e_ori: np.ndarray = field(default_factory=_empty)
    gh_rms_deg: list[float] | None = None
    poses: MarkerPoses | None = None


def pipeline_errors(history, truth, exo: bool = False, keep_poses: bool = False) -> PipelineErrors:
    """Errors of one tracker's ``history`` (``FrameEstimate`` list) against the truth
    (``OpticalTruth`` or ``tracking.truth.optical.OpticalTruthRecord``), each estimate
    matched to the truth sample at its time (``match_times``): the camera frames, or for
    the exoskeleton-angle baseline (``exo``) the encoder samples. ``keep_poses``: also the
    marker poses of the estimates with an arm pose (for the sensitivity analysis)."""
    from tracking.optical.pose_chain import arm_errors, refer_to_acromion

    H = history
    k = match_times([h.t for h in H], truth.t_exo if exo else truth.t)
    matched = k >= 0
    T_m0_true = truth.exo_markers["m0"] if exo else truth.markers["m0"]
    arm_true = truth.exo_joints["arm"] if exo else truth.joints["arm"]
    # the arm referred to m0 (Eq. 10): frames with both (m0 lost too long: no reference)
    ok = np.array([h.T_arm_E is not None and h.T_m0_E is not None for h in H], dtype=bool)
    e_m0 = e_m1 = e_pos = e_ori = _empty()
    gh_rms_deg, poses = None, None
    if not exo:
        def marker_error(marker: str, pose, seen) -> np.ndarray:
            sel = [i for i, h in enumerate(H) if matched[i] and pose(h) is not None and seen(h)]
            est = np.array([pose(H[i])[:3, 3] for i in sel]).reshape(-1, 3)
            return np.linalg.norm(est - truth.markers[marker][k[sel], :3, 3], axis=1)

        e_m0 = marker_error("m0", lambda h: h.T_m0_E, lambda h: h.status0 == "ok")
        e_m1 = marker_error("m1", lambda h: h.T_m1_E, lambda h: True)
    idx = np.nonzero(ok & matched)[0]
    if len(idx):
        kt = k[idx]
        est_m0 = np.stack([H[i].T_m0_E for i in idx])
        est_arm = np.stack([H[i].T_arm_E for i in idx])
        e_pos, e_ori = arm_errors(refer_to_acromion(T_m0_true[kt], arm_true[kt]), refer_to_acromion(est_m0, est_arm))
        gh_true = _gh_exo(truth, kt) if exo else truth.gh[kt]
        gh_rms_deg = np.degrees(np.sqrt(np.mean((np.stack([H[i].gh for i in idx]) - gh_true) ** 2, 0))).tolist()
        if keep_poses:
            poses = MarkerPoses(kt, est_m0, np.stack([H[i].T_m1_E for i in idx]))
    return PipelineErrors(float(ok.mean()) if len(ok) else 0.0, int((~matched).sum()), e_m0, e_m1, e_pos, e_ori,
                          gh_rms_deg, poses)


def _gh_exo(tr, idx):
    from tracking.optical.gh_angles import gh_angles

    R_G = tr.exo_joints["G"][idx, :3, :3]
    return gh_angles(R_G, tr.exo_joints["arm"][idx, :3, :3])
