"""How the live virtual patient's hand follows the mouse: a critically damped second-order
follower with bounded speed, acceleration and jerk, as a real arm follows a target.

A pointer turns corners instantly and jumps; a hand cannot. Linear smoothing of the
pointer (cascaded first-order lags) buys smooth corners only with a long lag: the turn of
velocity dv at a corner becomes an acceleration of about dv / lag, so a short lag lets
accelerations of 5-10 m/s^2 through which an upper-arm IMU tracker cannot follow. This
follower tracks a ramp with a lag of ``lag_s`` (critically damped: omega = 2 / lag_s) but
clips its acceleration to ``max_acc`` (human reaching peaks at a few m/s^2), and the
acceleration follows that command through a first-order lag of ``acc_tau_s``, so the jerk
stays below 2 max_acc / acc_tau_s: on straight stretches the hand is as close as the lag
says, corners are rounded instead of snapped.

Why this form: a saturated linear feedback on a double integrator stays stable (a rate
limit on the acceleration inside the loop does not: it limit-cycles at short lags); the
acceleration lag adds a pole, stable for acc_tau_s < lag_s (Routh on
tau s^3 + s^2 + 2 omega s + omega^2), and leaves the ramp lag at exactly 2 / omega.

Pure state update over numpy arrays (the live patient may run in a worker process).
Units: m, s; frame: whatever frame the target is given in (the robot frame R).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

LAG_S = 0.1  # s, default ramp-following lag (the therapist setting --hand-smoothing)
MAX_SPEED = 0.8  # m/s: a jump of the pointer becomes a reach
MAX_ACC = 3.0  # m/s^2, peak hand acceleration of brisk table-top reaching
ACC_TAU_S = 0.02  # s, the acceleration's lag behind its command (jerk <= 2 MAX_ACC / ACC_TAU_S = 300 m/s^3)
SUBSTEP_S = 0.002  # s, integration step


@dataclass(frozen=True)
class FollowerParams:
    """lag_s: s, steady lag behind a target moving at constant velocity; max_speed m/s,
    max_acc m/s^2: the hand's limits; acc_tau_s: s, the acceleration's lag (jerk bound
    2 max_acc / acc_tau_s m/s^3)."""
    lag_s: float = LAG_S
    max_speed: float = MAX_SPEED
    max_acc: float = MAX_ACC
    acc_tau_s: float = ACC_TAU_S

    def __post_init__(self):
        for name in ("lag_s", "max_speed", "max_acc", "acc_tau_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"hand follower {name}: expected a positive number, got {getattr(self, name)}")
        if not self.lag_s >= 2 * self.acc_tau_s:  # stability margin of the third pole
            raise ValueError(f"hand follower lag_s: expected at least {2 * self.acc_tau_s:g} s "
                             f"(twice acc_tau_s), got {self.lag_s:g}")

    @property
    def max_jerk(self) -> float:
        """m/s^3, the bound on the hand's jerk."""
        return 2.0 * self.max_acc / self.acc_tau_s


def _norm(x: np.ndarray) -> float:
    """|x| of a vector (3,): ``np.linalg.norm``'s dot product and square root, the same
    number at a fifth of its cost (the follower calls it 20 times a game step)."""
    return math.sqrt(float(x.dot(x)))


def _clip_norm(x: np.ndarray, limit: float) -> np.ndarray:
    n = _norm(x)
    return x if n <= limit else x * (limit / n)


def follow(state: np.ndarray, target: np.ndarray, dt: float, p: FollowerParams) -> np.ndarray:
    """One update over dt s toward target (3,) m. state (9,): position m, velocity m/s,
    acceleration m/s^2, all (3,). Returns the new state (the input is not changed).

    Desired acceleration of a critically damped second-order system, omega = 2 / lag_s
    (ramp lag 2 zeta / omega = lag_s): a* = omega^2 (r - x) - 2 omega v, written as
    2 omega (v* - v) with v* = omega / 2 (r - x) clipped to max_speed and to the braking
    speed sqrt(2 max_acc |r - x|), and a* clipped to max_acc; da/dt = (a* - a) / acc_tau_s; speed clipped to max_speed."""
    x, v, a = state[0:3].copy(), state[3:6].copy(), state[6:9].copy()
    w = 2.0 / p.lag_s
    n = max(1, int(np.ceil(dt / SUBSTEP_S)))
    h = dt / n
    blend = 1.0 - np.exp(-h / p.acc_tau_s)  # exact first-order step: |a| stays <= max_acc
    for _ in range(n):
        # cascade form of omega^2 (r - x) - 2 omega v with the velocity command clipped
        # first: a far target (a jump) asks for max_speed, not for a ringing overshoot
        # and no faster than it can brake within the distance left (sqrt(2 a d))
        e = target - x
        v_want = _clip_norm(0.5 * w * e, min(p.max_speed, math.sqrt(2.0 * p.max_acc * _norm(e))))
        want = _clip_norm(2.0 * w * (v_want - v), p.max_acc)
        a = a + (want - a) * blend
        v = _clip_norm(v + a * h, p.max_speed)
        x = x + v * h
    return np.concatenate([x, v, a])


def at_rest(position: np.ndarray) -> np.ndarray:
    """The follower's state (9,) at rest at position (3,) m."""
    return np.concatenate([np.asarray(position, dtype=float), np.zeros(6)])
