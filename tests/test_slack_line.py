"""The slack reference's line from running sums (tracking/inertial/slack_line.py) against the
least-squares line fitted afresh (numpy's polyfit) over the same rows, as rows come and go."""
import math

import numpy as np

from tracking.inertial.slack_line import REBASE_EVERY, ReferenceLine


def _rows(n, rng):
    """n rows at 25 Hz with some jitter: [x, y, z, d, wx, wy, wz] m, each a line plus noise."""
    t = 100.0 + np.cumsum(rng.uniform(0.035, 0.045, n))
    v = np.array([0.1, -0.2, 0.9, 0.13, 0.2, 0.0, 0.76]) + np.outer(t - 100.0, rng.normal(0, 0.2, 7))
    return t, v + rng.normal(0, 0.003, v.shape)


def _polyfit_at(t, v, t_eval):
    return np.array([np.polyval(np.polyfit(t - t_eval, v[:, j], 1), 0.0) for j in range(v.shape[1])])


def test_the_line_is_the_least_squares_line_of_the_rows_kept_through_many_rebases():
    rng = np.random.default_rng(11)
    t, v = _rows(40 * REBASE_EVERY, rng)
    ref = ReferenceLine()
    for i, (ti, row) in enumerate(zip(t, v)):
        assert ref.add(float(ti), row.tolist(), 0.5)
        kept = (t[:i + 1] >= ti - 0.5)
        assert ref.t == t[:i + 1][kept].tolist()
        if kept.sum() >= 2:
            t_eval = ti + 0.04
            want = _polyfit_at(t[:i + 1][kept], v[:i + 1][kept], t_eval)
            np.testing.assert_allclose(ref.line_at(t_eval), want[:4], rtol=0, atol=1e-12)
            if kept.sum() >= 3:
                hand = ref.t[-3:]
                want_hand = _polyfit_at(np.array(hand), v[:i + 1][kept][-3:], t_eval)
                np.testing.assert_allclose(ref.hand_line_at(t_eval, ti - hand[0]), want_hand[4:], rtol=0, atol=1e-12)


def test_a_row_with_a_nan_leaves_the_line_to_the_rows_until_it_is_dropped():
    ref = ReferenceLine()
    for k in range(10):
        x = math.nan if k == 3 else 0.01 * k
        assert ref.add(0.04 * k, [x, 0.0, 1.0 + 0.02 * k, 0.13, 0.2, 0.0, 0.7], 0.2)
        if k >= 3 and 0.04 * 3 >= 0.04 * k - 0.2:
            assert ref.line_at(0.04 * k) is None  # the NaN row is still in the reference
    assert 0.12 not in ref.t
    np.testing.assert_allclose(ref.line_at(0.4), [0.1, 0.0, 1.2, 0.13], rtol=0, atol=1e-12)  # exact lines at k = 10


def test_a_row_not_after_the_newest_is_not_taken():
    ref = ReferenceLine()
    assert ref.add(1.0, [0.0] * 7, 0.5) and not ref.add(1.0, [1.0] * 7, 0.5) and not ref.add(0.9, [1.0] * 7, 0.5)
    assert ref.t == [1.0] and ref.line_at(1.0) is None  # one row: no line
