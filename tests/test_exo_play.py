"""The exercise-driven exoskeleton patient: the scripted patient (profiles, levels) seated in
the exoskeleton with its two cameras, through the source selection and the game.

Numbers against the simulation's truth; the rendering tests are kept short (a few
hundred frames); the 12-s game session (800 rendered frames) and the 40-s coverage runs
are slow, and so is the whole session, tests/test_exo_play_session.py."""
from __future__ import annotations

import argparse

import numpy as np
import pytest

from tracking.sim.truth import gh_angles_yxz


@pytest.fixture(scope="module")
def proper_src():
    from tracking.sim.exo_source import exercise_exo_source

    return exercise_exo_source("S1", "proper", "rectangle", seed=0, duration=12.0)


def test_dataset_gh_truth_is_the_body_yxz():
    """The dataset's GH-angle profile and the YXZ angles of its body kinematics (the
    function the exercise truth uses) are the same quantity."""
    from tracking.sim.exo_source import SimulatedExoSource

    src = SimulatedExoSource("COMB", "S1", samples=40)
    gh = gh_angles_yxz(src.truth.kin.scapula_rot, src.truth.kin.upper_arm_rot, "right")
    assert np.abs(gh - src.truth.gh).max() < 1e-9
    assert src.truth.cycles == [] and src.motion is None and src.info.name == "simulated-exo:COMB:S1"


def test_exercise_source_is_the_scripted_patient_in_the_level_frame(proper_src):
    src = proper_src
    m, tr = src.motion, src.truth
    from tracking.optical.pose_chain import arm_gh_angles

    kin = m.evaluate(tr.t)  # the scripted patient at the frames' times drives the body
    assert np.abs(tr.kin.hand - kin.hand).max() < 1e-12
    # the truth's GH angles are those of the arm referred to the acromion marker through the
    # true mount (Eq. 10, the optical chain), and its GH centre is the marker chain's (Eq. 8)
    assert np.abs(tr.gh - arm_gh_angles(tr.markers["m0"], tr.mounts["T_G_m0"], tr.joints["arm"])).max() < 1e-9
    assert np.abs((tr.markers["m0"] @ tr.mounts["T_G_m0"])[:, :3, 3] - kin.shoulder).max() < 1e-9
    # the device's calibrated shoulder and the set-up's path centre are the level's placement
    assert np.allclose(src.info.nominal_shoulder, m.nominal_shoulder, atol=1e-12)
    assert np.allclose(tr.nominal_shoulder, m.nominal_shoulder, atol=1e-12)
    assert np.allclose([src.info.params[f"path_centre_{a}_m"] for a in "xyz"], m.path.centre, atol=1e-12)
    # cycle table with labels, for the session's truth labels
    assert tr.cycles == m.cycles() and len(tr.cycles) >= 2
    assert {c.label for c in tr.cycles} == {"proper"}
    # frames within the motion, encoders and frames at 66.6 Hz
    assert tr.t[-1] <= m.duration and len(tr.t) == len(tr.t_exo) == len(src.encoders)
    assert src.info.robot_kind == "exoskeleton" and "proper/rectangle" in src.info.name


def test_exercise_fit_is_the_dataset_fit_translated(proper_src):
    """One robot frame: the exoskeleton is fitted to the patient where the level seats it,
    the same fit as for the datasets (hip at hip_position) moved rigidly."""
    from tracking.sim.exoskeleton import BASE_OFFSET
    from tracking.sim.exo_source import SimulatedExoSource

    ds = SimulatedExoSource("SFE", "S1", samples=10)
    a, b = proper_src.truth.fit, ds.truth.fit
    shift = np.asarray(proper_src.info.nominal_shoulder) - np.asarray(ds.info.nominal_shoulder)
    assert np.allclose(a.base - b.base, shift, atol=1e-12)
    assert np.allclose(a.base - proper_src.motion.nominal_shoulder, BASE_OFFSET, atol=1e-12)
    assert a.lengths == b.lengths
    for cam in ("r0", "r1"):
        assert np.abs(a.T_cam_link_nominal[cam] - b.T_cam_link_nominal[cam]).max() < 1e-8
    # design mounts of the markers (what the tracker is given) equal too
    assert np.abs(proper_src.design.T_G_m0 - ds.design.T_G_m0).max() < 1e-9


