"""What the set-up measures about the patient at calibration, with its errors.

``measured_setup`` is the one place the calibration errors of
``tracking.sim.sensor_config.CalibrationConfig`` are drawn: the recorded/replayed
``SimulatedSource`` and the live virtual patient (``tracking.sim.live_patient``) both use it, so the
same sensor seed gives the same measured set-up. Robot frame R, metres.
"""
from __future__ import annotations

import numpy as np

from tracking.sim.sensor_config import fault_rng


def measured_setup(true_nominal: np.ndarray, true_upper_arm: float, cal, sensor_seed: int) -> tuple[np.ndarray, float]:
    """(nominal shoulder (3,) m in R, upper-arm length l_A m (Eq. 12)) as the set-up measures them.

    The true values plus the errors of ``cal`` (``CalibrationConfig``): the nominal shoulder
    with isotropic Gaussian noise of ``nominal_shoulder_noise_m`` RMS (3-D, so each axis has
    sd noise / sqrt(3)); the tape-measured l_A with ``upper_arm_length_sd_m`` x a standard
    normal draw limited to +-3 sd, plus the bias ``upper_arm_length_error_m``. Each error has
    its own random stream (``fault_rng(sensor_seed, "calibration")`` and
    ``"calibration.upper_arm_length"``). With ``cal.enabled`` false: the true values."""
    nominal = np.asarray(true_nominal, dtype=float).copy()
    if nominal.shape != (3,):
        raise ValueError(f"measured_setup: true_nominal: expected shape (3,), got {nominal.shape}")
    l_a = float(true_upper_arm)
    if cal.enabled:
        rng = fault_rng(sensor_seed, "calibration")
        nominal = nominal + rng.normal(0.0, cal.nominal_shoulder_noise_m / np.sqrt(3.0), 3)
        tape = float(fault_rng(sensor_seed, "calibration.upper_arm_length").normal())
        l_a += cal.upper_arm_length_sd_m * float(np.clip(tape, -3.0, 3.0)) + cal.upper_arm_length_error_m
    return nominal, l_a


def configured_imu_position(cfg) -> dict[str, float]:
    """What the set-up is told about the IMU's placement (``SourceInfo.params``):
    ``imu_to_elbow_m`` and ``imu_lateral_offset_m``, the true placement of ``cfg.imu`` plus the
    fixed placement errors ``cfg.calibration.imu_to_elbow_error_m`` and
    ``imu_lateral_offset_error_m`` (so a sensor file can strap the IMU elsewhere than
    configured). cfg: a ``SensorConfig``. m."""
    cal = cfg.calibration
    return {"imu_to_elbow_m": cfg.imu.imu_to_elbow_m + cal.imu_to_elbow_error_m,
            "imu_lateral_offset_m": cfg.imu.lateral_offset_m + cal.imu_lateral_offset_error_m}
