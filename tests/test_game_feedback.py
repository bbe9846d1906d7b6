"""The indicator's warning rule (Sec. 3.4): outside longer than the allowed time."""
import numpy as np

from game.feedback import ShoulderFeedback, allowed_time


def feed(fb, t0, t1, disp, dt=0.04):
    for t in np.arange(t0, t1, dt):
        fb.update(float(t), None if disp is None else np.array(disp, dtype=float))


def test_warning_after_allowed_time_outside():
    fb = ShoulderFeedback(tolerance=0.10, allowed_s=1.0)
    feed(fb, 0.0, 2.0, [0.02, 0.03, 0.0])
    assert fb.inside and not fb.warning and fb.cycle_outside_s == 0.0
    feed(fb, 2.0, 2.9, [0.0, 0.12, -0.02])
    assert not fb.inside and not fb.warning
    feed(fb, 2.9, 3.2, [0.0, 0.12, -0.02])
    assert fb.warning and fb.continuous_outside_s > 1.0
    feed(fb, 3.2, 3.3, [0.0, 0.05, 0.0])
    assert fb.inside and not fb.warning
    assert abs(fb.cycle_outside_s - 1.2) < 0.05
    fb.new_cycle()
    assert fb.cycle_outside_s == 0.0


def test_no_estimate_does_not_count_as_outside():
    fb = ShoulderFeedback(tolerance=0.10, allowed_s=0.5)
    feed(fb, 0.0, 2.0, None)
    assert not fb.warning and fb.distance is None and fb.cycle_outside_s == 0.0


def test_allowed_time():
    assert allowed_time(True, 0.2, 5.0, 1.0) == 1.0
    assert allowed_time(True, 0.2, 4.0, 3.0) == 0.8
    assert allowed_time(False, 0.2, 4.0, 3.0) == 3.0


def test_a_brief_dropout_does_not_end_a_stretch_outside_but_a_long_one_does():
    """One unusable state (rope slack) in the middle of a lean keeps the warning going; a
    sensor lost for longer than gap_s ends the stretch."""
    fb = ShoulderFeedback(tolerance=0.10, allowed_s=1.2)
    feed(fb, 0.0, 0.8, [0.0, 0.15, 0.0])
    fb.update(0.8, None)  # one state without a shoulder estimate
    feed(fb, 0.84, 1.6, [0.0, 0.15, 0.0])
    assert fb.warning and fb.continuous_outside_s > 1.5
    feed(fb, 1.6, 2.4, None)  # lost for 0.8 s > gap_s
    assert not fb.warning and fb.inside
    feed(fb, 2.4, 3.0, [0.0, 0.15, 0.0])
    assert not fb.warning and 0.5 < fb.continuous_outside_s < 0.7
