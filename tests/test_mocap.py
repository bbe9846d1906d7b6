"""Recorded motion: marker file readers, clusters, the GH fit and the motion built from trials.

Ground truth here is analytic: a synthetic arm whose joint centres are known moves marker
clusters rigidly; the motion rebuilt from its markers must give the same joint centres."""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.conftest import SHARED
from tracking.sim.mocap.marker_map import choose_marker_map, load_marker_map
from tracking.sim.mocap.recorded_motion import MotionOptions, load_recorded_motion
from tracking.sim.mocap.rest_blend import ROOTS, SEGMENTS, rigid_blend
from tracking.sim.mocap.trials import load_trials, score_centre
from tracking.sim.mocap.segments import bridge, rigid_fit
from tracking.sim.mocap.trajectories import (MarkerTrajectories, read_c3d, read_trajectories, read_trc,
                                             read_vicon_csv, write_c3d, write_trc)

UE_ADL = SHARED / "data" / "ue_adl" / "ADL001"
needs_data = pytest.mark.skipif(not UE_ADL.is_dir(), reason="../shared/data/ue_adl is not here")


# ----------------------------------------------------------------------------- a synthetic arm

CLUSTER = np.array([[0.02, 0.0, 0.0], [-0.02, 0.01, 0.0], [0.0, -0.02, 0.01], [0.0, 0.015, -0.02]])


def _synthetic(tmp: Path, rate: float = 100.0, seconds: float = 4.0, side: str = "R",
               acromion=(0.0, 0.0, 0.045), slide_m: float = 0.0) -> dict:
    """Write a static trial and one trial of a synthetic right arm (UE_ADL marker names,
    Vicon CSV), its acromion cluster centred ``acromion`` (m, lab) from the GH centre, its
    upper-arm cluster sliding along the humerus by up to ``slide_m`` (skin motion); return
    the true GH, elbow and wrist centres (F, 3) m of the trial."""
    t = np.arange(int(seconds * rate)) / rate
    sc = np.array([0.02, -0.28, 0.40])             # sternoclavicular pivot of the girdle
    gh0 = np.array([0.18, -0.31, 0.36])
    elbow0 = gh0 + np.array([0.0, 0.05, -0.29])     # upper arm 29.4 cm, hanging slightly forward
    wrist0 = elbow0 + np.array([0.0, 0.25, 0.0])    # forearm forward
    lep0, mep0 = elbow0 + [0.03, 0, 0], elbow0 - [0.03, 0, 0]
    spr0, spu0 = wrist0 + [-0.02, 0, 0.005], wrist0 + [0.02, 0, -0.005]
    hand0 = wrist0 + np.array([0.0, 0.08, 0.0])
    w = 2 * np.pi * 0.5 * t
    r_girdle = Rotation.from_rotvec(np.stack([0.05 * np.sin(w), 0 * w, 0.08 * np.sin(0.7 * w)], -1)).as_matrix()
    r_humerus = Rotation.from_rotvec(np.stack([-0.6 * (1 - np.cos(w)), 0.3 * np.sin(0.6 * w), 0.5 * np.sin(w)], -1)).as_matrix()
    flex = 0.5 * np.sin(1.3 * w)
    r_flex = Rotation.from_rotvec(np.outer(flex, [1.0, 0, 0])).as_matrix()
    gh = sc + np.einsum("fij,j->fi", r_girdle, gh0 - sc)
    elbow = gh + np.einsum("fij,j->fi", r_humerus, elbow0 - gh0)
    r_fore = r_humerus @ r_flex
    wrist = elbow + np.einsum("fij,j->fi", r_fore, wrist0 - elbow0)

    def on(r, origin_t, origin0, x0):  # a static point x0 riding on a segment
        return origin_t + np.einsum("fij,j->fi", r, x0 - origin0)

    axis0 = (elbow0 - gh0) / np.linalg.norm(elbow0 - gh0)
    slide = slide_m * np.sin(1.7 * w)[:, None] * np.einsum("fij,j->fi", r_humerus, axis0)

    acr_c = gh0 + np.asarray(acromion, float)
    centres = {"SHO": (r_girdle, gh, gh0, acr_c), "UAR": (r_humerus, gh, gh0, 0.5 * (gh0 + elbow0) + [0.04, 0, 0]),
               "LAR": (r_fore, elbow, elbow0, 0.5 * (elbow0 + wrist0) + [0.0, 0, 0.03]),
               "HAN": (r_fore, elbow, elbow0, hand0 + [0, 0, 0.02])}
    names, trial, static = [], [], []
    for seg, (r, o_t, o0, c0) in centres.items():
        for k, off in enumerate(CLUSTER):
            names.append(f"{side}{seg}{k + 1}")
            trial.append(on(r, o_t, o0, c0 + off) + (slide if seg == "UAR" else 0.0))
            static.append(np.repeat((c0 + off)[None], 5, 0))
    other = gh0 * [-1, 1, 1] + [0, 0, 0.045]
    for k, off in enumerate(CLUSTER):
        names.append(f"LSHO{k + 1}")
        trial.append(np.repeat((other + off)[None], len(t), 0))
        static.append(np.repeat((other + off)[None], 5, 0))
    names.append("STRN")
    trial.append(np.repeat(np.array([[0.0, -0.25, 0.33]]), len(t), 0))
    static.append(np.repeat(np.array([[0.0, -0.25, 0.33]]), 5, 0))
    lm = {"LEP": lep0, "MEP": mep0, "SPR": spr0, "SPU": spu0}
    st_names = names + [f"{side}{k}" for k in lm]
    static += [np.repeat(v[None], 5, 0) for v in lm.values()]
    tr = MarkerTrajectories(tuple(names), rate, np.stack(trial, 1), "trial")
    st = MarkerTrajectories(tuple(st_names), rate, np.stack(static, 1), "static")
    folder = tmp / "synthetic"
    folder.mkdir(exist_ok=True)
    write_vicon_csv_for_test(tr, folder / "S01FR1.csv")
    write_vicon_csv_for_test(st, folder / "S01_static.csv")
    return {"gh": gh, "elbow": elbow, "wrist": wrist, "t": t, "folder": folder}


