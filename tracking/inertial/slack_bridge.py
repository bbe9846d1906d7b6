"""A rope-slack burst in the heading window (``tracking.inertial.tracker``): a rejected robot
sample's elbow is replaced by a stand-in, the constant-velocity extrapolation, so the
window's sampling stays uniform; when the rope is taut again within ``SLACK_BRIDGE_S`` the
stand-ins are replaced by the line between the clean elbows before and after the burst, so
the window's second derivative sees no jump (docs/inertial.md, "The heading window through
a burst"). Positions m in the robot frame R, times s."""
from __future__ import annotations

import numpy as np

from tracking.inertial.buffer import SampleBuffer

SLACK_BRIDGE_S = 2.0  # s: a slack burst up to this long is bridged in the heading window, a longer one is a gap


def extrapolate(t: np.ndarray, elbow: np.ndarray, t_new: float) -> np.ndarray:
    """The elbow (3,) m at t_new s, extrapolated at constant velocity from the last two rows
    of elbow (N, 3) m at times t (N,) s: a slack sample's stand-in until the rope is taut."""
    e0, e1 = elbow[-2], elbow[-1]
    return e1 + (e1 - e0) * ((t_new - t[-1]) / max(t[-1] - t[-2], 1e-9))


def append_stand_in(robot: SampleBuffer, t: float) -> None:
    """Append the stand-in (``extrapolate``) of a slack sample at t s to the heading window's
    robot buffer ("elbow", >= 2 rows)."""
    tt, rows = robot.since(robot.t[robot.n - 2])
    robot.data["elbow"][robot.append_row(t)] = extrapolate(tt, rows["elbow"], t)


def bridgeable(t: float, t_good: float, t_buffer: float | None, lost_timeout_s: float) -> bool:
    """The robot is back at t s after slack since t_good s (its newest clean sample) that
    stand-ins filled up to t_buffer s: short enough (``SLACK_BRIDGE_S``) to bridge."""
    return t - t_good <= SLACK_BRIDGE_S and t_buffer is not None and t - t_buffer <= lost_timeout_s


def bridge_burst(robot: SampleBuffer, t_good: float, e_good: np.ndarray, t: float, elbow: np.ndarray) -> None:
    """Replace the stand-ins after t_good s in the robot buffer by ``bridge`` from the clean
    elbow e_good (3,) m at t_good to the clean elbow (3,) m at t s."""
    tt, rows = robot.since(t_good + 1e-9)
    rows["elbow"][:] = bridge(tt, t_good, e_good, t, elbow)


def bridge(t: np.ndarray, t0: float, e0: np.ndarray, t1: float, e1: np.ndarray) -> np.ndarray:
    """Elbow positions (N, 3) m at times t (N,) s on the line from e0 (3,) at t0 to e1 (3,)
    at t1: what stands in for a slack burst's samples in the heading window once the rope is
    taut again (the window's second derivative then sees no jump)."""
    w = ((np.asarray(t, float) - t0) / (t1 - t0))[:, None]
    return (1.0 - w) * np.asarray(e0, float) + w * np.asarray(e1, float)
