"""IMU model: ideal readings against analytic motions, gyro integration, fault statistics."""
from dataclasses import replace

import numpy as np
import pytest

from tracking.geometry.rotations import so3_exp, so3_log
from tracking.sim.analytic_motion import REST_UPPER_ARM, AnalyticMotion, rot_x, rot_z
from tracking.sim.imu import GRAVITY, angular_rate_central, simulate_imu, specific_force
from tracking.sim.kinematics import BodyKinematics
from tracking.sim.sensor_config import SensorConfig

IDEAL = SensorConfig.ideal().imu


def with_faults(**on):
    """The ideal IMU config with the named faults switched on."""
    cfg = IDEAL
    for name in on:
        cfg = replace(cfg, **{name: replace(getattr(cfg, name), enabled=True)})
    return cfg


class SpinMotion:
    """Upper arm swinging about the vertical through a translating shoulder: closed-form
    angular rate and acceleration. R_A = Rz(theta) R0, theta = A sin(w t);
    shoulder = (0, b sin(v t), 0)."""

    duration, arm_side, nominal_shoulder = 20.0, "right", np.zeros(3)
    A, w, b, v, l_a = 0.8, 2.0, 0.05, 3.0, 0.3
    R0 = rot_x(np.array([0.9]))[0] @ REST_UPPER_ARM

    def theta(self, t):
        return self.A * np.sin(self.w * t), self.A * self.w * np.cos(self.w * t), -self.A * self.w**2 * np.sin(self.w * t)

    def evaluate(self, t):
        t = np.asarray(t, float)
        n = len(t)
        th, _, _ = self.theta(t)
        ua = rot_z(th) @ self.R0
        sh = np.stack([0 * t, self.b * np.sin(self.v * t), 0 * t], -1)
        el = sh + self.l_a * ua[:, :, 0]
        eye = np.broadcast_to(np.eye(3), (n, 3, 3))
        z3, z2, z1 = np.zeros((n, 3)), np.zeros((n, 2)), np.zeros(n)
        return BodyKinematics(t, sh, el, el + 0.1, el + 0.2, eye, eye, sh, ua, ua, ua, z3, z2, z1, z1, z2, z1, z1)

    def analytic(self, t, offset_A, R_mis):
        """Sensor-frame angular rate and specific force of a sensor at offset_A (frame A,
        relative to the elbow) with misalignment R_mis."""
        th, dth, ddth = self.theta(t)
        ua = rot_z(th) @ self.R0
        RS = ua @ R_mis
        ez = np.array([0.0, 0.0, 1.0])
        omega_R = dth[:, None] * ez
        r = self.l_a * ua[:, :, 0] + ua @ offset_A  # sensor relative to the shoulder
        acc = ddth[:, None] * np.cross(ez, r) + np.cross(omega_R, np.cross(omega_R, r))
        acc[:, 1] += -self.b * self.v**2 * np.sin(self.v * t)
        gyr = np.einsum("nji,nj->ni", RS, omega_R)
        f = np.einsum("nji,nj->ni", RS, acc - GRAVITY)
        return RS, gyr, f


def integrate_gyro(R0, gyr, dt):
    """Strapdown integration with the two-sample coning correction (test reference)."""
    inc = 0.5 * (gyr[:-1] + gyr[1:]) * dt + dt * dt / 12.0 * np.cross(gyr[:-1], gyr[1:])
    R = R0.copy()
    for E in so3_exp(inc):
        R = R @ E
    return R


def test_so3_exp_log_round_trip():
    rng = np.random.default_rng(1)
    axes = rng.normal(size=(100, 3))
    angles = np.concatenate([np.full(50, 1e-8), rng.uniform(0.0, 3.1, 50)])
    v = axes / np.linalg.norm(axes, axis=1, keepdims=True) * angles[:, None]
    R = so3_exp(v)
    assert np.allclose(np.swapaxes(R, 1, 2) @ R, np.eye(3), atol=1e-12)
    assert np.allclose(so3_log(R), v, atol=1e-12, rtol=1e-9)
    assert np.allclose(so3_exp(np.array([[0, 0, np.pi / 2]]))[0], rot_z(np.array([np.pi / 2]))[0])


