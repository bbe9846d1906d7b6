"""The live patient's hand follower: a short lag behind a moving pointer, and the speed,
acceleration and jerk of an arm at the pointer's corners and jumps."""
import numpy as np
import pytest

from tracking.sim.hand_follower import FollowerParams, at_rest, follow


def run(targets: np.ndarray, dt: float, p: FollowerParams) -> np.ndarray:
    x = at_rest(targets[0])
    out = []
    for r in targets[1:]:
        x = follow(x, r, dt, p)
        out.append(x)
    return np.array(out)


@pytest.mark.parametrize("lag", [0.05, 0.1, 0.2])
def test_a_steadily_moving_pointer_is_followed_lag_s_behind(lag):
    # critically damped second order: the ramp error is 2 zeta / omega * v = lag_s * v
    dt, v = 1 / 60, np.array([0.15, 0.05, 0.0])
    t = np.arange(0.0, 3.0, dt)
    ramp = np.outer(t, v)
    x = run(ramp, dt, FollowerParams(lag_s=lag))
    behind = ramp[-1] - x[-1, 0:3]
    # each update holds the newest target over its step: on average dt / 2 ahead of the ramp
    assert behind == pytest.approx((lag - dt / 2) * v, abs=3e-4)  # substep discretisation
    assert x[-1, 3:6] == pytest.approx(v, abs=1e-3)


def test_corners_and_jumps_stay_within_an_arms_limits():
    p = FollowerParams(lag_s=0.05, max_speed=0.8, max_acc=3.0, acc_tau_s=0.02)
    dt = 1 / 60
    t = np.arange(0.0, 8.0, dt)
    # a square at 0.4 m/s with instant corners, then the pointer jumps 0.5 m and rests
    side = 0.3
    s = (0.4 * t) % (4 * side)
    k, f = (s // side).astype(int), s % side
    corners = np.array([[0, 0], [side, 0], [side, side], [0, side], [0, 0]])
    xy = corners[k] + (corners[k + 1] - corners[k]) * (f / side)[:, None]
    targets = np.column_stack([xy, np.zeros(len(t))])
    targets[t > 6.0] = targets[t <= 6.0][-1] + [0.5, 0.0, 0.0]
    x = run(targets, dt, p)
    speed, acc = np.linalg.norm(x[:, 3:6], axis=1), np.linalg.norm(x[:, 6:9], axis=1)
    jerk = np.linalg.norm(np.diff(x[:, 6:9], axis=0), axis=1) / dt
    assert speed.max() <= 0.8 + 1e-9 and acc.max() <= 3.0 + 1e-9 and jerk.max() <= 300.0 + 1e-6
    assert acc.max() > 2.0  # the jump is a brisk reach, not a crawl
    assert np.linalg.norm(x[-1, 0:3] - targets[-1]) < 0.01  # and it arrives


def test_the_limits_must_be_positive():
    with pytest.raises(ValueError, match="lag_s"):
        FollowerParams(lag_s=0.0)
    with pytest.raises(ValueError, match="max_acc"):
        FollowerParams(max_acc=-1.0)
    with pytest.raises(ValueError, match="twice acc_tau_s"):
        FollowerParams(lag_s=0.03, acc_tau_s=0.02)