def write_vicon_csv_for_test(traj: MarkerTrajectories, path: Path) -> None:
    """A Vicon Nexus Trajectories CSV as Nexus writes it (BOM, 5 header lines, mm)."""
    with open(path, "w", encoding="utf-8-sig", newline="") as f:
        w = csv.writer(f)
        w.writerow(["Trajectories"])
        w.writerow([f"{traj.rate_hz:g}"])
        w.writerow(["", ""] + [c for n in traj.names for c in (f"S01:{n}", "", "")])
        w.writerow(["Frame", "Sub Frame"] + ["X", "Y", "Z"] * len(traj.names))
        w.writerow(["", ""] + ["mm"] * 3 * len(traj.names))
        for i, row in enumerate(traj.positions * 1e3):
            w.writerow([i + 1, 0] + ["" if not np.isfinite(v) else repr(float(v)) for v in row.ravel()])


# ----------------------------------------------------------------------------- readers

@needs_data
def test_vicon_csv_reader_gives_metres_and_the_files_values():
    traj = read_vicon_csv(UE_ADL / "ADL001FR1.csv")
    with open(UE_ADL / "ADL001FR1.csv", encoding="utf-8-sig") as f:
        rows = list(csv.reader(f))
    assert traj.rate_hz == 100.0 and traj.n_frames == sum(1 for r in rows[5:] if r and r[0])
    assert traj.names[0] == "RSHO1" and "STRN" in traj.names
    np.testing.assert_allclose(traj.marker("RSHO1")[0], [float(v) / 1000 for v in rows[5][2:5]], rtol=0, atol=1e-12)
    assert np.isnan(traj.marker("RLEP")).all()  # landmarks live in the static trial only


