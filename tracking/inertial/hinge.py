"""A heading reference from the robot while the arm rests: the elbow hinge.

While the arm rests the heading offset delta has no excitation (no accelerations to
compare), and the IMU alone cannot tell a slow true turn of the resting arm from gyroscope
bias. The robot can: it measures the forearm axis x_C (unit, R, proximal to wrist cuff),
the IMU measures the upper arm's orientation up to heading, q_IA, and the elbow is a hinge
whose flexion axis z_A is fixed in the upper arm. The forearm lies in the plane normal to
the hinge axis, up to a constant angle gamma (the carrying angle and the sensor's mounting
misalignment about it):

    h(delta) = x_C . Rz(delta) z_I = k,    z_I = R(q_IS) z_S,  k = sin(gamma)   (Eq. H1)

with z_S the flexion axis in sensor coordinates (the sensor axes are the segment's:
z_S = [0, 0, 1], else q_SA z_A). Written out (c: x_C, z: z_I),

    h(delta) = P cos delta + Q sin delta + K,
    P = c_x z_x + c_y z_y,  Q = c_y z_x - c_x z_y,  K = c_z z_z                 (Eq. H2)

so with rho = hypot(P, Q) and phi = atan2(Q, P) the solutions are

    delta = phi +- acos((k - K) / rho)                                          (Eq. H3)

(the one nearer the offset predicted is taken: the two lie about 180 deg apart while the
forearm and the hinge axis are nearly horizontal). Observable when the slope

    g = |dh/ddelta| = sqrt(rho^2 - (k - K)^2)                                    (Eq. H4)

is large: a measurement error e of x_C (rad, along the hinge axis) moves delta by e / g.
g = |horizontal part of x_C| |horizontal part of z_I| |sin| of the angle between them; on a
table-top robot the forearm lies nearly horizontal and the hinge axis of the hanging upper
arm too, so g ~ 0.8; g -> 0 when the hinge axis turns vertical (upper arm abducted to the
horizontal, forearm forward) or the forearm points up, and delta is then not observable
from the hinge (the tracker falls back to the held offset, ``tracking.inertial.rest``).

k is not known a priori (the carrying angle of a real elbow is 5-15 deg); it is learned
in motion: the mean of h(delta) (Eq. H1 read forwards) at the drift line through the heading
windows, interpolated to each state's time once a window covers it (not the offset applied
then, extrapolated 12-15 s past the windows), each state weighted by dt / sigma^2, sigma
the windows' error (Eq. H5), so k's
uncertainty in heading is sqrt(tau_c / sum(dt / sigma^2)) for errors correlated over tau_c
(Eq. H6), ``HingeReference.learn``. A wrong k biases the reference by beta = (k_true - k_hat) / g,
constant through a rest (a fixed posture). So at rest the offset is filtered with the state
[delta, beta]: delta a random walk at the gyroscope-bias uncertainty, beta constant with the
uncertainty of the learned k, measurements z = delta + beta + noise (Eq. H3); the prior is
the offset predicted when the rest began and its uncertainty. delta is predicted by the
IMU's own drift model (drift line + C) plus a rate error r, a third state. The hinge then tracks
every change of delta during the rest (a slow true turn, VQF's bias estimate moving),
and the absolute level is the uncertainty-weighted mix of the prediction and the learned k.

Frames: R robot, I the 6-D filter's reference (z up), S sensor, A upper arm. Angles rad.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tracking.geometry.rotations import wrap_angle


@dataclass(frozen=True)
class HingeParams:
    """The hinge reference (docs/inertial.md, "A heading reference from the robot at rest").

    min_slope: the least slope g (Eq. H4) for a measurement: below it the hinge says too
    little about the heading. learn_tau_s: s, the time constant of k's running mean
    (postures change); learn_sigma_deg: deg, learn only while the offset's uncertainty is
    below this; learn_min_s: s of learning before the reference is used. correlation_s: s
    over which the heading's error in motion (which k inherits) is correlated (the heading
    window), so k's uncertainty is that error x sqrt(correlation_s / learned s), at least
    ``floor_deg``. noise_deg: deg, the sd of one
    measurement (Eq. H3 at the robot's rate: cuff noise, soft tissue); q_dps: deg/s, the
    random walk of delta at rest (the gyroscope-bias error; at least VQF's own bias
    uncertainty). check_tau_s: s, the time constant over which the hinge's disagreement
    with the offset in motion is averaged (Eq. H7; noise_deg / sqrt(2 x 25 Hz x 4 s) =
    0.2 deg of noise left).
    window_sigma_deg: deg, the heading windows' error at their reference time (the line
    through them interpolated there), which k's learning inherits (Eq. H5): its 68th
    percentile against the simulation's truth, 1.2 deg, as small early after convergence
    as later (seeds 0-1, S1..S5; the offset applied in motion, extrapolated 12-15 s past
    the windows, 1.7-3.6 deg). learn_span_s: s, a window teaches k about the states at
    most this long before its reference time (the window's length); learn_lag_s: s,
    states wait at most learn_span_s + this for a window to cover them.
    follow_drift: at rest delta follows the IMU's own prediction of the frame's drift
    (the drift line plus C, ``tracking.inertial.rest``) instead of being held, with its
    rate error r a third state of the filter, with the drift rate's uncertainty
    (``RestParams.sigma_rate_dps``) at the rest's start: VQF's rest-bias estimate turns
    the frame by degrees in a rest's first seconds, faster than delta's random walk lets
    the hinge follow.
    """

    min_slope: float = 0.5
    learn_tau_s: float = 120.0
    learn_sigma_deg: float = 5.0
    learn_min_s: float = 10.0
    correlation_s: float = 40.0
    floor_deg: float = 0.5
    noise_deg: float = 3.0
    q_dps: float = 0.05
    check_tau_s: float = 4.0
    window_sigma_deg: float = 1.2
    learn_span_s: float = 20.0
    learn_lag_s: float = 20.0
    follow_drift: bool = True

    def __post_init__(self) -> None:
        for f in ("min_slope", "learn_tau_s", "learn_sigma_deg", "learn_min_s",
                  "correlation_s", "floor_deg", "noise_deg", "q_dps", "check_tau_s", "window_sigma_deg",
                  "learn_span_s", "learn_lag_s"):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"HingeParams.{f}: expected a non-negative number, got {v!r}")


def hinge_axis_in_I(quat_IS, quat_SA=None) -> tuple[float, float, float]:
    """z_I: the elbow's flexion axis z_A in frame I for one sensor orientation q_IS
    [w, x, y, z] (S to I); the sensor axes are the segment's unless ``quat_SA`` (A to S)."""
    w, x, y, z = np.asarray(quat_IS, dtype=float).tolist()
    if quat_SA is not None:
        a, b, c, d = np.asarray(quat_SA, dtype=float).tolist()
        w, x, y, z = (w * a - x * b - y * c - z * d, w * b + x * a + y * d - z * c,
                      w * c - x * d + y * a + z * b, w * d + x * c - y * b + z * a)
    return 2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)  # third column of R(q)


