"""The upper-arm IMU: gyroscope and accelerometer readings derived from the true motion.

The ideal readings come from the sensor's true pose evaluated at t - h, t, t + h
(h = ``ImuConfig.diff_step_s``, 0.25 ms): the angular rate from the relative rotation,
omega_S(t) = log(R_S(t-h)^T R_S(t+h)) / (2h) (error O(h^2)), the specific force from the
central second difference of the sensor position, f_S = R_S^T (p_S'' - g) with
g = (0, 0, -9.81) m/s^2 in the robot frame R (so a sensor at rest reads +9.81 on its up
axis). The only errors in the readings are the modelled faults (``sensor_config``):
constant gyroscope bias, white noise on both sensors, soft-tissue motion, mounting
misalignment.

Sensor pose. Placement on the lateral upper arm, in the segment frame A (x_A along the
humerus to the elbow, z_A the elbow flexion axis; lateral is +z_A for a right arm and
-z_A for a left one):

    p_S(t) = p_elbow(t) + R_A(t) (o_A + d_soft(t)),  o_A = (-imu_to_elbow, 0, +-lateral_offset)
    R_S(t) = R_A(t) exp([theta_soft(t)]x) R_mis

so the sensor axes are the segment axes up to soft-tissue rotation and misalignment.
Gyroscope readings are rad/s in the sensor frame, accelerometer readings m/s^2 in the
sensor frame.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d

from tracking.geometry.rotations import so3_exp, so3_log
from tracking.sim.kinematics import BodyKinematics, PatientMotion
from tracking.sim.sensor_config import ImuConfig, fault_rng

GRAVITY = np.array([0.0, 0.0, -9.81])  # m/s^2, robot frame R (z up)


# ----------------------------------------------------------------------------- ideal readings


def angular_rate_central(R_minus: np.ndarray, R_plus: np.ndarray, h: float) -> np.ndarray:
    """Body-frame angular rate (N, 3), rad/s, at t from orientations (N, 3, 3) at t -+ h:
    log(R(t-h)^T R(t+h)) / (2h), error O(h^2)."""
    return so3_log(np.swapaxes(R_minus, -1, -2) @ R_plus) / (2.0 * h)


def specific_force(R: np.ndarray, p_minus: np.ndarray, p: np.ndarray, p_plus: np.ndarray, h: float) -> np.ndarray:
    """Specific force (N, 3), m/s^2, in the body frame at t: R^T (a - g), with the
    acceleration a from the central second difference of positions (N, 3) at t - h, t, t + h
    in the robot frame and g = (0, 0, -9.81)."""
    a = (p_plus - 2.0 * p + p_minus) / (h * h)
    return np.einsum("nji,nj->ni", R, a - GRAVITY)


# ----------------------------------------------------------------------------- faults


@dataclass(frozen=True)
class ImuRealisation:
    """The fault values drawn for one session (truth; never given to an estimator).

    gyro_bias: (3,) rad/s, sensor frame. misalignment: (3, 3) R_mis, sensor axes in the
    (soft-tissue-moved) segment frame; identity when switched off. offset_A: (3,) m, the
    sensor origin relative to the elbow in frame A. soft_freqs, soft_phases: (6, 2) Hz and
    rad of the two sinusoids per soft-tissue axis (rotation x, y, z, then translation
    x, y, z); soft_on: whether soft-tissue motion is applied.
    """

    gyro_bias: np.ndarray
    misalignment: np.ndarray
    offset_A: np.ndarray
    soft_freqs: np.ndarray
    soft_phases: np.ndarray
    soft_on: bool

    def to_dict(self) -> dict:
        return {
            "gyro_bias_rad_s": self.gyro_bias.tolist(),
            "misalignment_rotvec_rad": so3_log(self.misalignment).tolist(),
            "offset_A_m": self.offset_A.tolist(),
            "soft_tissue": self.soft_on,
        }


# Weights of the two sinusoids per soft-tissue axis (sum 1: each axis stays within its bound).
SOFT_WEIGHTS = np.array([0.6, 0.4])


def lateral_sign(arm_side: str) -> float:
    """+1 if lateral is +z_A (right arm), -1 for a left arm (see module docstring)."""
    if arm_side not in ("right", "left"):
        raise ValueError(f"arm_side: expected 'right' or 'left', got {arm_side!r}")
    return 1.0 if arm_side == "right" else -1.0


def draw_imu_realisation(cfg: ImuConfig, arm_side: str, seed: int) -> ImuRealisation:
    """Draw bias, misalignment and soft-tissue frequencies for one session (deterministic in seed)."""
    gb = cfg.gyro_bias
    if gb.enabled:
        rng = fault_rng(seed, "imu.gyro_bias")
        mag = rng.uniform(gb.min_dps, gb.max_dps, 3)
        bias = np.deg2rad(mag * rng.choice([-1.0, 1.0], 3))
    else:
        bias = np.zeros(3)
    mis = np.eye(3)
    if cfg.misalignment.enabled:
        rng = fault_rng(seed, "imu.misalignment")
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        mis = so3_exp(axis * np.deg2rad(rng.uniform(0.0, cfg.misalignment.max_deg)))
    st = cfg.soft_tissue
    rng = fault_rng(seed, "imu.soft_tissue")
    freqs = rng.uniform(st.f_min_hz, st.f_max_hz, (6, 2))
    phases = rng.uniform(0.0, 2 * np.pi, (6, 2))
    offset = np.array([-cfg.imu_to_elbow_m, 0.0, lateral_sign(arm_side) * cfg.lateral_offset_m])
    return ImuRealisation(bias, mis, offset, freqs, phases, bool(st.enabled))


def soft_tissue_envelope(t: np.ndarray, arm_speed: np.ndarray, cfg) -> CubicSpline:
    """Smooth envelope e(t) in about [0, 1] of the soft-tissue motion: the arm's angular
    speed (N,) rad/s at times t (N,) over ``full_speed_rad_s``, clipped to 1, smoothed by a
    Gaussian of ``smoothing_s`` and made a C2 function of time (cubic spline)."""
    raw = np.clip(arm_speed / cfg.full_speed_rad_s, 0.0, 1.0)
    dt = np.median(np.diff(t)) if len(t) > 1 else 1.0
    smooth = gaussian_filter1d(raw, sigma=max(cfg.smoothing_s / dt, 1e-3), mode="nearest")
    return CubicSpline(t, smooth, bc_type="natural", extrapolate=True)


def soft_tissue_offsets(t: np.ndarray, envelope: CubicSpline, real: ImuRealisation, cfg) -> tuple[np.ndarray, np.ndarray]:
    """Soft-tissue rotation vector (N, 3) rad and translation (N, 3) m of the sensor in
    frame A at times t: per axis envelope * bound/sqrt(3) * sum_j w_j sin(2 pi f_j t + phi_j),
    so each norm stays within its bound (max_rot_deg, max_trans_m) while e <= 1."""
    waves = np.sin(2 * np.pi * real.soft_freqs[None] * t[:, None, None] + real.soft_phases[None]) @ SOFT_WEIGHTS
    e = envelope(t)[:, None] / np.sqrt(3.0)
    return (e * np.deg2rad(cfg.max_rot_deg) * waves[:, :3], e * cfg.max_trans_m * waves[:, 3:])


def sensor_pose(kin: BodyKinematics, real: ImuRealisation, soft_rot: np.ndarray | None,
                soft_trans: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """True sensor orientation R_S (N, 3, 3) (sensor axes in R) and position p_S (N, 3), m,
    from the segment pose in ``kin`` and soft-tissue offsets (None: none)."""
    RA = kin.upper_arm_rot
    off = np.broadcast_to(real.offset_A, kin.elbow.shape)
    if soft_rot is not None:
        off = off + soft_trans
        RS = RA @ so3_exp(soft_rot) @ real.misalignment
    else:
        RS = RA @ real.misalignment
    pS = kin.elbow + np.einsum("nij,nj->ni", RA, off)
    return RS, pS


@dataclass
class SensorTrajectory:
    """The true motion of the sensor: a smooth function of time (any t in the motion's range).

    envelope: soft-tissue envelope (None when soft tissue is off)."""

    motion: PatientMotion
    real: ImuRealisation
    cfg: ImuConfig
    envelope: CubicSpline | None

    def pose_from_kin(self, kin: BodyKinematics) -> tuple[np.ndarray, np.ndarray]:
        """(R_S, p_S) at the times of ``kin``."""
        if self.envelope is None:
            return sensor_pose(kin, self.real, None, None)
        return sensor_pose(kin, self.real, *soft_tissue_offsets(kin.t, self.envelope, self.real, self.cfg.soft_tissue))

    def pose(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R_S (N, 3, 3), p_S (N, 3)) at times t (N,), s."""
        return self.pose_from_kin(self.motion.evaluate(np.asarray(t, dtype=float)))


# ----------------------------------------------------------------------------- the sensor


@dataclass
class ImuReadings:
    """The IMU readings at times t (N,) s: gyr, acc (N, 3) with faults; gyr_true, acc_true
    (N, 3) ideal; sensor_rot (N, 3, 3), sensor_pos (N, 3) m, the true sensor pose."""

    t: np.ndarray
    gyr: np.ndarray
    acc: np.ndarray
    gyr_true: np.ndarray
    acc_true: np.ndarray
    sensor_rot: np.ndarray
    sensor_pos: np.ndarray


@dataclass
class ImuData(ImuReadings):
    """Simulated IMU of one session at sample times t (N,), s: the readings
    (``ImuReadings``: gyr, acc with faults, rad/s, m/s^2, sensor frame; gyr_true, acc_true
    the ideal readings of the true sensor motion, no bias/noise, soft tissue and
    misalignment being part of the sensor's true motion; sensor_rot (N, 3, 3) the true
    sensor orientation in R, sensor_pos (N, 3) m), and kin: the true body kinematics at t;
    realisation: the drawn fault values; trajectory: the true sensor motion, evaluable at
    any time.
    """

    kin: BodyKinematics
    realisation: ImuRealisation
    trajectory: SensorTrajectory


def segment_speed(t: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Angular speed (N,) rad/s of orientations R (N, 3, 3) sampled at times t (N,), from
    the relative rotations of the neighbouring samples (one-sided at the ends)."""
    if len(t) < 2:
        return np.zeros(len(t))
    i0 = np.concatenate([[0], np.arange(len(t) - 2), [len(t) - 2]])
    i1 = np.concatenate([[1], np.arange(2, len(t)), [len(t) - 1]])
    rel = np.swapaxes(R[i0], -1, -2) @ R[i1]
    return np.linalg.norm(so3_log(rel), axis=-1) / (t[i1] - t[i0])


CHUNK = 4096  # samples per evaluation of the motion at t -+ h (bounds the memory)


class ImuStream:
    """The IMU of one session simulated block by block in time order: ``readings`` of
    consecutive blocks of sample times give, joined, exactly (bit for bit) the readings of
    the whole session at once. Everything global to the session is fixed up front (the
    fault realisation and the soft-tissue envelope, in ``trajectory``); the white noise
    comes from one generator per sensor, drawn on block after block, which is the draw
    of the whole session (a generator's draws do not depend on how they are split)."""

    def __init__(self, trajectory: SensorTrajectory, seed: int):
        self.trajectory = trajectory
        cfg = trajectory.cfg
        self._gyro_rng = fault_rng(seed, "imu.gyro_noise") if cfg.gyro_noise.enabled else None
        self._acc_rng = fault_rng(seed, "imu.acc_noise") if cfg.acc_noise.enabled else None

    def readings(self, t: np.ndarray, k0: BodyKinematics, around: BodyKinematics | None = None) -> ImuReadings:
        """The readings at the next block of sample times t (N,) s (after the previous
        block's), with ``k0`` the motion evaluated at t; the motion is evaluated at
        t - h and t + h in chunks of CHUNK samples (``around``: already evaluated there, at
        the times t - h then t + h (2N,), N <= CHUNK: one evaluation for a short block)."""
        traj, cfg = self.trajectory, self.trajectory.cfg
        motion, real, h, n = traj.motion, traj.real, cfg.diff_step_s, len(t)
        if around is not None and (n > CHUNK or len(around.t) != 2 * n):
            raise ValueError(f"ImuStream.readings: around: expected the motion at {2 * n} times "
                             f"(t - h, t + h; at most {2 * CHUNK}), got {len(around.t)}")
        R0, p0 = traj.pose_from_kin(k0)
        gyr_true, acc_true = np.empty((n, 3)), np.empty((n, 3))
        for i in range(0, n, CHUNK):
            sl = slice(i, min(i + CHUNK, n))
            tc = t[sl]
            k2 = around if around is not None else motion.evaluate(np.concatenate([tc - h, tc + h]))
            Rm, pm = traj.pose_from_kin(k2.select(slice(0, len(tc))))
            Rp, pp = traj.pose_from_kin(k2.select(slice(len(tc), 2 * len(tc))))
            gyr_true[sl] = angular_rate_central(Rm, Rp, h)
            acc_true[sl] = specific_force(R0[sl], pm, p0[sl], pp, h)
        gyr = gyr_true + real.gyro_bias
        acc = acc_true.copy()
        if self._gyro_rng is not None:
            gyr += self._gyro_rng.normal(0.0, cfg.gyro_noise.std_rad_s, (n, 3))
        if self._acc_rng is not None:
            acc += self._acc_rng.normal(0.0, cfg.acc_noise.std_m_s2, (n, 3))
        return ImuReadings(t, gyr, acc, gyr_true, acc_true, R0, p0)


def sensor_trajectory(motion: PatientMotion, t: np.ndarray, arm_speed: np.ndarray, cfg: ImuConfig, arm_side: str,
                      seed: int) -> SensorTrajectory:
    """The session's true sensor motion: the drawn faults and, from the upper arm's angular
    speed arm_speed (N,) rad/s at all the session's sample times t (N,) s
    (``segment_speed``), the soft-tissue envelope."""
    real = draw_imu_realisation(cfg, arm_side, seed)
    env = soft_tissue_envelope(t, arm_speed, cfg.soft_tissue) if real.soft_on else None
    return SensorTrajectory(motion, real, cfg, env)


def simulate_imu(motion: PatientMotion, t: np.ndarray, cfg: ImuConfig, arm_side: str, seed: int,
                 kin: BodyKinematics | None = None) -> ImuData:
    """Readings of the upper-arm IMU at times t (N,) s, the whole session at once: the
    motion is evaluated at t (or ``kin``, the motion already evaluated at t) and, in chunks
    of CHUNK samples, at t - h and t + h (t +- h must lie inside the motion's time range).
    ``ImuStream`` gives the same readings block by block."""
    t = np.asarray(t, dtype=float)
    n = len(t)
    if n < 2 or not (np.diff(t) > 0).all():
        raise ValueError(f"simulate_imu: t: expected at least 2 increasing sample times, got {n}")
    k0 = motion.evaluate(t) if kin is None else kin
    traj = sensor_trajectory(motion, t, segment_speed(t, k0.upper_arm_rot), cfg, arm_side, seed)
    r = ImuStream(traj, seed).readings(t, k0)
    return ImuData(t, r.gyr, r.acc, r.gyr_true, r.acc_true, r.sensor_rot, r.sensor_pos, k0, traj.real, traj)