def test_trc_and_c3d_round_trip_the_trajectories(tmp_path):
    rng = np.random.default_rng(3)
    pos = rng.normal(size=(50, 4, 3))
    pos[7, 2] = np.nan
    traj = MarkerTrajectories(("A", "B", "C", "D"), 120.0, pos, "mem")
    back = read_trc(write_trc(traj, tmp_path / "t.trc"))
    assert back.names == traj.names and back.rate_hz == 120.0
    np.testing.assert_allclose(back.positions, pos, atol=1e-12)
    assert np.isnan(back.positions[7, 2]).all() and np.isfinite(back.positions[8]).all()
    c3d = read_c3d(write_c3d(traj, tmp_path / "t.c3d"))
    assert c3d.names == traj.names and c3d.rate_hz == 120.0
    np.testing.assert_allclose(c3d.positions, pos, atol=1e-6)  # C3D stores float32 millimetres
    assert np.array_equal(np.isnan(c3d.positions), np.isnan(pos))
    assert read_trajectories(tmp_path / "t.trc").names == traj.names


def test_readers_name_the_file_and_what_was_expected(tmp_path):
    bad = tmp_path / "x.csv"
    bad.write_text("Something else\n", encoding="utf-8")
    with pytest.raises(ValueError, match=r"x\.csv.*Trajectories"):
        read_vicon_csv(bad)
    with pytest.raises(ValueError, match=r"unknown marker file type"):
        read_trajectories(tmp_path / "x.mat")
    traj = MarkerTrajectories(("A",), 100.0, np.zeros((3, 1, 3)), "mem")
    path = write_trc(traj, tmp_path / "u.trc")
    path.write_text(path.read_text().replace("\tmm\t", "\tinch\t"))
    with pytest.raises(ValueError, match=r"u\.trc.*inch"):
        read_trc(path)


# ----------------------------------------------------------------------------- clusters

def test_rigid_fit_recovers_known_poses_with_markers_missing():
    rng = np.random.default_rng(1)
    rot = Rotation.random(20, random_state=2).as_matrix()
    p = rng.normal(size=(20, 3))
    pts = np.einsum("fij,mj->fmi", rot, CLUSTER) + p[:, None]
    pts[3, 1] = np.nan          # one marker unseen: 3 left, still a pose
    pts[5, :2] = np.nan         # two unseen: no pose
    r, q, seen = rigid_fit(CLUSTER, pts)
    assert seen.tolist() == [i != 5 for i in range(20)]
    np.testing.assert_allclose(r[seen], rot[seen], atol=1e-12)
    np.testing.assert_allclose(q[seen], p[seen], atol=1e-12)


def test_rigid_fit_about_a_pivot_carries_the_pivot_and_recovers_the_rotation():
    rng = np.random.default_rng(3)
    rot = Rotation.random(20, random_state=4).as_matrix()
    pivot0 = np.array([0.01, -0.02, 0.15])
    pivot = rng.normal(size=(20, 3))
    pts = np.einsum("fij,mj->fmi", rot, CLUSTER - pivot0) + pivot[:, None]
    r, q, seen = rigid_fit(CLUSTER, pts, (pivot0, pivot))
    np.testing.assert_allclose(r, rot, atol=1e-12)
    np.testing.assert_allclose(np.einsum("fij,j->fi", r, pivot0) + q, pivot, atol=1e-12)
    # markers sliding on the skin: the pivot is still carried exactly, the rotation is the best one about it
    r2, q2, _ = rigid_fit(CLUSTER, pts + rng.normal(scale=0.002, size=pts.shape), (pivot0, pivot))
    np.testing.assert_allclose(np.einsum("fij,j->fi", r2, pivot0) + q2, pivot, atol=1e-12)
    assert np.degrees(Rotation.from_matrix(np.swapaxes(r2, 1, 2) @ rot).magnitude()).max() < 10.0


