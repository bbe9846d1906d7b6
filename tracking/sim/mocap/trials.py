"""Trials of one arm: reading them with their static trial, and their landmark channels.

``load_trials`` reads the marker files, finds the static trial, chooses the marker map and
the moving arm; ``trial_channels`` gives every point the motion is built from (laboratory
frame, m): GH centre (``fit_gh``: SCoRE functional fit, Ehrig et al. 2006, J Biomech
39:2798; Rab et al. 2002's offset below the acromion when the fit is undetermined),
epicondyles and elbow centre, styloids and wrist centre, hand centroid, acromion
centroids, sternum, and virtual points along the girdle and hand axes (``AXIS_LEN`` from
their origin, so that frames survive spline interpolation).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tracking.sim.mocap.marker_map import UP_AXES, MarkerMap, SideMap, choose_marker_map
from tracking.sim.mocap.segments import apply_pose, bridge, cluster_pose, static_point
from tracking.sim.mocap.trajectories import MarkerTrajectories, read_trajectories

AXIS_LEN = 0.1  # m, virtual points along a frame's axes
RAB_GH_BELOW_ACROMION = 0.17  # Rab et al. 2002: GH centre below the acromion, fraction of acromion-elbow


def score_centre(rot_a, p_a, rot_b, p_b) -> tuple[np.ndarray, np.ndarray, float]:
    """SCoRE: the joint centre fixed in two segments' frames, least squares over frames.

    rot_*: (F, 3, 3), p_*: (F, 3) poses (static-trial coordinates to laboratory). Returns the
    centre in each segment's static coordinates (c_a, c_b) and the smallest singular value
    of the system over sqrt(F) (rad, how much the joint rotated; small = undetermined)."""
    a = np.concatenate([rot_a, -rot_b], axis=2).reshape(-1, 6)
    b = (p_b - p_a).reshape(-1)
    sol, *_ = np.linalg.lstsq(a, b, rcond=None)
    sv = np.linalg.svd(a, compute_uv=False)
    return sol[:3], sol[3:], float(sv[-1] / np.sqrt(len(rot_a)))



@dataclass(frozen=True)
class Trials:
    """Trials of one arm with their static trial and resolved marker map."""

    trials: tuple[MarkerTrajectories, ...]
    static: MarkerTrajectories
    markers: SideMap
    marker_map: MarkerMap

    @property
    def side(self) -> str:
        return self.markers.side


def find_static(first: Path) -> Path:
    """The static trial beside ``first``: the one ``*_static.*`` file in its folder."""
    found = sorted(p for p in first.parent.glob("*_static.*") if p.suffix.lower() in (".csv", ".trc", ".c3d"))
    if len(found) != 1:
        what = "no" if not found else f"{len(found)} ({', '.join(p.name for p in found)})"
        raise ValueError(f"{first.parent}: {what} static trial *_static.csv/.trc/.c3d beside the trials; "
                         "give one with --motion-static FILE")
    return found[0]


def _hand_travel(trial: MarkerTrajectories, sm: SideMap) -> float:
    hand = np.nanmean(np.stack([trial.marker(m) for m in sm.clusters["hand"]], axis=1), axis=1)
    return float(np.nansum(np.linalg.norm(np.diff(hand, axis=0), axis=1)))


def load_trials(files: list[str | Path], static: str | Path | None = None, marker_map: str | Path | None = None,
                arm_side: str | None = None) -> Trials:
    """Read trials and the static trial; choose the marker map (or use ``marker_map``) and
    the moving arm (or ``arm_side``): the side whose hand travels furthest, the same in
    every trial."""
    if not files:
        raise ValueError("--motion: expected one or more marker files")
    paths = [Path(f) for f in files]
    trials = tuple(read_trajectories(p) for p in paths)
    static_traj = read_trajectories(Path(static) if static is not None else find_static(paths[0]))
    names = set.intersection(*(set(t.names) for t in trials))
    mm, sides = choose_marker_map(names, marker_map)
    if arm_side is not None:
        if arm_side not in sides:
            raise ValueError(f"marker map {mm.name}: the trials lack the {arm_side} arm's markers "
                             f"{sorted(mm.for_side(arm_side).required_in_trials() - names)}")
        side = arm_side
    else:
        per_trial = [max(sides, key=lambda s: _hand_travel(t, mm.for_side(s))) for t in trials]
        if len(set(per_trial)) > 1:
            listing = ", ".join(f"{Path(t.source).name}: {s}" for t, s in zip(trials, per_trial))
            raise ValueError(f"--motion: the trials move different arms ({listing}); give trials of one arm "
                             "or choose with --arm")
        side = per_trial[0]
    rates = {t.rate_hz for t in trials}
    if len(rates) != 1:
        raise ValueError(f"--motion: the trials have different frame rates {sorted(rates)} Hz")
    sm = mm.for_side(side)
    for lm in sm.landmarks.values():
        static_point(static_traj, lm.marker)  # fails early naming a missing landmark
    return Trials(trials, static_traj, sm, mm)


def lab_to_robot(static: MarkerTrajectories, sm: SideMap, up_axis: str) -> np.ndarray:
    """(3, 3) rotation taking laboratory vectors to R (module docstring)."""
    axis, sign = UP_AXES[up_axis]
    up = np.zeros(3)
    up[axis] = sign
    acr = np.nanmean(np.stack([static.marker(m) for m in sm.clusters["acromion"]]), axis=(0, 1))
    other = np.nanmean(np.stack([static.marker(m) for m in sm.clusters["other_acromion"]]), axis=(0, 1))
    right = acr - other if sm.side == "right" else other - acr
    x = right - (right @ up) * up
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(up, x), up])  # rows: R axes in lab coordinates


def trial_channels(trial: MarkerTrajectories, tr: Trials, gh_in_acromion: np.ndarray,
                   max_gap_s: float, rigid_humerus: bool = True) -> dict[str, np.ndarray]:
    """Every channel (F, 3) of one trial, laboratory frame, m (module docstring).

    rigid_humerus: the upper arm is one rigid body per trial that turns about the GH centre
    (fixed in the acromion cluster): its rotation is the least-squares one about the GH
    centre of the upper-arm cluster and of the upper-arm landmarks the trial records
    (``rigid_fit`` with a pivot); the epicondyles ride on it, moved along the humerus so
    that the GH-elbow distance is, in every frame, the trial's median of the distance the
    skin clusters give (``humerus_length``: the static trial's own differs by up to 1.6 cm,
    the clusters sitting differently on a hanging arm). False: each landmark rides on its
    own skin cluster, and the humerus' length moves with the clusters' skin motion (ADL001:
    6-17 mm within a trial). (The forearm is not made rigid about the elbow: its cluster
    turns with pronation about the ulna, not about the elbow centre, and would swing the
    wrist by 15-19 mm.)"""
    sm, static = tr.markers, tr.static
    carried = {lm.marker for lm in sm.landmarks.values() if lm.cluster == "upper_arm"} if rigid_humerus else set()

    def pose(cluster: str, pivot=None):
        markers = tuple(sm.clusters[cluster])
        if pivot is not None:
            markers += tuple(sorted(m for m in carried if m in trial.names))
        return cluster_pose(trial, static, markers, max_gap_s, f"{cluster} cluster", pivot)

    def centroid(cluster: str) -> np.ndarray:
        return np.nanmean(np.stack([static.marker(m) for m in sm.clusters[cluster]]), axis=(0, 1))

    def landmark(name: str, poses: dict) -> np.ndarray:
        lm = sm.landmarks[name]
        if lm.marker not in carried and lm.marker in trial.names and np.isfinite(trial.marker(lm.marker)).all():
            return trial.marker(lm.marker)
        rot, p = poses[lm.cluster]
        return apply_pose(rot, p, static_point(static, lm.marker))

    poses = {c: pose(c) for c in sm.clusters}
    if rigid_humerus:  # the humerus about the GH centre the acromion cluster carries
        gh = apply_pose(*poses["acromion"], gh_in_acromion)
        lep0, mep0 = (static_point(static, sm.landmarks[k].marker) for k in ("lateral_epicondyle", "medial_epicondyle"))
        skin_elbow = 0.5 * (landmark("lateral_epicondyle", poses) + landmark("medial_epicondyle", poses))
        rot_h, p_h = pose("upper_arm", (gh_in_acromion, gh))
        axis = 0.5 * (lep0 + mep0) - gh_in_acromion
        shift = humerus_length(gh, skin_elbow) - np.linalg.norm(axis)
        p_h = p_h + shift * np.einsum("fij,j->fi", rot_h, axis / np.linalg.norm(axis))  # along the humerus
        poses["upper_arm"] = (rot_h, p_h)
    ch = {k: landmark(k, poses) for k in ("lateral_epicondyle", "medial_epicondyle", "radial_styloid", "ulnar_styloid")}
    out = {"lep": ch["lateral_epicondyle"], "mep": ch["medial_epicondyle"],
           "spr": ch["radial_styloid"], "spu": ch["ulnar_styloid"]}
    out["elbow"] = 0.5 * (out["lep"] + out["mep"])
    out["wrist"] = 0.5 * (out["spr"] + out["spu"])
    rot_s, p_s = poses["acromion"]
    out["gh"] = apply_pose(rot_s, p_s, gh_in_acromion)
    out["acromion"] = apply_pose(rot_s, p_s, centroid("acromion"))
    out["other_acromion"] = apply_pose(*poses["other_acromion"], centroid("other_acromion"))
    m = lab_to_robot(static, sm, tr.marker_map.up_axis)
    out["scap_x"] = out["acromion"] + AXIS_LEN * np.einsum("fij,j->fi", rot_s, m[0])
    out["scap_y"] = out["acromion"] + AXIS_LEN * np.einsum("fij,j->fi", rot_s, m[1])
    rot_h, p_h = poses["hand"]
    hand0 = centroid("hand")
    wrist0 = 0.5 * (static_point(static, sm.landmarks["radial_styloid"].marker)
                    + static_point(static, sm.landmarks["ulnar_styloid"].marker))
    styl0 = (static_point(static, sm.landmarks["radial_styloid"].marker)
             - static_point(static, sm.landmarks["ulnar_styloid"].marker))
    hx = (hand0 - wrist0) / np.linalg.norm(hand0 - wrist0)
    hz = np.cross(hx, styl0)
    hz /= np.linalg.norm(hz)
    hy = np.cross(hz, hx)
    out["hand"] = apply_pose(rot_h, p_h, hand0)
    out["hand_x"] = out["hand"] + AXIS_LEN * np.einsum("fij,j->fi", rot_h, hx)
    out["hand_y"] = out["hand"] + AXIS_LEN * np.einsum("fij,j->fi", rot_h, hy)
    sternum = trial.marker(sm.markers["sternum"])
    out["sternum"] = bridge(sternum, np.isfinite(sternum).all(axis=1), trial.rate_hz, max_gap_s,
                            f"{trial.source}: marker {sm.markers['sternum']}")
    return out


def humerus_length(gh: np.ndarray, elbow: np.ndarray) -> float:
    """The rigid humerus' length in one trial (m): the median over its frames of the GH-elbow
    distance of the skin clusters (gh, elbow: (F, 3))."""
    return float(np.median(np.linalg.norm(elbow - gh, axis=1)))


def fit_gh(tr: Trials, max_gap_s: float) -> tuple[np.ndarray, str]:
    """The GH centre in the acromion cluster's static coordinates, and how it was found."""
    ra, pa, rb, pb = [], [], [], []
    for trial in tr.trials:
        r1, p1 = cluster_pose(trial, tr.static, tr.markers.clusters["acromion"], max_gap_s, "acromion cluster")
        r2, p2 = cluster_pose(trial, tr.static, tr.markers.clusters["upper_arm"], max_gap_s, "upper_arm cluster")
        ra.append(r1[::2]), pa.append(p1[::2]), rb.append(r2[::2]), pb.append(p2[::2])
    c_a, _, excitation = score_centre(np.concatenate(ra), np.concatenate(pa), np.concatenate(rb), np.concatenate(pb))
    if excitation > 0.05:
        return c_a, f"functional fit (SCoRE), excitation {excitation:.3f}"
    # too little humeral rotation: Rab et al. 2002 offset below the acromion
    acr = np.nanmean(np.stack([tr.static.marker(m) for m in tr.markers.clusters["acromion"]]), axis=(0, 1))
    elbow = 0.5 * (static_point(tr.static, tr.markers.landmarks["lateral_epicondyle"].marker)
                   + static_point(tr.static, tr.markers.landmarks["medial_epicondyle"].marker))
    axis, sign = UP_AXES[tr.marker_map.up_axis]
    up = np.zeros(3)
    up[axis] = sign
    return acr - RAB_GH_BELOW_ACROMION * np.linalg.norm(elbow - acr) * up, \
        f"Rab et al. 2002 offset (functional fit undetermined: excitation {excitation:.3f})"
