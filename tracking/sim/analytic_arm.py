"""An analytic arm motion with exact IMU and robot readings, for tests and benchmarks of the
inertial-robotic method without the PyBullet patient.

The upper arm swings about a shoulder (fixed, or moved sideways by ``shoulder_sway_m``):
x_A = Rz(psi(t)) Ry(theta(t)) e_x with sinusoidal yaw psi and pitch theta, plus a roll
about the humerus. The IMU sits ``sensor_to_elbow`` before the elbow on the humerus axis,
its axes are the segment axes; a constant gyroscope bias and white noise are optional.
The robot reports the elbow and two cuffs on a forearm that points forward and swings.
All in SI units, robot frame R (y forward, z up).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tracking.geometry.rotations import quat_from_matrix, rot_x, rot_y, rot_z
from tracking.hal import ImuSample, RobotSample, SourceInfo

G = np.array([0.0, 0.0, -9.81])


@dataclass
class SyntheticArm:
    """Parameters of the analytic motion (rad, m, s)."""

    upper_arm_length: float = 0.30
    sensor_to_elbow: float = 0.15
    shoulder: tuple = (0.0, -0.30, 1.10)
    yaw0: float = 0.3
    yaw_amp: float = 0.5
    pitch0: float = 1.0
    pitch_amp: float = 0.25
    roll_amp: float = 0.3
    period: float = 5.0
    shoulder_sway_m: float = 0.0
    start_delay: float = 0.0  # s of rest before the motion starts

    def _phase(self, t):
        # smooth start: the motion ramps in over 2 s after start_delay
        s = np.clip((t - self.start_delay) / 2.0, 0.0, 1.0)
        ramp = s * s * (3 - 2 * s)
        return ramp, 2 * np.pi * t / self.period

    def upper_arm_rot(self, t):
        ramp, w = self._phase(t)
        psi = self.yaw0 + ramp * self.yaw_amp * np.sin(w)
        th = self.pitch0 + ramp * self.pitch_amp * np.sin(2 * w + 0.7)
        ph = ramp * self.roll_amp * np.sin(w + 1.3)
        return rot_z(psi) @ rot_y(th) @ rot_x(ph)

    def shoulder_pos(self, t):
        ramp, w = self._phase(t)
        s = np.broadcast_to(np.asarray(self.shoulder, dtype=float), np.shape(t) + (3,)).copy()
        s[..., 0] += ramp * self.shoulder_sway_m * np.sin(0.5 * w)
        return s

    def elbow(self, t):
        R = self.upper_arm_rot(t)
        return self.shoulder_pos(t) + R[..., :, 0] * self.upper_arm_length

    def sensor(self, t):
        R = self.upper_arm_rot(t)
        return R, self.elbow(t) - R[..., :, 0] * self.sensor_to_elbow

    def forearm_axis(self, t):
        ramp, w = self._phase(t)
        a = 0.4 + ramp * 0.4 * np.sin(w + 0.5)
        return np.stack([np.sin(a), np.cos(a), np.zeros_like(a)], -1)


def imu_readings(arm: SyntheticArm, t: np.ndarray, h: float = 1e-4):
    """Exact gyroscope (rad/s) and accelerometer (m/s^2) readings in the sensor frame."""
    Rm, pm = arm.sensor(t - h)
    R0, p0 = arm.sensor(t)
    Rp, pp = arm.sensor(t + h)
    dR = (Rp - Rm) / (2 * h)
    W = np.swapaxes(R0, -1, -2) @ dR  # body-frame [w]x
    gyr = np.stack([W[:, 2, 1] - W[:, 1, 2], W[:, 0, 2] - W[:, 2, 0], W[:, 1, 0] - W[:, 0, 1]], -1) / 2
    acc_R = (pp - 2 * p0 + pm) / (h * h) - G
    acc = np.einsum("nji,nj->ni", R0, acc_R)
    return gyr, acc, R0


def synthetic_session(duration: float = 60.0, seed: int = 0, arm: SyntheticArm | None = None,
                      gyro_bias=(0.0, 0.0, 0.0), gyro_noise: float = 0.0, acc_noise: float = 0.0,
                      pos_noise: float = 0.0, imu_rate: float = 100.0, robot_rate: float = 25.0):
    """Samples (time ordered) and truth of the analytic motion.

    Returns (info, samples, truth) with truth = dict(t_imu, quat_RS (N, 4) true sensor
    orientation, t_robot, shoulder, elbow (M, 3), upper_arm_rot (M, 3, 3)).
    """
    arm = arm or SyntheticArm()
    rng = np.random.default_rng(seed)
    ti = np.arange(int(duration * imu_rate)) / imu_rate
    gyr, acc, R_S = imu_readings(arm, ti)
    gyr = gyr + np.asarray(gyro_bias) + gyro_noise * rng.standard_normal(gyr.shape)
    acc = acc + acc_noise * rng.standard_normal(acc.shape)
    tr = np.arange(int(duration * robot_rate)) / robot_rate + 0.5 / imu_rate
    elbow = arm.elbow(tr)
    xc = arm.forearm_axis(tr)
    prox = elbow + 0.07 * xc + pos_noise * rng.standard_normal(elbow.shape)
    wrist = elbow + 0.25 * xc + pos_noise * rng.standard_normal(elbow.shape)
    elbow_m = prox + 0.07 * (prox - wrist) / np.linalg.norm(prox - wrist, axis=1, keepdims=True)  # Eq. 13
    samples = [ImuSample(float(ti[k]), gyr[k], acc[k]) for k in range(len(ti))]
    samples += [RobotSample(float(tr[k]), wrist[k], prox[k], elbow_m[k]) for k in range(len(tr))]
    samples.sort(key=lambda s: s.t)
    info = SourceInfo("end-effector", "right", {"imu": imu_rate, "robot": robot_rate}, name="synthetic-arm",
                      params={"cuff_to_elbow_m": 0.07}, nominal_shoulder=tuple(arm.shoulder))
    truth = dict(t_imu=ti, quat_RS=quat_from_matrix(R_S), t_robot=tr, shoulder=arm.shoulder_pos(tr),
                 elbow=elbow, upper_arm_rot=arm.upper_arm_rot(tr))
    return info, samples, truth