def test_short_gaps_are_bridged_and_long_ones_refused_naming_the_frames():
    t = np.arange(200) / 100.0
    x = np.stack([np.sin(t), np.cos(t), t ** 2], -1)
    seen = np.ones(200, bool)
    seen[50:60] = False
    np.testing.assert_allclose(bridge(x, seen, 100.0, 0.25, "m")[50:60], x[50:60], atol=1e-6)
    seen[100:140] = False
    with pytest.raises(ValueError, match=r"m: unseen in frames 101-140 \(0\.40 s"):
        bridge(x, seen, 100.0, 0.25, "m")


def test_score_finds_the_common_centre_of_two_moving_segments():
    rng = np.random.default_rng(4)
    centre = np.array([0.1, -0.2, 0.3])
    ra = Rotation.from_rotvec(rng.normal(scale=0.1, size=(200, 3))).as_matrix()
    rb = Rotation.from_rotvec(rng.normal(scale=0.8, size=(200, 3))).as_matrix()
    move = rng.normal(scale=0.01, size=(200, 3))
    # both segments rotate about the centre, which itself moves with segment a
    c_now = np.einsum("fij,j->fi", ra, centre) + move
    pa = c_now - np.einsum("fij,j->fi", ra, centre)
    pb = c_now - np.einsum("fij,j->fi", rb, centre)
    c_a, c_b, excitation = score_centre(ra, pa, rb, pb)
    np.testing.assert_allclose(c_a, centre, atol=1e-9)
    np.testing.assert_allclose(c_b, centre, atol=1e-9)
    assert excitation > 0.1


def _chain_pose(turns: dict[str, Rotation]) -> dict:
    """A pose of the arm chain (girdle, upper arm, forearm, hand) with each segment turned
    by ``turns[segment]`` (world frame) about its origin, from a fixed set of points."""
    base = {"acromion": [0.18, -0.3, 0.4], "other_acromion": [-0.18, -0.3, 0.4], "sternum": [0.0, -0.25, 0.33],
            "scap_x": [0.28, -0.3, 0.4], "scap_y": [0.18, -0.2, 0.4], "gh": [0.17, -0.31, 0.36],
            "elbow": [0.17, -0.26, 0.07], "lep": [0.2, -0.26, 0.07], "mep": [0.14, -0.26, 0.07],
            "wrist": [0.17, -0.01, 0.07], "spr": [0.15, -0.01, 0.075], "spu": [0.19, -0.01, 0.065],
            "hand": [0.17, 0.07, 0.07], "hand_x": [0.17, 0.17, 0.07], "hand_y": [0.07, 0.07, 0.07]}
    base = {k: np.array(v) for k, v in base.items()}
    out = {k: base[k] for k in ROOTS}
    total = Rotation.identity()
    for (origin, points), name in zip(SEGMENTS, ("girdle", "upper_arm", "forearm", "hand")):
        total = turns.get(name, Rotation.identity()) * total
        for k in points:  # each point keeps its offset from the origin in the segment's own frame
            out[k] = out[origin] + total.apply(base[k] - base[origin])
    return out


