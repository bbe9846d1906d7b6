"""The behaviour profiles beyond proper laps (issue 15): rest, reverse, stop-and-go, fidget,
with their truth cycles (rest and idle stretches are no cycles)."""
import numpy as np
import pytest

from tracking.sim.patient import make_patient_motion, segment_blend
from tracking.sim.profiles import PROFILES, Profile, Segment, fidget_profile, get_profile, rest_profile


def _speed(m, t):
    k = m.evaluate(t)
    return np.linalg.norm(np.diff(k.hand, axis=0), axis=1) / np.diff(t)


def test_constant_segment_fields_are_exactly_their_value():
    t = np.linspace(-5, 500, 2001)
    for p in PROFILES.values():
        if all(s.pace == 1.0 for s in p.segments):
            assert np.array_equal(segment_blend(p, t, "pace"), np.ones_like(t))
    blended = segment_blend(Profile("x", (Segment("proper", 10, 0, 0), Segment("proper", 10, 0, 0, pace=0.0))), t, "pace")
    assert blended[t < 10].max() == 1.0 and blended[t >= 11.5].max() == 0.0
    assert np.all(np.diff(blended) <= 0)  # blends monotonically (minimum jerk)


def test_rest_parks_the_hand_and_is_no_cycle_and_its_length_is_a_parameter():
    m = make_patient_motion("S2", "rest", "rectangle", seed=1)
    assert m.duration == 180.0
    v = _speed(m, np.arange(63.0, 118.0, 0.05))
    assert v.max() < 0.01  # m/s: parked (the trunk settles, the hand stays)
    cyc = m.cycles()
    inside = [c for c in cyc if c.t_start > 60.5 and c.t_end < 119.5]
    assert not inside and all(c.label == "proper" for c in cyc)
    spanning = [c for c in cyc if c.t_start < 90 < c.t_end]
    assert len(spanning) == 1  # the lap the rest interrupts is one cycle
    assert len(cyc) >= 24
    long = get_profile("rest:300")
    assert long.duration == 420.0 and long == rest_profile(300)
    with pytest.raises(ValueError, match="rest:SECONDS"):
        get_profile("rest:long")


def test_reverse_goes_ten_laps_the_wrong_way_and_only_the_eight_after_are_cycles():
    for seed in (0, 3):
        m = make_patient_motion("S4", "reverse", "rectangle", seed=seed)
        ph = m.evaluate(np.arange(0, m.duration, 0.05)).phase
        assert ph.min() < -10.0
        cyc = m.cycles()
        assert len(cyc) == 8
        t_turn = np.arange(0, m.duration, 0.05)[np.argmin(ph)]
        assert all(c.t_start > t_turn for c in cyc)
        assert all(4.0 < c.t_end - c.t_start < 5.3 for c in cyc)


def test_stop_and_go_pauses_mid_lap():
    m = make_patient_motion("S1", "stop-and-go", "rectangle", seed=0)
    t = np.arange(30.0, m.duration, 0.05)
    ph = m.evaluate(t).phase
    still = _speed(m, t) < 0.005
    assert 0.2 < still.mean() < 0.5
    stops = ph[1:][still]
    assert np.ptp(stops % 1.0) > 0.6  # the stops fall all along the path, not at its start
    assert max(c.t_end - c.t_start for c in m.cycles()) < 13.0


def test_fidget_circles_on_the_spot_for_minutes_and_no_cycle_counts():
    m = make_patient_motion("S3", fidget_profile(fidget_s=120.0), "rectangle", seed=0)
    t = np.arange(64.0, 178.0, 0.02)
    k = m.evaluate(t)
    h = k.hand[:, :2] - k.hand[:, :2].mean(axis=0)
    r = np.linalg.norm(h, axis=1)
    assert 0.030 < np.median(r) < 0.040 and r.max() < 0.045  # small circles, 3.5 cm
    assert np.ptp(k.phase) < 0.01
    assert not [c for c in m.cycles() if c.t_start > 60.5 and c.t_end < 179.5]
    d = np.linalg.norm(k.shoulder - m.nominal_shoulder, axis=1)
    assert d.max() < 0.08  # inside the tolerance
