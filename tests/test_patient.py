"""The scripted virtual patient (tracking.sim.patient): issue-2 acceptance on the shoulder
displacement, margins for downstream trackers, smoothness, determinism, mirroring."""
import numpy as np
import pytest

from tracking.sim.kinematics import BodyKinematics
from tracking.truth.cycles import Cycle
from tracking.sim.patient import make_patient_motion
from tracking.body.subject import list_subjects, load_subject

SUBJECTS = list_subjects()


@pytest.fixture(scope="module")
def proper_and_comp():
    return {(s, prof): make_patient_motion(s, prof, "rectangle", seed=7)
            for s in SUBJECTS for prof in ("proper", "compensatory")}


def displacement(m, t):
    return np.linalg.norm(m.evaluate(t).shoulder - m.nominal_shoulder, axis=1)


def test_proper_median_displacement_2_to_6_cm(proper_and_comp):
    for s in SUBJECTS:
        m = proper_and_comp[(s, "proper")]
        med = np.median(displacement(m, np.arange(2.0, m.duration, 0.01)))
        assert 0.02 <= med <= 0.06, (s, med)
        cyc = m.cycles()
        assert all(c.label == "proper" for c in cyc)
        # margin for trackers with ~2 cm error: never long outside 8 cm
        assert m.fractions_outside(0.08).max() < 0.12, s
        assert max(c.fraction_outside for c in cyc) < 0.2


def test_compensatory_exceeds_10_cm_for_over_20_percent_of_every_cycle(proper_and_comp):
    for s in SUBJECTS:
        m = proper_and_comp[(s, "compensatory")]
        cyc = m.cycles()
        assert len(cyc) >= 20 and all(c.label == "compensatory" for c in cyc)
        assert min(c.fraction_outside for c in cyc) > 0.20
        assert m.fractions_outside(0.12).min() > 0.35, s  # margin
        d = displacement(m, np.arange(5.0, m.duration, 0.01))
        assert 0.12 <= d.mean() <= 0.17 and d.max() <= 0.30, (s, d.mean(), d.max())


def test_cycle_times_and_variation(proper_and_comp):
    for prof, nominal in (("proper", 4.6), ("compensatory", 5.4)):
        T = np.array([c.t_end - c.t_start for s in SUBJECTS for c in proper_and_comp[(s, prof)].cycles()[1:]])
        assert abs(T.mean() - nominal) < 0.15
        assert T.std() > 0.05 and T.min() > 0.8 * nominal and T.max() < 1.2 * nominal


def test_paper_profile_labels_and_counts():
    m = make_patient_motion("S2", "paper", "rectangle", seed=0)
    assert 450 <= m.duration <= 500
    labels = [c.label for c in m.cycles()]
    n = {lab: labels.count(lab) for lab in ("proper", "transition", "compensatory")}
    assert 42 <= n["proper"] <= 50 and 9 <= n["transition"] <= 18 and 32 <= n["compensatory"] <= 40, n
    # labels in order proper -> transition -> compensatory
    order = {"proper": 0, "transition": 1, "compensatory": 2}
    assert np.all(np.diff([order[x] for x in labels]) >= 0)
    for c in m.cycles():
        if c.label == "proper":
            assert c.fraction_outside < 0.2
        if c.label == "compensatory":
            assert c.fraction_outside > 0.2


def test_static_lean_holds_a_forward_posture():
    m = make_patient_motion("S4", "static-lean", "rectangle", seed=1)
    t = np.arange(40.0, m.duration, 0.05)
    k = m.evaluate(t)
    d = k.shoulder - m.nominal_shoulder
    assert m.duration >= 180
    assert np.all(np.linalg.norm(d, axis=1) > 0.10) and np.median(d[:, 1]) > 0.10
    assert np.std(np.linalg.norm(d, axis=1)) < 0.012  # held: the trunk hardly moves
    assert np.ptp(k.hand[:, 0]) > 0.3  # while the hand keeps tracing the path