def test_central_differences_on_pure_functions():
    h, w = 1e-3, np.array([0.3, -1.2, 0.7])
    R0 = so3_exp(np.array([[0.2, 0.4, -0.1]]))
    Rm, Rp = R0 @ so3_exp(-h * w[None]), R0 @ so3_exp(h * w[None])
    assert np.allclose(angular_rate_central(Rm, Rp, h), w, atol=1e-9)
    t = np.array([0.5])
    p = lambda s: np.stack([np.sin(s), s**2, 0 * s], -1)  # a = (-sin t, 2, 0)
    f = specific_force(R0, p(t - h), p(t), p(t + h), h)
    assert np.allclose(f, R0[0].T @ (np.array([-np.sin(0.5), 2.0, 0.0]) - GRAVITY), atol=1e-6)


def test_ideal_readings_equal_the_analytic_ones():
    m = SpinMotion()
    cfg = with_faults(misalignment=True)
    t = np.arange(1, 1901) / 100.0
    d = simulate_imu(m, t, cfg, "right", seed=5)
    assert so3_log(d.realisation.misalignment[None])[0] @ np.ones(3) != 0  # a real misalignment
    RS, gyr, f = m.analytic(t, d.realisation.offset_A, d.realisation.misalignment)
    assert np.abs(d.gyr - gyr).max() < 1e-5
    assert np.abs(d.acc - f).max() < 1e-3
    assert np.abs(d.sensor_rot - RS).max() < 1e-12
    assert np.allclose(d.gyr, d.gyr_true) and np.allclose(d.acc, d.acc_true)  # no noise, no bias
    # the sensor sits on the lateral side (+z_A for a right arm), 15 cm from the elbow
    assert np.allclose(d.realisation.offset_A, [-0.15, 0.0, 0.04])
    assert simulate_imu(m, t[:5], cfg, "left", seed=5).realisation.offset_A[2] == -0.04


@pytest.mark.parametrize("soft", [False, True])
def test_gyroscope_integrated_over_60_s_reproduces_the_sensor_orientation(soft):
    m = AnalyticMotion(duration=61.0)
    cfg = with_faults(misalignment=True, soft_tissue=True) if soft else IDEAL
    t = np.arange(1, 6002) / 100.0
    d = simulate_imu(m, t, cfg, "right", seed=2)
    R = integrate_gyro(d.sensor_rot[0], d.gyr, 0.01)
    err = np.rad2deg(np.linalg.norm(so3_log(R.T @ d.sensor_rot[-1])))
    assert err < 0.1
    if not soft:  # without soft tissue and misalignment the sensor is the segment
        assert np.allclose(d.sensor_rot, d.kin.upper_arm_rot)


def test_accelerometer_equals_specific_force_of_the_sensor_point():
    """Against an independent 5-point second derivative of the true sensor trajectory."""
    m = AnalyticMotion(duration=12.0, arm_side="left")
    cfg = with_faults(misalignment=True, soft_tissue=True)
    t = np.arange(1, 1101) / 100.0
    d = simulate_imu(m, t, cfg, "left", seed=9)
    H = 4e-3
    p = [d.trajectory.pose(t + k * H)[1] for k in (-2, -1, 0, 1, 2)]
    a = (-p[0] + 16 * p[1] - 30 * p[2] + 16 * p[3] - p[4]) / (12 * H * H)
    f = np.einsum("nji,nj->ni", d.sensor_rot, a - GRAVITY)
    assert np.abs(d.acc - f).max() < 1e-3
    R, _ = d.trajectory.pose(t)
    assert np.abs(R - d.sensor_rot).max() < 1e-12