def test_a_rest_turns_each_segment_rigidly_from_one_pose_to_the_next():
    a = _chain_pose({"girdle": Rotation.from_rotvec([0.05, 0.0, 0.1]), "upper_arm": Rotation.from_rotvec([-1.2, 0.2, 0.3])})
    b = _chain_pose({"girdle": Rotation.from_rotvec([-0.05, 0.1, 0.0]), "upper_arm": Rotation.from_rotvec([0.1, 0.0, -0.4]),
                     "forearm": Rotation.from_rotvec([0.9, 0.0, 0.0]), "hand": Rotation.from_rotvec([0.0, 0.5, 0.2])})
    b = {k: v + [0.01, 0.02, -0.01] for k, v in b.items()}  # the trunk moved too
    rest = rigid_blend(a, b, 101)
    for k in a:
        np.testing.assert_allclose(rest[k][0], a[k], atol=1e-12)
        np.testing.assert_allclose(rest[k][-1], b[k], atol=1e-12)
    for origin, points in SEGMENTS:  # lengths from the origin and between the segment's points kept
        for i, p in enumerate(points):
            np.testing.assert_allclose(np.linalg.norm(rest[p] - rest[origin], axis=1), np.linalg.norm(a[p] - a[origin]), atol=1e-12)
            for q in points[i + 1:]:
                np.testing.assert_allclose(np.linalg.norm(rest[p] - rest[q], axis=1), np.linalg.norm(a[p] - a[q]), atol=1e-12)
    # half way (s = 0.5 of minimum jerk at the middle frame): the upper arm turned half its angle
    def angle(u, v):
        return np.arccos(np.clip(u @ v / np.linalg.norm(u) / np.linalg.norm(v), -1, 1))
    ua, ub, um = (x["elbow"] - x["gh"] for x in (a, b, {k: v[50] for k, v in rest.items()}))
    assert angle(ua, ub) > 1.0
    assert angle(ua, um) == pytest.approx(0.5 * angle(ua, ub), abs=0.02)
    with pytest.raises(ValueError, match=r"channels \['thumb'\] are neither a root nor on a segment"):
        rigid_blend({**a, "thumb": a["hand"]}, {**b, "thumb": b["hand"]}, 10)


# ----------------------------------------------------------------------------- the motion

def test_motion_from_a_synthetic_arm_gives_its_joint_centres(tmp_path):
    truth = _synthetic(tmp_path)
    motion = load_recorded_motion([truth["folder"] / "S01FR1.csv"], options=MotionOptions(cutoff_hz=15.0))
    assert motion.arm_side == "right" and "SCoRE" in motion.gh_method
    t0, t1 = motion.trial_spans[0]
    inner = slice(20, -20)  # away from the filter's edges
    kin = motion.evaluate(t0 + truth["t"][inner])
    # invariant to the lab-to-robot frame: distances between the centres
    for a, b in (("gh", "elbow"), ("elbow", "wrist"), ("gh", "wrist")):
        true_d = np.linalg.norm(truth[a] - truth[b], axis=1)[inner]
        est_d = np.linalg.norm(getattr(kin, {"gh": "shoulder"}.get(a, a)) - getattr(kin, {"gh": "shoulder"}.get(b, b)), axis=1)
        np.testing.assert_allclose(est_d, true_d, atol=1e-3)
    true_disp = np.linalg.norm(truth["gh"] - truth["gh"][:10].mean(0), axis=1)[inner]
    np.testing.assert_allclose(np.linalg.norm(kin.shoulder - motion.nominal_shoulder, axis=1), true_disp, atol=1e-3)
    # the upper-arm frame: x along GH->elbow, z along the epicondyle axis (lateral, right arm)
    xa = kin.upper_arm_rot[:, :, 0]
    np.testing.assert_allclose(np.einsum("ni,ni->n", xa, kin.elbow - kin.shoulder),
                               np.linalg.norm(kin.elbow - kin.shoulder, axis=1), atol=1e-9)
    assert [c.label for c in motion.cycles()] == ["proper"]


def test_a_rigid_humerus_keeps_its_length_where_the_upper_arm_cluster_slides(tmp_path):
    truth = _synthetic(tmp_path, slide_m=0.008)
    inner = slice(20, -20)
    true_length = np.linalg.norm(truth["elbow"] - truth["gh"], axis=1)[inner]
    lengths, elbow_error = {}, {}
    for rigid in (True, False):
        motion = load_recorded_motion([truth["folder"] / "S01FR1.csv"],
                                      options=MotionOptions(cutoff_hz=15.0, rigid_humerus=rigid))
        kin = motion.evaluate(motion.trial_spans[0][0] + truth["t"][inner])
        lengths[rigid] = np.linalg.norm(kin.elbow - kin.shoulder, axis=1)
        # the elbow's distance from the (unmoved) wrist: invariant to the lab-to-robot frame
        elbow_error[rigid] = np.abs(np.linalg.norm(kin.wrist - kin.elbow, axis=1)
                                    - np.linalg.norm(truth["wrist"] - truth["elbow"], axis=1)[inner])
    # the rigid humerus is as long in every frame as the skin clusters on the median (within the GH fit's
    # error: SCoRE sees the sliding cluster too, 2 mm here); the skin clusters' one slides
    np.testing.assert_allclose(lengths[True], true_length, atol=3e-3)
    assert np.ptp(lengths[True]) < 1e-3 and np.ptp(lengths[False]) > 0.012
    rms = {k: float(np.sqrt(np.mean(v ** 2))) for k, v in elbow_error.items()}
    assert elbow_error[True].max() < 3e-3 and rms[True] < 0.6 * rms[False]  # measured 1.2 mm against 2.0 mm