def hinge_residual(forearm_R, z_I, delta: float) -> float:
    """h(delta) of Eq. H1-H2: x_C . Rz(delta) z_I (forearm_R need not be unit)."""
    cx, cy, cz = _unit(forearm_R)
    zx, zy, zz = z_I
    c, s = math.cos(delta), math.sin(delta)
    return (cx * zx + cy * zy) * c + (cy * zx - cx * zy) * s + cz * zz


def hinge_heading(forearm_R, z_I, k: float, near: float) -> tuple[float, float]:
    """Eq. H3-H4: the offset delta (rad, the solution nearer ``near``) with x_C . Rz(delta)
    z_I = k, and the slope g. Returns (nan, g) when no delta satisfies it (|k - K| > rho)."""
    cx, cy, cz = _unit(forearm_R)
    zx, zy, zz = z_I
    P, Q, K = cx * zx + cy * zy, cy * zx - cx * zy, cz * zz  # Eq. H2
    rho = math.hypot(P, Q)
    r = k - K
    if rho < 1e-9 or abs(r) > rho:
        return math.nan, 0.0
    phi, a = math.atan2(Q, P), math.acos(r / rho)
    d1, d2 = float(wrap_angle(phi + a - near)), float(wrap_angle(phi - a - near))
    return near + (d1 if abs(d1) <= abs(d2) else d2), math.sqrt(max(rho * rho - r * r, 0.0))


def _unit(v) -> tuple[float, float, float]:
    x, y, z = np.asarray(v, dtype=float).tolist()
    n = math.sqrt(x * x + y * y + z * z)
    return (x / n, y / n, z / n) if n > 0 else (math.nan, math.nan, math.nan)