def test_hand_follows_the_path_and_nominal_is_upright_start():
    m = make_patient_motion("S1", "paper", "rectangle", seed=2)
    t = np.linspace(0, m.duration, 20000)
    k = m.evaluate(t)
    assert np.max(m.path.distance(k.hand)) < 0.03  # path jitter of 1-2 cm
    np.testing.assert_allclose(m.evaluate(np.array([0.0])).shoulder[0], m.nominal_shoulder, atol=1e-9)
    assert np.all(np.abs(k.trunk_angles[0]) < 1e-9)
    # segment lengths preserved
    s = m.subject
    np.testing.assert_allclose(np.linalg.norm(k.elbow - k.shoulder, axis=1), s.upper_arm_length, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(k.wrist - k.elbow, axis=1), s.forearm_length, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(k.hand - k.wrist, axis=1), s.hand_length, atol=1e-9)
    assert np.degrees(k.elbow_flexion).min() > 15.0
    for key in ("trunk_rot", "scapula_rot", "upper_arm_rot", "forearm_rot", "hand_rot"):
        r = getattr(k, key)
        assert np.abs(np.einsum("nji,njk->nik", r, r) - np.eye(3)).max() < 1e-9
        assert np.allclose(np.linalg.det(r), 1.0)
    # the elbow centre lies on the flexion axis z_A through the elbow; x_F along the forearm
    np.testing.assert_allclose(k.forearm_rot[:, :, 0], (k.wrist - k.elbow) / s.forearm_length, atol=1e-9)
    assert np.abs(np.einsum("ni,ni->n", k.upper_arm_rot[:, :, 2], k.forearm_rot[:, :, 0])).max() < 1e-9


def test_evaluate_is_smooth_for_numeric_derivatives():
    m = make_patient_motion("S3", "paper", "rectangle", seed=4)
    for t0 in (0.0, 100.0, 230.0, 300.0):  # start from rest, proper, transition
        for h in (1e-3, 5e-4):
            t = np.arange(t0 - 0.5, t0 + 12.0, h)
            k = m.evaluate(t)
            for name in ("shoulder", "elbow", "wrist", "hand", "acromion"):
                x = getattr(k, name)
                acc = np.abs(np.diff(x, 2, axis=0)).max() / h**2
                jerk = np.abs(np.diff(x, 3, axis=0)).max() / h**3
                assert acc < 6.0 and jerk < 200.0, (t0, h, name, acc, jerk)  # C2: bounded as h -> 0
            ang = np.abs(np.diff(k.trunk_angles, 2, axis=0)).max() / h**2
            assert ang < 20.0


def test_evaluate_accepts_any_times():
    m = make_patient_motion("S1", "proper", "rectangle", seed=0, duration=30.0)
    assert m.duration == pytest.approx(30.0)
    k = m.evaluate(np.array([-5.0, -1e-3, 0.0, 1e-3, 29.999, 30.0, 31.0, 100.0]))
    assert isinstance(k, BodyKinematics) and len(k) == 8
    for name in ("shoulder", "elbow", "hand", "upper_arm_rot"):
        assert np.all(np.isfinite(getattr(k, name)))
    np.testing.assert_allclose(k.shoulder[0], m.nominal_shoulder, atol=1e-9)  # at rest before the start
    assert len(m.evaluate(12.5)) == 1
    idx = m.evaluate(np.linspace(0, 30, 7))
    one = idx.select(slice(2, 3))
    np.testing.assert_allclose(one.hand[0], m.evaluate(np.array([10.0])).hand[0])


def test_determinism_and_seeds():
    a = make_patient_motion("S2", "transition", "rectangle", seed=5, duration=60.0)
    b = make_patient_motion("S2", "transition", "rectangle", seed=5, duration=60.0)
    c = make_patient_motion("S2", "transition", "rectangle", seed=6, duration=60.0)
    t = np.linspace(0, 60, 3001)
    ka, kb, kc = a.evaluate(t), b.evaluate(t), c.evaluate(t)
    for name in ("shoulder", "elbow", "hand", "upper_arm_rot", "phase"):
        assert np.array_equal(getattr(ka, name), getattr(kb, name))
    assert np.abs(ka.shoulder - kc.shoulder).max() > 0.005
    assert a.cycles() == b.cycles()


