"""The IMU's orientation at a robot sample's own time, from the history the tracker keeps.

The inertial tracker pairs each robot sample (25 Hz) with the IMU's 6-D orientation
(100 Hz, ``tracking.inertial.tracker``). Live, the robot's samples come in on time and
the IMU's newest orientation is the one of their moment; after a stall of the robot
stream its held samples arrive at once, seconds behind the IMU, and the newest
orientation is the upper arm of seconds later (its shoulders off by the motion since).
Such a sample gets the orientation interpolated to its time from the buffered ones, or
none when it is older than the buffer (the state then has no shoulder and says why).
"""
from __future__ import annotations

import numpy as np

from tracking.inertial.buffer import SampleBuffer


def nlerp(q0: np.ndarray, q1: np.ndarray, w: float) -> np.ndarray:
    """Unit quaternion (4,) [w, x, y, z] between unit quaternions q0 and q1 at the fraction
    w in [0, 1] (normalised linear interpolation on the shorter arc: between two samples
    10 ms apart it differs from slerp by far less than the sensor's noise)."""
    q1 = q1 if float(np.dot(q0, q1)) >= 0.0 else -q1
    q = (1.0 - w) * q0 + w * q1
    return q / np.linalg.norm(q)


def orientation_at(buf: SampleBuffer, t: float) -> np.ndarray | None:
    """The orientation (4,) [w, x, y, z] at t s from the buffer's "quat" rows (times s,
    oldest first): interpolated between the two samples around t, the newest after the
    newest; None when t lies before the oldest buffered sample (or the buffer is empty):
    the orientation of that moment is no longer known."""
    tt = buf.t[buf.start:buf.n]
    if len(tt) == 0 or t < tt[0]:
        return None
    i = int(np.searchsorted(tt, t, side="right"))  # tt[i - 1] <= t < tt[i]
    quat = buf.data["quat"][buf.start:buf.n]
    if i >= len(tt):
        return quat[-1].copy()
    t0, t1 = float(tt[i - 1]), float(tt[i])
    return nlerp(quat[i - 1], quat[i], (t - t0) / (t1 - t0) if t1 > t0 else 0.0)


def orientation_of(t: float, t_newest: float, newest: np.ndarray, buf: SampleBuffer,
                   max_lag_s: float, in_burst: bool) -> np.ndarray | None:
    """The orientation of a robot sample at t s: the IMU's newest one (``newest`` (4,), of
    t_newest s) when t is not before it (the robot on time: the common case, no search),
    else ``orientation_at`` the buffer (None: t older than its history).

    A sample more than max_lag_s (s) behind the IMU is a backlog only when it comes in a
    burst (in_burst: no IMU sample since the robot's previous one, as a stall's held samples
    are flushed). One that comes among the IMU's samples at that lag has a clock that
    disagrees with the IMU's (the robot's clock stepped back; or it is a flush's first
    sample): whether it shows the moment of its stamp or of its arrival is not known, and
    either pairing may be seconds wrong, so it gets none."""
    if t >= t_newest:
        return newest
    if t_newest - t > max_lag_s and not in_burst:
        return None
    return orientation_at(buf, t)


def unpaired_detail(t: float, t_newest: float, buf: SampleBuffer) -> str:
    """Why the robot sample at t s has no orientation (``orientation_of`` gave None)."""
    if buf.n > buf.start and t >= buf.t[buf.start]:
        return f"robot: sample at {t:.2f} s, {t_newest - t:.2f} s behind the IMU and not in a backlog: its moment is unknown"
    return f"robot: sample at {t:.2f} s, before the IMU's history"