def test_motion_hip_without_a_placement_is_under_the_nominal_shoulder():
    """A PatientMotion without ``hip`` is seated so that the fitting posture's GH centre is
    its nominal shoulder (for the scripted patient: its placement's hip)."""
    from tracking.sim.patient import make_patient_motion
    from tracking.sim.exo_source import motion_hip

    m = make_patient_motion("S1", "proper", "circle", 0, 5.0)

    class NoHip:
        nominal_shoulder = m.nominal_shoulder

    assert np.allclose(motion_hip(NoHip(), m.subject), m.hip, atol=1e-12)
    assert np.allclose(motion_hip(m, m.subject), m.hip, atol=0.0)


def test_exercise_source_refuses_what_it_cannot_model():
    from tracking.sim.patient import make_patient_motion
    from tracking.sim.exo_source import SimulatedExoSource, exercise_exo_source

    motion = make_patient_motion("S1", "proper", "rectangle", 0, 5.0)
    with pytest.raises(ValueError, match="dataset .* or a motion"):
        SimulatedExoSource("COMB", motion=motion)
    with pytest.raises(ValueError, match="not the motion's subject"):
        SimulatedExoSource(subject="S2", motion=motion)
    from tracking.body.subject import load_subject

    with pytest.raises(ValueError, match="moves the right arm, subject 'S1' has arm_side 'left'"):
        SimulatedExoSource(subject=load_subject("S1").with_side("left"), motion=motion)


@pytest.mark.slow
def test_marker_coverage_of_the_rectangle():
    """Geometric coverage (no rendering): the Table 2 datasets keep both markers in view;
    on the rectangle the proper patient mostly does, the compensating one (shoulder ~13 cm
    forward) takes m0 out of r0's view most of the time (documented in docs/optical.md).
    Slow: two 40-s sessions of the exoskeleton following the patient."""
    from tracking.sim.exo_source import SimulatedExoSource, exercise_exo_source

    comb = SimulatedExoSource("COMB", "S1").renderer.markers_in_view()
    assert comb["m0"].all() and comb["m1"].mean() > 0.95
    proper = exercise_exo_source("S1", "proper", "rectangle", duration=40.0)
    comp = exercise_exo_source("S1", "compensatory", "rectangle", duration=40.0)
    vp, vc = proper.renderer.markers_in_view(), comp.renderer.markers_in_view()
    assert vp["m0"].mean() > 0.9 and vp["m1"].mean() > 0.85
    assert vc["m0"].mean() < 0.3
    disp = np.linalg.norm(comp.truth.kin.shoulder - comp.truth.nominal_shoulder, axis=1)
    assert np.median(disp) > 0.10
    # a disk's centre beyond the image border: no pose from the detector, never a wrong one
    from tracking.optical.markers import detect_marker_improved

    beyond = ~comp.renderer.markers_in_view(margin_px=-4.0)["m0"]  # -4 px: the centre >= 1 px outside
    assert beyond.mean() > 0.5 and not (beyond & vc["m0"]).any()
    for i in np.flatnonzero(beyond)[::500][:4]:
        rgb, depth = comp.renderer.render_camera("r0", int(i))
        assert detect_marker_improved(rgb, depth, comp.intr).T is None
    comp.close()