def test_added_lean_moves_the_shoulder_by_its_size_keeps_the_hand_and_labels_the_trial(tmp_path):
    truth = _synthetic(tmp_path)
    f = truth["folder"] / "S01FR1.csv"
    plain = load_recorded_motion([f, f], options=MotionOptions(cutoff_hz=15.0))
    lean = load_recorded_motion([f, f], options=MotionOptions(cutoff_hz=15.0, lean_m=0.12, lean_trials="odd"))
    assert [c.label for c in lean.cycles()] == ["compensatory", "proper"]  # by the rule on the true shoulder
    (a0, a1), (b0, b1) = lean.trial_spans
    mid = np.linspace(a0 + 0.45 * (a1 - a0), a0 + 0.55 * (a1 - a0), 20)  # the lean's plateau
    k_lean, k_plain = lean.evaluate(mid), plain.evaluate(mid)
    np.testing.assert_allclose(np.linalg.norm(k_lean.shoulder - k_plain.shoulder, axis=1), 0.12, atol=2e-3)
    np.testing.assert_allclose(k_lean.hand, k_plain.hand, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(k_lean.elbow - k_lean.shoulder, axis=1),
                               np.linalg.norm(k_plain.elbow - k_plain.shoulder, axis=1), atol=1e-3)
    assert lean.cycles()[0].fraction_outside > 0.4 and lean.cycles()[1].fraction_outside == 0.0
    np.testing.assert_allclose(lean.evaluate(np.linspace(b0, b1, 30)).shoulder,
                               plain.evaluate(np.linspace(b0, b1, 30)).shoulder, atol=1e-3)


def test_marker_map_is_chosen_by_the_marker_names_and_a_bad_map_names_its_field(tmp_path):
    truth = _synthetic(tmp_path)
    names = set(read_trajectories(truth["folder"] / "S01FR1.csv").names)
    mm, sides = choose_marker_map(names)
    assert mm.name == "ue_adl" and sides == ["right"]
    with pytest.raises(ValueError, match="no shipped marker map"):
        choose_marker_map({"A", "B"})
    bad = tmp_path / "bad.toml"
    bad.write_text(Path(load_marker_map("ue_adl").source).read_text().replace("[markers]", "[markerz]"))
    with pytest.raises(ValueError, match=r"bad\.toml: unknown field .markerz."):
        load_marker_map(bad)


def test_a_long_marker_gap_is_refused_naming_file_markers_and_frames(tmp_path):
    truth = _synthetic(tmp_path)
    f = truth["folder"] / "S01FR1.csv"
    traj = read_trajectories(f)
    pos = traj.positions.copy()
    for m in ("RUAR1", "RUAR2"):
        pos[100:180, traj.index(m)] = np.nan
    write_vicon_csv_for_test(MarkerTrajectories(traj.names, traj.rate_hz, pos, ""), f)
    with pytest.raises(ValueError, match=r"S01FR1\.csv: upper_arm cluster \(RUAR1, RUAR2, RUAR3, RUAR4\): marker\(s\) RUAR1, RUAR2 unseen in frames 101-180"):
        load_recorded_motion([f])


