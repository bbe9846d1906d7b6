"""The virtual patient's reaching and demo profiles: every compensatory reach moves the TRUE
shoulder clearly beyond the tolerance for clearly longer than the 1-s time rule, every
proper reach stays clearly inside; the demo profile is proper, transition, compensatory."""
import numpy as np
import pytest

from tracking.compensation import CompensationThresholds, judge_cycle
from tracking.sim.patient import make_patient_motion
from tracking.sim.profiles import get_profile


def longest_beyond(motion, radius):
    """Per complete cycle after the first (from rest): (label, longest stretch s beyond radius m)."""
    t, d, _ = motion.truth_grid()
    out = []
    for c in motion.cycles()[1:]:
        m = (t >= c.t_start) & (t < c.t_end)
        out.append((c.label, judge_cycle(t[m], d[m], CompensationThresholds(radius=radius), cyclic=False)
                    .longest_outside))
    return out


@pytest.mark.parametrize("subject,seed", [("S1", 0), ("S5", 1)])
def test_every_compensatory_reach_is_clearly_outside(subject, seed):
    m = make_patient_motion(subject, "compensatory", "reaching", seed)
    reaches = longest_beyond(m, 0.13)  # tolerance + 3 cm
    assert len(reaches) >= 25 and {lab for lab, _ in reaches} == {"compensatory"}
    assert min(s for _, s in reaches) > 2.0  # >> 1 s + 0.3 s margin
    k = m.evaluate(np.arange(0.0, 60.0, 0.05))
    assert np.isfinite(k.shoulder).all() and np.degrees(k.elbow_flexion.max()) < 150.0


@pytest.mark.parametrize("subject,seed", [("S1", 0), ("S5", 1)])
def test_every_proper_reach_is_clearly_inside(subject, seed):
    reaches = longest_beyond(make_patient_motion(subject, "proper", "reaching", seed), 0.07)  # tolerance - 3 cm
    assert len(reaches) >= 30 and {lab for lab, _ in reaches} == {"proper"}
    assert max(s for _, s in reaches) < 0.7  # < 1 s - 0.3 s margin


def test_reaching_changes_leave_the_cyclic_levels_alone():
    """The reaching lean applies to the non-cyclic path only: the rectangle's compensatory
    shoulder still leans towards the path centre (forward, hardly medially)."""
    m = make_patient_motion("S1", "compensatory", "rectangle", 0)
    assert not m._reaching
    d = m.evaluate(np.arange(10.0, 60.0, 0.1)).shoulder - m.nominal_shoulder
    mean = d.mean(axis=0)
    assert mean[1] > 0.08 and abs(mean[0]) < 0.06


def test_demo_profile_is_a_short_mixed_session():
    p = get_profile("demo")
    assert [(s.label, s.duration) for s in p.segments] == [("proper", 60.0), ("transition", 15.0),
                                                            ("compensatory", 60.0)]
    assert p.duration == 135.0
    labels = [c.label for c in make_patient_motion("S1", "demo", "rectangle", 0).cycles()]
    assert labels[0] == "proper" and labels[-1] == "compensatory"
    assert labels.count("proper") >= 11 and labels.count("compensatory") >= 9 and "transition" in labels
    # labels in time order: proper, then transition, then compensatory
    order = {"proper": 0, "transition": 1, "compensatory": 2}
    assert [order[x] for x in labels] == sorted(order[x] for x in labels)