def test_left_arm_mirrors_right():
    t = np.linspace(0, 60, 2001)
    r = make_patient_motion(load_subject("S3"), "transition", "rectangle", seed=3, duration=60.0)
    l = make_patient_motion(load_subject("S3", arm_side="left"), "transition", "rectangle", seed=3, duration=60.0)
    assert l.arm_side == "left"
    kr, kl = r.evaluate(t), l.evaluate(t)
    m = np.diag([-1.0, 1.0, 1.0])
    f = np.diag([1.0, 1.0, -1.0])
    np.testing.assert_allclose(l.nominal_shoulder, m @ r.nominal_shoulder, atol=1e-12)
    for name in ("shoulder", "elbow", "wrist", "hand", "acromion"):
        np.testing.assert_allclose(getattr(kl, name), getattr(kr, name) @ m, atol=1e-9)
    np.testing.assert_allclose(kl.trunk_rot, m @ kr.trunk_rot @ m, atol=1e-9)
    for name in ("upper_arm_rot", "forearm_rot", "hand_rot"):  # mirrored axes, z flipped (right-handed)
        np.testing.assert_allclose(getattr(kl, name), m @ getattr(kr, name) @ f, atol=1e-9)
    for name in ("trunk_angles", "girdle_angles", "elbow_flexion", "pronation", "wrist_angles"):
        np.testing.assert_allclose(getattr(kl, name), getattr(kr, name), atol=1e-9)
    assert [c.fraction_outside for c in l.cycles()] == pytest.approx([c.fraction_outside for c in r.cycles()])


@pytest.mark.parametrize("level", ["circle", "figure8", "reaching"])
def test_other_levels(level):
    m = make_patient_motion("S5", "proper", level, seed=1, duration=60.0)
    k = m.evaluate(np.linspace(0, 60, 3001))
    assert np.max(m.path.distance(k.hand)) < 0.03
    cyc = m.cycles()
    assert len(cyc) >= 8 and all(isinstance(c, Cycle) for c in cyc)


def test_five_subjects_paper_trials_give_400_cycles_all_classified_by_the_truth_rule():
    n = {"proper": 0, "compensatory": 0}
    for s in SUBJECTS:
        for c in make_patient_motion(s, "paper", "rectangle", seed=0).cycles():
            if c.label in n:
                n[c.label] += 1
                assert (c.fraction_outside > 0.2) == (c.label == "compensatory"), (s, c)
    assert n["proper"] + n["compensatory"] >= 400 and n["proper"] >= 200 and n["compensatory"] >= 150, n


def test_duration_ends_early_or_holds_the_last_segment():
    early = make_patient_motion("S1", "paper", "rectangle", seed=0, duration=70.0)
    assert early.duration == 70.0 and {c.label for c in early.cycles()} == {"proper"}
    assert len(early.cycles()) >= 13
    # the same session, ended early: identical motion and cycles up to 70 s
    whole = make_patient_motion("S1", "paper", "rectangle", seed=0)
    t = np.linspace(0.0, 70.0, 701)
    a, b = early.evaluate(t), whole.evaluate(t)
    assert np.array_equal(a.shoulder, b.shoulder) and np.array_equal(a.hand, b.hand)
    assert [c.t_end for c in early.cycles()] == [c.t_end for c in whole.cycles()[: len(early.cycles())]]
    long = make_patient_motion("S1", "compensatory", "rectangle", seed=0, duration=200.0)
    cyc = long.cycles()
    assert cyc[-1].t_end <= 200.0 and cyc[-1].t_end > 190.0 and all(c.label == "compensatory" for c in cyc)
    assert min(c.fraction_outside for c in cyc) > 0.2
    with pytest.raises(ValueError, match="duration"):
        make_patient_motion("S1", "proper", "rectangle", duration=-1.0)