@needs_data
def test_shipped_subject_gives_plausible_segments_for_each_arm():
    for side, other in (("R", "left"), ("L", "right")):
        files = sorted(UE_ADL.glob(f"ADL001F{side}[0-9].csv"))
        motion = load_recorded_motion(files)
        assert motion.arm_side != other
        kin = motion.evaluate(np.arange(0.0, motion.duration, 0.02))
        upper = np.linalg.norm(kin.elbow - kin.shoulder, axis=1)
        fore = np.linalg.norm(kin.wrist - kin.elbow, axis=1)
        # the authors measured 325 mm acromion-epicondyle; the GH centre lies below the acromion
        assert 0.26 < np.median(upper) < 0.33 and np.std(upper) < 0.01
        # the rests between trials keep the upper arm's length (a linear blend of every point
        # shortened it by 3 cm mid-rest)
        in_trials = np.zeros(len(kin.t), bool)
        for t0, t1 in motion.trial_spans:
            in_trials |= (kin.t >= t0) & (kin.t < t1)
        assert upper[~in_trials].min() > upper[in_trials].min() - 0.002
        # a rigid humerus in each trial (the skin clusters' GH-elbow distance moves by 6-17 mm)
        for t0, t1 in motion.trial_spans:
            inner = (kin.t >= t0 + 0.2) & (kin.t < t1 - 0.2)  # away from the low-pass filter's reach into the rests
            assert np.ptp(upper[inner]) < 0.002
        assert 0.22 < np.median(fore) < 0.27 and np.std(fore) < 0.01
        assert all(c.label == "proper" and c.fraction_outside == 0.0 for c in motion.cycles())
    with pytest.raises(ValueError, match="different arms"):
        load_trials([UE_ADL / "ADL001FR1.csv", UE_ADL / "ADL001FL1.csv"])


def test_a_mirrored_arm_is_the_reflection_of_the_recorded_one(tmp_path):
    truth = _synthetic(tmp_path)
    f = [truth["folder"] / "S01FR1.csv"]
    plain = load_recorded_motion(f, options=MotionOptions(cutoff_hz=15.0))
    mirror = load_recorded_motion(f, options=MotionOptions(cutoff_hz=15.0, mirror=True))
    assert plain.arm_side == "right" and mirror.arm_side == "left"
    t = np.linspace(*plain.trial_spans[0], 50)
    a, b = plain.evaluate(t), mirror.evaluate(t)
    flip = np.array([-1.0, 1.0, 1.0])
    for name in ("shoulder", "elbow", "wrist", "hand"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name) * flip, atol=1e-12)
    np.testing.assert_allclose(b.elbow_flexion, a.elbow_flexion, atol=1e-12)
    for name in ("upper_arm_rot", "trunk_rot", "scapula_rot", "hand_rot"):
        rb = getattr(b, name)
        np.testing.assert_allclose(np.linalg.det(rb), 1.0, atol=1e-9)  # proper rotations
    # reflected frames: P R P for the thorax and girdle (axes right/forward/up on both sides)
    p = np.diag(flip)
    np.testing.assert_allclose(b.scapula_rot, p @ a.scapula_rot @ p, atol=1e-9)
    np.testing.assert_allclose(b.trunk_rot, p @ a.trunk_rot @ p, atol=1e-9)
    np.testing.assert_allclose(b.girdle_angles, a.girdle_angles, atol=1e-9)


def test_marker_map_fields_are_checked_naming_the_field(tmp_path):
    text = Path(load_marker_map("ue_adl").source).read_text()
    cases = {'up_axis = "+z"': ('up_axis = "up"', r"field 'up_axis': expected one of"),
             'hand = ["{S}HAN1", "{S}HAN2", "{S}HAN3", "{S}HAN4"]': ('hand = ["{S}HAN1"]', r"field 'clusters.hand'"),
             'cluster = "forearm" }': ('cluster = "thigh" }', r"field 'landmarks.radial_styloid.cluster'")}
    for old, (new, message) in cases.items():
        f = tmp_path / "m.toml"
        f.write_text(text.replace(old, new, 1))
        with pytest.raises(ValueError, match=rf"m\.toml: {message}"):
            load_marker_map(f)