def test_select_opens_the_exoskeleton_patient():
    from tracking.sources.select import add_device_argument, open_source
    from tracking.sim.exo_source import SimulatedExoSource

    p = argparse.ArgumentParser()
    add_device_argument(p)
    assert p.parse_args([]).device == "end-effector"
    assert p.parse_args(["--device", "exoskeleton"]).device == "exoskeleton"
    with pytest.raises(SystemExit):
        p.parse_args(["--device", "armeo"])
    ns = dict(device="exoskeleton", subject="S1", profile="compensatory", exercise="circle", seed=2, duration=4.0)
    src = open_source(["sim"], argparse.Namespace(**ns))
    assert isinstance(src, SimulatedExoSource) and src.info.robot_kind == "exoskeleton"
    assert src.motion.level.name == "circle" and src.motion.profile.name == "compensatory" and src.motion.seed == 2
    assert src.motion.duration == 4.0
    left = open_source(["sim"], argparse.Namespace(**{**ns, "arm": "left"}))
    assert left.info.arm_side == "left" and left.motion.arm_side == "left"
    with pytest.raises(ValueError, match="--sensor-file"):
        open_source(["sim"], argparse.Namespace(**{**ns, "sensor_file": "x.toml"}))
    with pytest.raises(ValueError, match="--device"):
        open_source(["sim"], argparse.Namespace(**{**ns, "device": "armeo"}))


def test_play_options_reach_the_source():
    from game import cli_play
    from game.sources import CALIBRATION_ALLOWANCES_S, source_namespace
    from tracking.level import load_level

    p = argparse.ArgumentParser()
    cli_play.add_arguments(p)
    cfg = cli_play.config_from_args(p.parse_args(["--headless", "--device", "exoskeleton", "--duration", "20"]))
    assert cfg.extra["device"] == "exoskeleton"
    ns = source_namespace(cfg, load_level("rectangle"))
    assert ns.device == "exoskeleton" and ns.duration == 20.0 + CALIBRATION_ALLOWANCES_S["exoskeleton"]
    cfg = cli_play.config_from_args(p.parse_args(["--headless", "--duration", "20"]))
    ns = source_namespace(cfg, load_level("rectangle"))
    assert ns.device == "end-effector" and ns.duration == 20.0 + CALIBRATION_ALLOWANCES_S["end-effector"]


@pytest.mark.slow
def test_exoskeleton_patient_plays_the_rectangle(tmp_path, proper_src):
    """A short proper session through the game: the optical tracker from make_tracker,
    cycles judged and labelled by the truth, truth columns in tracking.csv."""
    from game.runner import SessionRunner, UntilSourceEnds
    from game.session import read_tracking_csv
    from game.settings import PatientSettings
    from tracking.level import load_level

    level = load_level("rectangle")
    r = SessionRunner(proper_src, PatientSettings(robot_kind="exoskeleton"), level, out_dir=tmp_path, hold_s=1.0,
                      path_centre=proper_src.motion.path.centre, end=UntilSourceEnds())
    t = 0.0
    while not r.finished:
        t += 0.05
        r.advance_to(t)
    data = r.close()
    assert data["source"]["info"]["robot_kind"] == "exoskeleton"
    assert np.allclose(data["nominal_shoulder"], proper_src.motion.nominal_shoulder)
    cycles = data["cycles"]
    assert len(cycles) >= 1 and all(c["truth_label"] == "proper" for c in cycles)
    assert all(c["verdict"] == "proper" for c in cycles)
    cols = read_tracking_csv(tmp_path / "tracking.csv")
    ok = cols["status"] == "ok"
    err = np.linalg.norm(np.column_stack([cols[f"shoulder_{a}"] - cols[f"truth_shoulder_{a}"] for a in "xyz"]), axis=1)
    assert ok.sum() > 100 and np.nanmedian(err[ok]) < 0.004


def test_a_replay_keeps_its_own_device(tmp_path):
    """--device applies to --source sim; a replay reports its device, and asking for the
    other one is refused instead of silently ignored."""
    from tracking.sources.recorder import record
    from tracking.sources.select import open_source
    from tracking.sources.synthetic import SyntheticSource

    record(SyntheticSource(0.5), tmp_path / "rec")
    spec = ["replay", str(tmp_path / "rec")]
    src = open_source(spec, argparse.Namespace(device="end-effector"))
    assert src.info.robot_kind == "end-effector"
    src.close()
    with pytest.raises(ValueError, match="--device exoskeleton: the replay source .* reports the robot kind 'end-effector'"):
        open_source(spec, argparse.Namespace(device="exoskeleton"))