class HingeReference:
    """k learned in motion (``learn``), and at rest the filter of [delta, beta] on the
    hinge's measurements (``start``, ``update``; docstring of the module). ``delta`` (rad)
    and ``sigma`` (rad, sd of delta) are the filter's while ``active``."""

    def __init__(self, params: HingeParams = HingeParams()):
        self.p = params
        self.k = 0.0
        self.learned_s = 0.0  # s of learning, with the running mean's forgetting
        self.info = 0.0  # s/rad^2: the learning's information, sum of dt / sigma^2 (same forgetting)
        self.active = False
        self.x = np.zeros(3)  # [delta rad, beta rad, r rad/s: the error of the drift predicted]
        self.P = np.zeros((3, 3))

    @property
    def ready(self) -> bool:
        return self.learned_s >= self.p.learn_min_s

    def learn(self, dt: float, forearm_R, z_I, delta: float, sigma: float) -> None:
        """One trusted state in motion dt s after the last, at the offset applied ``delta``
        with its uncertainty ``sigma`` (rad): k's running mean of Eq. H1 there, each state
        weighted by dt / sigma^2 (Eq. H5; only where the slope is >= min_slope, as at rest)."""
        if hinge_heading(forearm_R, z_I, 0.0, delta)[1] < self.p.min_slope:
            return
        h = hinge_residual(forearm_R, z_I, delta)
        if not math.isfinite(h) or not sigma > 0:
            return
        fade = math.exp(-dt / self.p.learn_tau_s)
        self.learned_s = self.learned_s * fade + dt
        w = dt / (sigma * sigma)
        self.info = self.info * fade + w
        self.k += (w / self.info) * (h - self.k)

    def beta_sigma(self) -> float:
        """The uncertainty (rad) of the learned k, in heading (Eq. H6): the states' errors,
        correlated over correlation_s, averaged with the weights of ``learn``:
        sigma_beta^2 = correlation_s / sum(dt / sigma^2), at least ``floor_deg``."""
        p = self.p
        s = math.sqrt(p.correlation_s / max(self.info, 1e-12))
        return math.hypot(s, math.radians(p.floor_deg))

    def start(self, delta: float, sigma: float, rate_sigma: float = 0.0) -> None:
        """The rest begins with the offset ``delta`` predicted, sd ``sigma`` (rad); the drift
        predicted through it (``update``'s ``drift``) has a rate error of sd ``rate_sigma``
        (rad/s; 0: none, the offset held)."""
        self.active = True
        self.x = np.array([delta, 0.0, 0.0])
        self.P = np.diag([sigma * sigma, self.beta_sigma() ** 2, rate_sigma * rate_sigma])

    def update(self, dt: float, forearm_R, z_I, bias_sigma: float, drift: float = 0.0) -> None:
        """One robot sample at rest dt s after the last: predict (delta moved by ``drift``,
        rad, the IMU's own prediction of the frame's drift meanwhile, plus a random walk at
        max(q_dps, VQF's bias uncertainty ``bias_sigma`` rad/s)), then the measurement of
        Eq. H3 when observable (forearm_R None: none)."""
        q = max(math.radians(self.p.q_dps), bias_sigma)
        self.x[0] += drift + self.x[2] * dt
        P = self.P  # F P F^T with F = [[1, 0, dt], [0, 1, 0], [0, 0, 1]]
        P[0, :] += dt * P[2, :]
        P[:, 0] += dt * P[:, 2]
        P[0, 0] += q * q * dt
        if forearm_R is None:
            return
        z, g = hinge_heading(forearm_R, z_I, self.k, float(self.x[0] + self.x[1]))
        if not (g >= self.p.min_slope and math.isfinite(z)):
            return
        H = np.array([1.0, 1.0, 0.0])
        r = math.radians(self.p.noise_deg) ** 2
        S = float(H @ self.P @ H) + r
        gain = self.P @ H / S
        self.x = self.x + gain * float(wrap_angle(z - self.x[0] - self.x[1]))
        self.P = self.P - np.outer(gain, H @ self.P)

    @property
    def delta(self) -> float:
        return float(wrap_angle(self.x[0]))

    @property
    def sigma(self) -> float:
        return math.sqrt(max(float(self.P[0, 0]), 0.0))

    def stop(self) -> None:
        self.active = False