def test_bias_and_noise_statistics():
    m = AnalyticMotion(duration=200.0)
    t = np.arange(1, 19901) / 100.0
    biases = []
    for seed in range(20):
        cfg = with_faults(gyro_bias=True, gyro_noise=True, acc_noise=True)
        d = simulate_imu(m, t if seed == 0 else t[:3], cfg, "right", seed=seed)
        b = d.realisation.gyro_bias
        biases.append(b)
        if seed == 0:
            e = d.gyr - d.gyr_true - b
            assert np.allclose(e.std(axis=0), 0.005, rtol=0.03) and np.abs(e.mean(axis=0)).max() < 2e-4
            ea = d.acc - d.acc_true
            assert np.allclose(ea.std(axis=0), 0.05, rtol=0.03)
            assert abs(np.corrcoef(e[:-1, 0], e[1:, 0])[0, 1]) < 0.03  # white
    mags = np.rad2deg(np.abs(np.array(biases)))
    assert mags.min() >= 0.1 and mags.max() <= 0.76
    assert 0.25 < mags.mean() < 0.6
    assert (np.array(biases) > 0).any() and (np.array(biases) < 0).any()


def test_soft_tissue_and_misalignment_magnitudes():
    m = AnalyticMotion(duration=40.0)
    t = np.arange(1, 3901) / 100.0
    d = simulate_imu(m, t, with_faults(soft_tissue=True), "right", seed=4)
    ang = np.rad2deg(np.linalg.norm(so3_log(np.swapaxes(d.kin.upper_arm_rot, 1, 2) @ d.sensor_rot), axis=1))
    assert ang.max() <= 2.0 * 1.01 and ang.max() > 1.0
    nominal = d.kin.elbow + np.einsum("nij,j->ni", d.kin.upper_arm_rot, d.realisation.offset_A)
    shift = np.linalg.norm(d.sensor_pos - nominal, axis=1)
    assert shift.max() <= 0.003 * 1.01 and shift.max() > 0.0015
    # dominant frequency of the soft-tissue wobble lies in 1-3 Hz
    x = so3_log(np.swapaxes(d.kin.upper_arm_rot, 1, 2) @ d.sensor_rot)[:, 0]
    spec = np.abs(np.fft.rfft(x - x.mean()))
    f = np.fft.rfftfreq(len(x), 0.01)
    assert 1.0 <= f[spec.argmax()] <= 3.0
    mis = [np.rad2deg(np.linalg.norm(so3_log(simulate_imu(m, t[:3], with_faults(misalignment=True), "right",
                                                          seed=s).realisation.misalignment[None])))
           for s in range(30)]
    assert max(mis) <= 2.0 and max(mis) > 1.0


def test_soft_tissue_is_still_when_the_arm_rests():
    class Still(AnalyticMotion):
        def evaluate(self, t):
            return super().evaluate(np.zeros_like(np.asarray(t, float)) + 1.0)
    m = Still(duration=10.0)
    t = np.arange(1, 901) / 100.0
    d = simulate_imu(m, t, with_faults(soft_tissue=True), "right", seed=1)
    assert np.abs(d.gyr).max() < 1e-9
    assert np.allclose(d.acc, d.sensor_rot.transpose(0, 2, 1)[:, :, 2] * 9.81, atol=1e-6)


def test_same_seed_same_readings_different_seed_different():
    m = AnalyticMotion(duration=5.0)
    t = np.arange(1, 401) / 100.0
    cfg = SensorConfig().imu
    a, b = simulate_imu(m, t, cfg, "right", 3), simulate_imu(m, t, cfg, "right", 3)
    assert np.array_equal(a.gyr, b.gyr) and np.array_equal(a.acc, b.acc)
    assert not np.allclose(a.gyr, simulate_imu(m, t, cfg, "right", 4).gyr)
