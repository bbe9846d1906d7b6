"""The processed signals of one heading window (section 3.2.1): Eq. 1-2 or the lever-arm
basis of Eq. 18 on the IMU side, the elbow's second derivative on the robot side, both
low-passed and at the robot's times."""
from __future__ import annotations

import numpy as np

from tracking.inertial.buffer import SampleBuffer
from tracking.inertial.heading import HeadingParams
from tracking.inertial.joint_acceleration import (angular_acceleration, joint_acceleration, joint_specific_force,
                                                   lowpass, second_derivative)
from tracking.inertial.lever_arm import joint_acceleration_basis
from tracking.inertial.rest import derotate


def window_signals(imu_buf: SampleBuffer, robot_buf: SampleBuffer, t0: float, signals_from: float,
                   p_E: np.ndarray | None, fs_imu: float, fs_robot: float, hp: HeadingParams):
    """The signals from ``t0`` on (s): robot times, the IMU side, the robot's joint
    acceleration (low-passed, m/s^2, R) and its joint positions (m, R); None when there is
    too little data. The IMU side: with ``p_E`` (3,) m the joint acceleration in I (N, 3)
    (Eq. 1-2, low-passed); with None the basis of Eq. 18, (N, 12): a_0 and G column by column
    (the joint acceleration is a_0 + G p for any lever arm p). Samples before ``signals_from``
    (after a gap: the filters' start-up) are dropped after filtering. imu_buf holds "gyr",
    "acc", "quat", "drift" (``tracking.inertial.rest.derotate``); robot_buf "elbow"."""
    ti, imu = imu_buf.since(t0)
    tr, rob = robot_buf.since(max(t0, ti[0] if len(ti) else t0))
    if len(ti) < 16 or len(tr) < 8:
        return None
    gd = angular_acceleration(imu["gyr"], fs_imu, hp.gyr_cutoff_hz, hp.filter_order)
    if p_E is not None:
        a = joint_acceleration(imu["quat"], joint_specific_force(imu["acc"], imu["gyr"], gd, p_E))  # Eq. 1-2
        a = derotate(a, imu["drift"])  # into the frame whose heading the bias drift C does not move
    else:
        a0, G = joint_acceleration_basis(imu["quat"], imu["acc"], imu["gyr"], gd)  # Eq. 18
        G = np.stack([derotate(G[:, :, k], imu["drift"]) for k in range(3)], axis=2)  # each column rotated
        a = np.concatenate([derotate(a0, imu["drift"]), G.reshape(-1, 9)], axis=1)
    a = lowpass(a, fs_imu, hp.acc_cutoff_hz, hp.filter_order, hp.zero_phase)
    keep = tr <= ti[-1]
    tr = tr[keep]
    pos = rob["elbow"][keep]
    if len(tr) < 8:
        return None
    a_r = np.column_stack([np.interp(tr, ti, a[:, k]) for k in range(a.shape[1])])
    pdd = second_derivative(tr, pos)
    pdd = lowpass(pdd, fs_robot, hp.acc_cutoff_hz, hp.filter_order, hp.zero_phase)
    if tr[0] < signals_from:
        keep = tr >= signals_from
        tr, a_r, pdd, pos = tr[keep], a_r[keep], pdd[keep], pos[keep]
        if len(tr) < 8:
            return None
    return tr, a_r, pdd, pos
