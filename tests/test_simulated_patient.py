"""The sensor models on the virtual patient (tracking.sim.patient): issue 2 acceptance numbers."""
from dataclasses import replace

import numpy as np
import pytest

from tracking.geometry.rotations import so3_exp, so3_log
from tracking.sim.imu import GRAVITY, simulate_imu
from tracking.sim.sensor_config import SensorConfig

patient = pytest.importorskip("tracking.sim.patient")


@pytest.fixture(scope="module")
def motion():
    return patient.make_patient_motion("S2", "paper", "rectangle", seed=3, duration=70.0)


def test_gyro_integrated_over_60_s_on_the_patient(motion):
    cfg = SensorConfig.ideal().imu
    t = np.arange(1, 6002) / 100.0
    d = simulate_imu(motion, t, cfg, motion.arm_side, seed=0)
    dt = 0.01
    inc = 0.5 * (d.gyr[:-1] + d.gyr[1:]) * dt + dt * dt / 12.0 * np.cross(d.gyr[:-1], d.gyr[1:])
    R = d.sensor_rot[0].copy()
    errs = []
    for k, E in enumerate(so3_exp(inc)):
        R = R @ E
        if k % 500 == 499:
            errs.append(np.linalg.norm(so3_log(R.T @ d.sensor_rot[k + 1])))
    assert np.rad2deg(max(errs)) < 0.1
    assert np.allclose(d.sensor_rot, d.kin.upper_arm_rot)  # no misalignment, no soft tissue


def test_accelerometer_on_the_patient_with_soft_tissue(motion):
    imu = SensorConfig.ideal().imu
    cfg = replace(imu, soft_tissue=replace(imu.soft_tissue, enabled=True),
                  misalignment=replace(imu.misalignment, enabled=True))
    t = np.arange(1, 2001) / 100.0 + 20.0
    d = simulate_imu(motion, t, cfg, motion.arm_side, seed=1)
    # reference: the true sensor trajectory differentiated with a 10x finer step (the
    # patient's motion is only C2 at the corners, so a wider stencil would be the inexact one)
    H = 2e-5
    p = [d.trajectory.pose(t + k * H)[1] for k in (-1, 0, 1)]
    a = (p[0] - 2 * p[1] + p[2]) / (H * H)
    f = np.einsum("nji,nj->ni", d.sensor_rot, a - GRAVITY)
    assert np.abs(d.acc - f).max() < 1e-3
    # the sensor really moves: specific force departs from gravity
    assert np.abs(np.linalg.norm(d.acc, axis=1) - 9.81).max() > 0.3


def test_robot_on_the_patient(motion):
    from tracking.sim.source import SimulatedSource
    ideal = SimulatedSource(motion=motion, sensors=SensorConfig.ideal())
    a = ideal.arrays()
    assert np.abs(a.elbow - ideal.truth.interpolate(a.t_robot, "elbow")).max() < 1e-3
    faulty = SimulatedSource(motion=motion, seed=2)
    a = faulty.arrays()
    r = faulty.robot_data
    err = np.linalg.norm(np.stack([a.wrist, a.proximal], 1) - r.true_cuffs, axis=2)
    # rope noise ~5 mm RMS plus ~1 cm swings after the rectangle's corners (4 per cycle)
    n_cycles = sum(1 for c in faulty.truth.cycles if c.t_end <= a.t_robot[-1])
    assert 3.5 * n_cycles <= len(r.oscillation_events) <= 4.5 * (n_cycles + 1)
    rms = np.sqrt((err**2).mean())
    assert 0.005 < rms < 0.012
    lengths = np.linalg.norm(r.true_cuffs - r.outlets, axis=2)
    assert 0.5 < lengths.min() and lengths.max() < 1.3  # ropes from outlets above the workspace
